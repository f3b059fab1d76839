"""Malformed and hostile input to every command: a clean error, nothing written.

Each case runs one ``franka-icem`` command on bad input (binary garbage, a directory, a YAML alias
bomb, JSON nested too deeply, brackets that look like terminal markup, values out of range,
outputs that cannot be written) and asserts: exit code 2; stderr is exactly one plain line
``error: ...`` that names the bad value and what is valid or expected; no traceback; no file
created or changed in the working directory (old outputs intact).
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import stat
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from franka_icem.cli import app
from franka_icem.trajectory_io import write_trajectory
from tests.trajectory_factory import pick_place_trajectory

PLANS = Path(__file__).parent / "data" / "plans"
GARBAGE = bytes(np.random.default_rng(21).integers(0, 256, 3000, dtype=np.uint8)) + b"\xff\xfe\x80"
"""Random bytes (not UTF-8: 0xff never occurs in UTF-8)."""


def _bomb_yaml(valid: str) -> str:
    """A valid ros2 file whose metadata holds a 1 KB alias bomb (10^9 strings when expanded)."""
    levels = ['    l0: &l0 ["xxxxxxxx", "xxxxxxxx", "xxxxxxxx", "xxxxxxxx", "xxxxxxxx", "xxxxxxxx", '
              '"xxxxxxxx", "xxxxxxxx", "xxxxxxxx", "xxxxxxxx"]']
    for k in range(1, 9):
        levels.append(f"    l{k}: &l{k} [" + ", ".join([f"*l{k - 1}"] * 10) + "]")
    bomb = "metadata:\n  bomb:\n" + "\n".join(levels) + "\n"
    head, body = valid.split("\njoint_trajectory:\n", 1)
    head = head[: head.index("metadata:")] + bomb
    return head + "joint_trajectory:\n" + body


@pytest.fixture(scope="module")
def inputs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Valid and invalid input files, copied into each case's working directory."""
    root = tmp_path_factory.mktemp("inputs")
    traj = pick_place_trajectory()
    write_trajectory(traj, root / "t.json", "json")
    write_trajectory(traj, root / "t.yaml", "ros2")
    made = traj.__class__(segments=traj.segments, gripper_actions=traj.gripper_actions,
                          metadata={"plan_sha256": "0" * 64})
    write_trajectory(made, root / "made_from_another_plan.json", "json")
    for name in ("garbage.csv", "garbage.json", "garbage.yaml", "garbage", "garbage.plan.json",
                 "garbage.path.json", "garbage.toml"):
        (root / name).write_bytes(GARBAGE)
    (root / "deep.json").write_text("[" * 200_000 + "]" * 200_000)
    (root / "huge_int.json").write_text('{"format": ' + "1" * 5000 + "}")
    (root / "bomb.yaml").write_text(_bomb_yaml((root / "t.yaml").read_text()))
    assert (root / "bomb.yaml").stat().st_size < (root / "t.yaml").stat().st_size + 2000
    shutil.copy(PLANS / "push.plan.json", root / "push.plan.json")
    (root / "folder").mkdir()
    (root / "old.csv").write_text("an earlier output\n")
    (root / "ro.csv").write_text("a read-only earlier output\n")
    (root / "ro.csv").chmod(0o444)
    (root / "rodir").mkdir()
    (root / "rodir" / "keep.txt").write_text("kept\n")
    (root / "rodir").chmod(0o555)
    return root


@dataclass(frozen=True)
class Case:
    """One command line and what its single error line must contain."""

    args: tuple[str, ...]
    expect: tuple[str, ...]
    note: str = ""
    setup: Callable[[Path], None] | None = field(default=None, compare=False)


