"""The architecture contract (docs/architecture.md): import layering and function length."""

from __future__ import annotations

import ast
from pathlib import Path

from importlinter.cli import lint_imports

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "franka_icem"

MAX_FUNCTION_LINES = 100
"""A function longer than this needs a stated reason in :data:`LONG_FUNCTIONS`."""

LONG_FUNCTIONS: dict[str, str] = {
    "franka_icem/replay/simulation.py:simulate_replay":
        "one 1 kHz simulation loop; the recording buffers, hand model and contact recorder it "
        "fills live across the whole loop",
}
"""``path:function`` -> why it is longer than :data:`MAX_FUNCTION_LINES` lines."""


def test_import_layers_and_no_cycles() -> None:
    """The contracts in pyproject.toml ([tool.importlinter]): the stage packages form layers, no
    import runs up a layer, and no two sibling modules import each other (directly or not)."""
    code = lint_imports(config_filename=str(ROOT / "pyproject.toml"), no_cache=True, no_logo=True)
    assert code == 0, "import-linter contract broken (run `lint-imports` for the offending imports)"


def _long_functions() -> dict[str, int]:
    out: dict[str, int] = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                n = (node.end_lineno or node.lineno) - node.lineno + 1
                if n > MAX_FUNCTION_LINES:
                    out[f"{path.relative_to(ROOT).as_posix()}:{node.name}"] = n
    return out


def test_no_function_over_the_length_limit_without_a_reason() -> None:
    long = _long_functions()
    unexplained = {k: n for k, n in long.items() if k not in LONG_FUNCTIONS}
    assert not unexplained, (f"functions over {MAX_FUNCTION_LINES} lines without a reason in "
                             f"LONG_FUNCTIONS: {unexplained}")
    stale = sorted(set(LONG_FUNCTIONS) - set(long))
    assert not stale, f"LONG_FUNCTIONS lists functions that are no longer long: {stale}"
