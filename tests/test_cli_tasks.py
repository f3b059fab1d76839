"""``franka-icem tasks`` and ``franka-icem show``."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from franka_icem.cli import app
from franka_icem.tasks import TASK_NAMES

ROOT = Path(__file__).resolve().parents[1]


def test_tasks_lists_every_task() -> None:
    result = CliRunner().invoke(app, ["tasks", "--json"])
    assert result.exit_code == 0, result.output
    rows = json.loads(result.output)
    assert [r["name"] for r in rows] == list(TASK_NAMES)
    stack = rows[TASK_NAMES.index("stack")]
    assert stack["objects"] == 2 and stack["episode_length"] == 1000 and stack["requires_rest"]
    assert stack["defaults"]["planner"] == "icem-tl" and stack["defaults"]["max_steps"] == 250
    push = rows[TASK_NAMES.index("push")]
    assert push["defaults"]["robust_trials"] == 4 and push["physics"] == {"timestep": 0.001, "substeps": 40}
    table = CliRunner().invoke(app, ["tasks"])
    assert table.exit_code == 0 and "shelf2" in table.output


@pytest.mark.parametrize("columns", ["80", "40"])
def test_task_names_are_never_cut_off_a_terminal(columns: str) -> None:
    """Issue 21 item 14: `franka-icem tasks | grep pick_and_place` must find the task."""
    result = CliRunner().invoke(app, ["tasks"], env={"COLUMNS": columns})
    assert result.exit_code == 0, result.output
    for name in TASK_NAMES:
        assert any(line.split("│")[1].strip() == name for line in result.output.splitlines()
                   if line.count("│") > 2), name
    piped = subprocess.run([sys.executable, "-m", "franka_icem", "tasks"], cwd=ROOT, capture_output=True,
                           text=True, timeout=120, env={**os.environ, "COLUMNS": columns})
    assert [n for n in TASK_NAMES if n not in piped.stdout] == []


def _show(*args: str) -> subprocess.CompletedProcess[str]:
    # rendering needs MUJOCO_GL set before MuJoCo is imported: run in a fresh interpreter
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    return subprocess.run([sys.executable, "-m", "franka_icem", "show", *args], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=120)


def test_show_renders_a_png(tmp_path: Path) -> None:
    out = tmp_path / "stack.png"
    proc = _show("--task", "stack", "--seed", "3", "--width", "320", "--height", "240", "-o", str(out))
    if proc.returncode != 0 and "OpenGL" in proc.stderr + proc.stdout:
        pytest.skip(f"no offscreen OpenGL here: {proc.stderr.strip()[-200:]}")
    assert proc.returncode == 0, proc.stderr + proc.stdout
    data = out.read_bytes()
    assert data.startswith(b"\x89PNG\r\n\x1a\n")
    assert int.from_bytes(data[16:20], "big") == 320 and int.from_bytes(data[20:24], "big") == 240


def test_show_with_a_twin_file_for_another_task_fails(tmp_path: Path) -> None:
    proc = _show("--task", "push", "--twin", str(ROOT / "scenes" / "stack.toml"), "-o",
                 str(tmp_path / "x.png"))
    assert proc.returncode == 2
    assert "does not match the twin file" in proc.stderr + proc.stdout


def test_show_bad_twin_file_reports_the_field(tmp_path: Path) -> None:
    bad = ROOT / "tests" / "data" / "twins" / "wrong_type_mass.toml"
    proc = _show("--twin", str(bad), "-o", str(tmp_path / "x.png"))
    assert proc.returncode == 2
    assert "objects[0].mass" in proc.stderr + proc.stdout


def test_every_task_renders_in_twin_and_fr3_scene(tmp_path: Path) -> None:
    script = (
        "from franka_icem.tasks import TASK_NAMES\n"
        "from franka_icem.twin import default_twin\n"
        "from franka_icem.twin.render import RenderConfig, render_scene\n"
        "for name in TASK_NAMES:\n"
        "    for fr3 in (False, True):\n"
        "        img = render_scene(default_twin(name), RenderConfig(fr3=fr3, width=64, height=48))\n"
        "        assert img.shape == (48, 64, 3) and img.std() > 5, (name, fr3)\n"
        "print('ok')\n"
    )
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    proc = subprocess.run([sys.executable, "-c", script], cwd=ROOT, env=env, capture_output=True,
                          text=True, timeout=300)
    if proc.returncode != 0 and "OpenGL" in proc.stderr:
        pytest.skip(f"no offscreen OpenGL here: {proc.stderr.strip()[-200:]}")
    assert proc.returncode == 0 and proc.stdout.strip() == "ok", proc.stderr


def test_resolve_twin() -> None:
    from franka_icem.errors import ConfigError
    from franka_icem.twin.config import resolve_twin

    assert resolve_twin("push", None).task == "push"
    assert resolve_twin(None, ROOT / "scenes" / "stack.toml").task == "stack"
    with pytest.raises(ConfigError, match="give --task"):
        resolve_twin(None, None)