T = "t.json"
CASES: list[Case] = [
    # validate
    Case(("validate", "garbage.csv"), ("'garbage.csv'", "not UTF-8 text", "expected a text file")),
    Case(("validate", "garbage.json"), ("'garbage.json'", "not UTF-8 text")),
    Case(("validate", "garbage.yaml"), ("'garbage.yaml'", "not UTF-8 text")),
    Case(("validate", "garbage"), ("'garbage'", "not UTF-8 text")),
    Case(("validate", "folder"), ("'folder'", "is a directory, not a file")),
    Case(("validate", "[/x].csv"), ("'[/x].csv'", "does not exist"), "markup-like name"),
    Case(("validate", "[bold]y.csv"), ("'[bold]y.csv'", "does not exist"), "markup-like name"),
    Case(("validate", T, "--margin", "0"), ("margin", "0", "(0, 1]")),
    Case(("validate", T, "--margin", "nan"), ("margin", "nan", "(0, 1]")),
    Case(("validate", T, "--position-padding", "-1"), ("position_padding", "-1", ">= 0")),
    Case(("validate", T, "--skip", "nonsense"), ("nonsense", "valid: kinematics, dynamics")),
    Case(("validate", T, "--start-q", "1,2,3"), ("--start-q", "7 comma-separated numbers [rad]")),
    Case(("validate", T, "--plan", "garbage.plan.json"), ("'garbage.plan.json'", "not UTF-8 text")),
    Case(("validate", T, "--plan", "folder"), ("'folder'", "is a directory")),
    Case(("validate", T, "--twin", "garbage.toml"), ("'garbage.toml'", "not UTF-8 text")),
    Case(("validate", T, "--format", "xml"), ("'xml'", "valid: csv, libfranka, ros2, json")),
    Case(("validate", "deep.json"), ("'deep.json'", "nested too deeply")),
    Case(("validate", "huge_int.json"), ("'huge_int.json'", "not valid JSON")),
    Case(("validate", "bomb.yaml"), ("bomb.yaml", "aliases", "needs no aliases")),
    Case(("validate", T, "--report", "folder"), ("'folder'", "is a directory; give a file name")),
    Case(("validate", T, "--report", "ro.csv"), ("'ro.csv'", "read-only")),
    # export
    Case(("export", "--trajectory", "garbage.csv"), ("'garbage.csv'", "not UTF-8 text")),
    Case(("export", "--trajectory", "folder"), ("'folder'", "is a directory")),
    Case(("export", "--trajectory", "[/x].csv"), ("'[/x].csv'", "does not exist")),
    Case(("export", "--trajectory", T, "--format", "xml"), ("'xml'", "valid: csv, libfranka, ros2, json")),
    Case(("export", "--trajectory", T, "-o", "folder"), ("'folder'", "is a directory; give a file name")),
    Case(("export", "--trajectory", T, "-o", "ro.csv"), ("'ro.csv'", "read-only", "not overwritten")),
    Case(("export", "--trajectory", T, "-o", "rodir/x.csv"), ("rodir/x.csv", "'rodir' is read-only")),
    Case(("export", "--trajectory", T, "-o", "old.csv/x.csv"), ("old.csv/x.csv", "not a directory")),
    Case(("export", "--trajectory", "made_from_another_plan.json", "--plan", "push.plan.json"),
         ("another plan", "'push.plan.json'", "give the plan it was made from")),
    Case(("export", "--trajectory", "bomb.yaml", "--format", "json", "-o", "out.json"),
         ("bomb.yaml", "aliases")),
    Case(("export", "--plan", "missing.plan.json"), ("'missing.plan.json'", "does not exist")),
    Case(("export", "--plan", "garbage.plan.json"), ("'garbage.plan.json'", "not UTF-8 text")),
    # replay
    Case(("replay", "garbage.csv"), ("'garbage.csv'", "not UTF-8 text")),
    Case(("replay", "folder"), ("'folder'", "is a directory")),
    Case(("replay", T, "--feedforward", "bogus"), ("'bogus'", "valid modes are velocity, none")),
    # ik and retime
    Case(("ik", "garbage.plan.json"), ("'garbage.plan.json'", "not UTF-8 text")),
    Case(("ik", "folder"), ("'folder'", "is a directory")),
    Case(("ik", "push.plan.json", "--obstacles", "garbage.json"), ("'garbage.json'", "not UTF-8 text")),
    Case(("ik", "push.plan.json", "--obstacles", "folder"), ("'folder'", "is a directory")),
    Case(("ik", "push.plan.json", "--start-q", "1,2"), ("--start-q", "'home' or 7 numbers")),
    Case(("retime", "garbage.path.json"), ("'garbage.path.json'", "not UTF-8 text")),
    Case(("retime", "folder"), ("'folder'", "is a directory")),
    # experiments
    Case(("report", "garbage.csv", "-o", "rep"), ("'garbage.csv'", "not UTF-8 text")),
    Case(("report", "folder", "-o", "rep"), ("'folder'", "is a directory")),
    Case(("experiment", "-o", "garbage.csv", "--task", "push", "--dry-run"),
         ("'garbage.csv'", "not UTF-8 text", "expected a text file")),
    Case(("experiment", "-o", "old.csv", "--task", "push", "--dry-run"),
         ("'old.csv'", "not a results file")),
    Case(("experiment", "-o", "folder", "--task", "push", "--dry-run"), ("'folder'", "is a directory")),
    Case(("experiment", "-o", "new.csv", "--task", "push", "--horizon", "100000", "--dry-run"),
         ("horizon", "100000", "<= 1000")),
    Case(("experiment", "-o", "new.csv", "--task", "push", "--samples", "100000", "--dry-run"),
         ("samples", "100000", "<= 10000")),
    Case(("experiment", "-o", "new.csv", "--task", "push", "--max-steps", "100000000", "--dry-run"),
         ("max_steps", "100000000", "<= 10000")),
    Case(("experiment", "-o", "new.csv", "--task", "push", "--seeds=-1", "--dry-run"), ("'-1'", "seed")),
    Case(("experiment", "garbage.toml", "-o", "new.csv", "--dry-run"), ("'garbage.toml'", "not UTF-8 text")),
    # plan and show
    Case(("plan", "--task", "push", "--seed=-1"), ("seed", "-1", "[0, 2^63 - 1]")),
    Case(("plan", "--task", "push", "--horizon", "100000"), ("horizon", "100000", "<= 1000")),
    Case(("plan", "--task", "push", "--samples", "2000", "--horizon", "1000"),
         ("samples x horizon", "2000 x 1000", "at most 1000000")),
    Case(("plan", "--task", "push", "--max-steps", "1000000000"), ("max_steps", "1000000000", "<= 10000")),
    Case(("plan", "--task", "push", "--init-std", "inf"), ("init_std", "inf", "finite")),
    Case(("plan", "--task", "push", "--planner-config", "garbage.toml"), ("'garbage.toml'", "not UTF-8")),
    Case(("plan", "--task", "push", "--twin", "folder"), ("'folder'", "is a directory")),
    Case(("plan", "--task", "push", "-o", "folder"), ("plan file 'folder'", "is a directory")),
    Case(("ik", "push.plan.json", "-o", "ro.csv"), ("joint path file 'ro.csv'", "read-only")),
    Case(("plan", "--task", "juggle"), ("'juggle'", "valid: reach")),
    Case(("plan", "--task", "slide", "--planner", "icem-tl", "--transfer-from", "nothere.npz"),
         ("'nothere.npz'", "does not exist", "read as a path")),
    Case(("plan", "--task", "slide", "--planner", "icem-tl", "--transfer-from", "folder/"),
         ("'folder'", "is a directory", "read as a path")),
    Case(("show", "-o", "x.png", "--task", "push", "--seed=-1"), ("seed", "-1", "[0, 2^63 - 1]")),
    Case(("show", "-o", "x.png", "--task", "push", "--camera", "bogus"), ("'bogus'", "valid cameras")),
]


