"""The architecture contract (docs/architecture.md): import layering."""

from __future__ import annotations

from pathlib import Path

from importlinter.cli import lint_imports

ROOT = Path(__file__).resolve().parents[1]


def test_import_layers_and_no_cycles() -> None:
    """The contracts in pyproject.toml ([tool.importlinter]): the stage packages form layers, no
    import runs up a layer, and no two sibling modules import each other (directly or not)."""
    code = lint_imports(config_filename=str(ROOT / "pyproject.toml"), no_cache=True, no_logo=True)
    assert code == 0, "import-linter contract broken (run `lint-imports` for the offending imports)"