def _snapshot(root: Path) -> dict[str, tuple[int, str]]:
    out = {}
    for p in sorted(root.rglob("*")):
        rel = str(p.relative_to(root))
        if p.is_dir():
            out[rel] = (stat.S_IMODE(p.stat().st_mode), "dir")
        else:
            out[rel] = (stat.S_IMODE(p.stat().st_mode), hashlib.sha256(p.read_bytes()).hexdigest())
    return out


def test_at_least_forty_cases_across_the_commands() -> None:
    commands = {c.args[0] for c in CASES}
    assert len(CASES) >= 40
    assert commands >= {"validate", "export", "replay", "ik", "retime", "report", "experiment", "plan",
                        "show"}


@pytest.mark.parametrize("case", CASES, ids=lambda c: " ".join(c.args)[:60])
def test_bad_input_gives_one_plain_error_line_and_writes_nothing(
    case: Case, inputs: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    work = tmp_path / "work"
    shutil.copytree(inputs, work)
    (work / "rodir").chmod(0o555)
    monkeypatch.chdir(work)
    monkeypatch.setenv("FRANKA_ICEM_TRAJECTORIES", str(work / "trajectories"))
    before = _snapshot(work)
    try:
        result = CliRunner().invoke(app, list(case.args))
    finally:
        (work / "rodir").chmod(0o755)
    (work / "rodir").chmod(0o555)
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert result.exit_code == 2, (result.exit_code, result.output)
    assert not isinstance(result.exception, Exception) or isinstance(result.exception, SystemExit), \
        result.exception
    assert "Traceback" not in result.output
    assert len(lines) == 1, result.stderr
    line = lines[0]
    assert line.startswith("error: "), line
    for text in case.expect:
        assert text in line, (text, line)
    assert _snapshot(work) == before  # nothing created, changed or left behind
    (work / "rodir").chmod(0o755)


def test_errors_are_not_wrapped_or_styled(inputs: Path, tmp_path: Path,
                                          monkeypatch: pytest.MonkeyPatch) -> None:
    """A long message is one line however narrow the terminal; brackets in it ('[rad]') stay."""
    monkeypatch.chdir(inputs)
    monkeypatch.setenv("COLUMNS", "40")
    name = "a-rather-long-directory-name-that-is-longer-than-the-terminal/" * 2 + "[rad].csv"
    result = CliRunner().invoke(app, ["validate", T, "--start-q", "1,2", "--report", name])
    assert result.exit_code == 2
    assert result.stderr == "error: --start-q must be 7 comma-separated numbers [rad], got 2\n"
    result = CliRunner().invoke(app, ["validate", name])
    assert result.stderr == f"error: trajectory file {name!r} does not exist\n"


def test_old_outputs_survive_a_failed_export(inputs: Path, tmp_path: Path) -> None:
    """An export that fails after validation (the target's directory turned read-only) keeps the
    previous export, and leaves no temporary or .bak file."""
    work = tmp_path / "w"
    shutil.copytree(inputs, work)
    (work / "rodir").chmod(0o755)
    out = work / "exp" / "t.csv"
    res = CliRunner().invoke(app, ["export", "--trajectory", str(work / T), "-o", str(out)])
    assert res.exit_code == 0, res.output
    before = _snapshot(work / "exp")
    (work / "exp").chmod(0o555)
    try:
        res = CliRunner().invoke(app, ["export", "--trajectory", str(work / "t.yaml"), "-o", str(out)])
    finally:
        (work / "exp").chmod(0o755)
    assert res.exit_code == 2 and "read-only" in res.stderr
    assert _snapshot(work / "exp") == before
    assert not [p for p in os.listdir(work / "exp") if p.endswith((".bak", ".tmp"))]
    json.loads((work / "exp" / "t.csv.manifest.json").read_text())
