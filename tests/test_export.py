"""Export: manifest hashes, refusal of failing trajectories, atomicity, the CLI."""

from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose
from typer.testing import CliRunner

from franka_icem.cli import app
from franka_icem.errors import ValidationFailed
from franka_icem.export import export_trajectory, load_manifest, manifest_path, verify_manifest
from franka_icem.export import exporter as exporter_module
from franka_icem.io_utils import sha256_file
from franka_icem.joint_trajectory import JointTrajectory
from franka_icem.trajectory_io import FORMATS, default_suffix, read_trajectory, write_trajectory
from franka_icem.validation import ValidationConfig, ValidationReport, validate_trajectory
from tests.trajectory_factory import pick_place_trajectory

CONFIG = ValidationConfig()


@pytest.fixture(scope="module")
def traj() -> JointTrajectory:
    return pick_place_trajectory()


@pytest.fixture(scope="module")
def report(traj: JointTrajectory) -> ValidationReport:
    rep = validate_trajectory(traj, CONFIG)
    assert rep.passed, rep.summary()
    return rep


@pytest.fixture(scope="module")
def failing() -> tuple[JointTrajectory, ValidationReport]:
    bad = pick_place_trajectory(scale=1.0)  # at the raw limits: over the 0.9 margin
    rep = validate_trajectory(bad, CONFIG)
    assert not rep.passed
    return bad, rep


@pytest.mark.parametrize("fmt", FORMATS)
def test_export_writes_files_and_a_manifest_whose_hashes_match(
    traj: JointTrajectory, report: ValidationReport, fmt: str, tmp_path: Path
) -> None:
    out = tmp_path / f"stack{default_suffix(fmt)}"
    result = export_trajectory(traj, fmt, out, report, source_plan=None)
    assert result.passed and not result.forced
    assert result.manifest == manifest_path(out) and result.manifest.is_file()
    manifest = load_manifest(result.manifest)
    assert manifest["status"] == "validated" and manifest["validation_passed"] is True
    assert [f["path"] for f in manifest["files"]] == [p.name for p in result.files]
    for entry, path in zip(manifest["files"], result.files, strict=True):
        assert entry["sha256"] == sha256_file(path)
        assert entry["bytes"] == path.stat().st_size
    assert verify_manifest(result.manifest) == []
    assert manifest["margins"]["margin"] == CONFIG.margin
    assert manifest["limits"]["used"]["dq_max"] == pytest.approx(CONFIG.joint_limits.dq_max.tolist())
    assert manifest["validation"]["passed"] is True
    assert "numpy" in manifest["software"]
    back = read_trajectory(out)
    for a, b in zip(traj.segments, back.segments, strict=True):
        assert_allclose(b.q, a.q, rtol=0, atol=0.5e-12)
    # tampering is detected
    with open(result.files[0], "ab") as fh:
        fh.write(b"\n")
    assert verify_manifest(result.manifest)


def test_export_refuses_a_failing_trajectory_and_writes_nothing(
    failing: tuple[JointTrajectory, ValidationReport], tmp_path: Path
) -> None:
    bad, rep = failing
    with pytest.raises(ValidationFailed, match="fails validation") as info:
        export_trajectory(bad, "csv", tmp_path / "bad.csv", rep)
    assert info.value.report is rep
    assert list(tmp_path.iterdir()) == []


def test_force_writes_a_failing_trajectory_marked_as_failed(
    failing: tuple[JointTrajectory, ValidationReport], tmp_path: Path
) -> None:
    bad, rep = failing
    result = export_trajectory(bad, "libfranka", tmp_path / "bad.csv", rep, force=True)
    assert result.forced and not result.passed
    manifest = load_manifest(result.manifest)
    assert manifest["status"] == "FAILED_VALIDATION_FORCED"
    assert manifest["forced"] is True and manifest["validation"]["passed"] is False
    assert manifest["validation"]["counts"]["jerk"] > 0
    assert verify_manifest(result.manifest) == []


def _listing(path: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(path.iterdir())}


@pytest.mark.parametrize("fail_at", [1, 2, 3])
def test_interrupted_export_leaves_nothing_behind(
    traj: JointTrajectory, report: ValidationReport, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
    fail_at: int,
) -> None:
    """Interrupt the k-th rename (CSV, sidecar, manifest): no new file, no temporary remains."""
    real_replace = os.replace
    calls = {"n": 0}

    def flaky_replace(src: str | os.PathLike[str], dst: str | os.PathLike[str]) -> None:
        if str(src).endswith(".tmp"):
            calls["n"] += 1
            if calls["n"] == fail_at:
                raise KeyboardInterrupt("simulated interruption")
        real_replace(src, dst)

    monkeypatch.setattr(exporter_module.os, "replace", flaky_replace)
    with pytest.raises(KeyboardInterrupt):
        export_trajectory(traj, "libfranka", tmp_path / "t.csv", report)
    assert list(tmp_path.iterdir()) == []


def test_interrupted_overwrite_restores_the_previous_export(
    traj: JointTrajectory, report: ValidationReport, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    export_trajectory(traj, "libfranka", tmp_path / "t.csv", report)
    before = _listing(tmp_path)
    other = pick_place_trajectory(scale=0.4)
    other_report = validate_trajectory(other, CONFIG)
    real_replace = os.replace
    calls = {"n": 0}

    def flaky_replace(src: str | os.PathLike[str], dst: str | os.PathLike[str]) -> None:
        if str(src).endswith(".tmp"):
            calls["n"] += 1
            if calls["n"] == 3:  # the manifest: CSV and sidecar are already in place
                raise OSError("disk full")
        real_replace(src, dst)

    monkeypatch.setattr(exporter_module.os, "replace", flaky_replace)
    with pytest.raises(OSError, match="disk full"):
        export_trajectory(other, "libfranka", tmp_path / "t.csv", other_report)
    assert _listing(tmp_path) == before


def test_failure_while_staging_leaves_nothing(
    traj: JointTrajectory, report: ValidationReport, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    def broken_hash(path: object) -> str:
        raise OSError("read error")

    monkeypatch.setattr(exporter_module, "sha256_file", broken_hash)
    with pytest.raises(OSError, match="read error"):
        export_trajectory(traj, "csv", tmp_path / "t.csv", report)
    assert list(tmp_path.iterdir()) == []


# --- command line ------------------------------------------------------------------------------
runner = CliRunner()


def test_cli_validate_and_export(traj: JointTrajectory, tmp_path: Path) -> None:
    src = tmp_path / "t.json"
    write_trajectory(traj, src, "json")
    res = runner.invoke(app, ["validate", str(src)])
    assert res.exit_code == 0, res.output
    assert "PASSED" in res.output
    res = runner.invoke(app, ["validate", str(src), "--json"])
    assert res.exit_code == 0
    data = json.loads(res.output)
    assert data["passed"] is True and data["violations"] == []
    assert {c["name"] for c in data["checks"]} >= {"kinematics", "dynamics", "self_collision"}
    out = tmp_path / "t.csv"
    res = runner.invoke(app, ["export", "--format", "csv", "--trajectory", str(src), "-o", str(out)])
    assert res.exit_code == 0, res.output
    assert out.is_file() and manifest_path(out).is_file()
    assert verify_manifest(manifest_path(out)) == []
    res = runner.invoke(app, ["validate", str(out)])
    assert res.exit_code == 0, res.output


def test_cli_refuses_and_forces(failing: tuple[JointTrajectory, ValidationReport], tmp_path: Path) -> None:
    bad, _ = failing
    src = tmp_path / "bad.json"
    write_trajectory(bad, src, "json")
    res = runner.invoke(app, ["validate", str(src), "--json"])
    assert res.exit_code == 1
    data = json.loads(res.output)
    assert data["passed"] is False and data["counts"]["jerk"] > 0
    out = tmp_path / "bad.yaml"
    res = runner.invoke(app, ["export", "--format", "ros2", "--trajectory", str(src), "-o", str(out)])
    assert res.exit_code == 1
    assert "not exported" in _text(res.output)
    assert not out.exists() and not manifest_path(out).exists()
    res = runner.invoke(app, ["export", "--format", "ros2", "--trajectory", str(src), "-o", str(out),
                              "--force"])
    assert res.exit_code == 0, res.output
    assert load_manifest(manifest_path(out))["status"] == "FAILED_VALIDATION_FORCED"


def _text(output: str) -> str:
    return " ".join(output.split())  # rich wraps long lines


def test_cli_errors_are_clear(tmp_path: Path) -> None:
    res = runner.invoke(app, ["validate", str(tmp_path / "missing.csv")])
    assert res.exit_code == 2 and "does not exist" in _text(res.output)
    res = runner.invoke(app, ["export", "--format", "xml", "--trajectory", str(tmp_path / "x.csv")])
    assert res.exit_code == 2 and "valid: csv, libfranka, ros2, json" in _text(res.output)
    res = runner.invoke(app, ["validate", str(tmp_path / "x.csv"), "--skip", "nonsense"])
    assert res.exit_code == 2 and "unknown check family" in _text(res.output)
    res = runner.invoke(app, ["validate", str(tmp_path / "x.csv"), "--start-q", "1,2,3"])
    assert res.exit_code == 2 and "7 comma-separated" in _text(res.output)
    res = runner.invoke(app, ["export", "--plan", str(tmp_path / "missing.plan.json")])
    assert res.exit_code == 2 and "does not exist" in _text(res.output)


def test_start_configuration_option(traj: JointTrajectory, tmp_path: Path) -> None:
    src = tmp_path / "t.csv"
    write_trajectory(traj, src, "csv")
    q0 = ",".join(f"{x:.9f}" for x in traj.start_q)
    assert runner.invoke(app, ["validate", str(src), "--start-q", q0]).exit_code == 0
    shifted = ",".join(f"{x:.9f}" for x in traj.start_q + np.array([0.01, 0, 0, 0, 0, 0, 0]))
    res = runner.invoke(app, ["validate", str(src), "--start-q", shifted, "--json"])
    assert res.exit_code == 1
    kinds = {v["kind"] for v in json.loads(res.output)["violations"]}
    assert kinds == {"start_configuration"}


# --- from a plan: IK, time parameterisation, validation, export ----------------------------------
PLANS = Path(__file__).parent / "data" / "plans"


@pytest.fixture(scope="module")
def plan_export(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``franka-icem export --format csv`` with the newest plan under trajectories/."""
    import shutil

    root = tmp_path_factory.mktemp("trajectories")
    shutil.copy(PLANS / "stack.plan.json", root / "stack.plan.json")
    old = os.environ.get("FRANKA_ICEM_TRAJECTORIES")
    os.environ["FRANKA_ICEM_TRAJECTORIES"] = str(root)
    try:
        res = runner.invoke(app, ["export", "--format", "csv"])
    finally:
        if old is None:
            del os.environ["FRANKA_ICEM_TRAJECTORIES"]
        else:
            os.environ["FRANKA_ICEM_TRAJECTORIES"] = old
    assert res.exit_code == 0, res.output
    return root / "stack.csv"


def test_export_from_the_newest_plan(plan_export: Path) -> None:
    manifest = load_manifest(manifest_path(plan_export))
    assert manifest["status"] == "validated"
    assert manifest["source_plan"]["path"].endswith("stack.plan.json")
    assert manifest["source_plan"]["file_sha256"] == sha256_file(plan_export.parent / "stack.plan.json")
    assert manifest["validation"]["checks"]["plan"] == "passed"
    assert manifest["robot_model"]["urdf_sha256"]
    assert verify_manifest(manifest_path(plan_export)) == []
    traj = read_trajectory(plan_export)
    assert [a.kind for a in traj.gripper_actions] == ["move", "grasp", "move", "grasp", "move"]


def test_plan_checks_catch_a_trajectory_that_does_not_follow_its_plan(plan_export: Path) -> None:
    from franka_icem.cartesian_plan import load_plan
    from franka_icem.validation import validate_file

    plan = load_plan(PLANS / "stack.plan.json")
    assert validate_file(plan_export, CONFIG, plan=plan).passed
    moved = dataclasses.replace(plan, tcp=plan.tcp + np.array([0.0, 0.03, 0.0]))
    report = validate_file(plan_export, CONFIG, plan=moved)
    assert {"plan_point_missed"} <= report.kinds()
    other = load_plan(PLANS / "push.plan.json")
    report = validate_file(plan_export, CONFIG, plan=other)
    assert not report.passed and report.kinds() & {"plan_point_missed", "plan_deviation",
                                                   "plan_gripper_mismatch"}
    flipped = dataclasses.replace(plan, gripper=np.where(np.arange(plan.num_steps) > plan.num_steps - 5,
                                                         -1.0, plan.gripper))
    assert "plan_gripper_mismatch" in validate_file(plan_export, CONFIG, plan=flipped).kinds()


def test_twin_scene_becomes_obstacles() -> None:
    from franka_icem.paths import scenes_dir
    from franka_icem.validation.scene import obstacles_from_twin

    boxes = obstacles_from_twin(scenes_dir() / "stack.toml")
    assert [b.name for b in boxes] == ["table"]  # object starts are sampled: unknown without a plan
    table = boxes[0]
    assert_allclose(table.position + np.array([0, 0, table.half_extents[2]]), [0.45, 0.0, 0.0], atol=1e-12)
    assert_allclose(table.half_extents, [0.65, 0.6, 0.02])
    from franka_icem.cartesian_plan import load_plan

    plan = load_plan(PLANS / "stack.plan.json")
    episode = {"object_start": [[0.5, 0.1, 0.025, 1, 0, 0, 0], [0.45, -0.1, 0.025, 1, 0, 0, 0]],
               "object_size": [[0.05, 0.05, 0.05]] * 2}
    with_objects = obstacles_from_twin(scenes_dir() / "stack.toml",
                                       dataclasses.replace(plan, metadata={"episode": episode}))
    objects = [b for b in with_objects if b.kind == "object"]
    assert [b.name for b in objects] == ["object0", "object1"]
    assert_allclose(objects[1].position, [0.45, -0.1, 0.025])
    assert objects[0].mass == pytest.approx(0.1)
    shelf = obstacles_from_twin(scenes_dir() / "shelf1.toml")
    assert any(b.kind == "shelf" for b in shelf)


# --- files for other users, plans that belong to the trajectory, unwritable outputs -------------
@pytest.mark.parametrize("umask", [0o022, 0o027])
def test_exported_files_get_the_umasks_permissions(traj: JointTrajectory, report: ValidationReport,
                                                  tmp_path: Path, umask: int) -> None:
    """Issue 21 item 13: exports were 0600 whatever the umask, so a ROS node running as another
    user could not read them; every writer now gives new files ``0o666 & ~umask``."""
    from franka_icem.io_utils import atomic_write_text

    old = os.umask(umask)
    try:
        written = []
        for fmt in FORMATS:
            result = export_trajectory(traj, fmt, tmp_path / fmt / f"t{default_suffix(fmt)}", report)
            written += [*result.files, result.manifest]
        written.append(atomic_write_text(tmp_path / "report.json", "{}\n"))
    finally:
        os.umask(old)
    assert len(written) == 10
    for path in written:
        assert path.stat().st_mode & 0o777 == 0o666 & ~umask, path


def test_export_checks_that_the_plan_is_the_trajectorys(tmp_path: Path) -> None:
    """Issue 21 item 5: ``export --trajectory T --plan P`` refuses a P that T was not made from
    (as replay does), so the manifest never records a plan hash that disagrees with T's."""
    from franka_icem.cartesian_plan import load_plan
    from franka_icem.errors import ConfigError
    from franka_icem.export.pipeline import export_from_file

    plan = load_plan(PLANS / "push.plan.json")
    mine = dataclasses.replace(pick_place_trajectory(), metadata={"plan_sha256": plan.sha256()})
    other = dataclasses.replace(mine, metadata={"plan_sha256": "f" * 64})
    write_trajectory(mine, tmp_path / "mine.json", "json")
    write_trajectory(other, tmp_path / "other.json", "json")
    cfg = dataclasses.replace(CONFIG, checks=("kinematics",))
    with pytest.raises(ConfigError, match="made from another plan"):
        export_from_file(tmp_path / "other.json", "csv", tmp_path / "other.csv", cfg,
                         plan_path=PLANS / "push.plan.json", force=True)
    assert not (tmp_path / "other.csv").exists()
    result = export_from_file(tmp_path / "mine.json", "csv", tmp_path / "mine.csv", cfg,
                              plan_path=PLANS / "push.plan.json", force=True)
    manifest = load_manifest(result.manifest)
    assert manifest["source_plan"]["plan_sha256"] == manifest["trajectory"]["metadata"]["plan_sha256"]
    # the csv holds no metadata: re-exporting it reads the plan hash from its manifest
    with pytest.raises(ConfigError, match="made from another plan"):
        export_from_file(result.files[0], "json", tmp_path / "again.json", cfg,
                         plan_path=PLANS / "pick_and_place.plan.json", force=True)


def test_a_failed_backup_rename_leaves_no_bak_file(traj: JointTrajectory, report: ValidationReport,
                                                   tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Issue 21 item 9: when moving the old file aside fails, the reserved .bak name is removed
    and the old files stay as they were."""
    export_trajectory(traj, "csv", tmp_path / "t.csv", report)
    before = _listing(tmp_path)
    real_replace = os.replace

    def failing_backup(src: str | os.PathLike[str], dst: str | os.PathLike[str]) -> None:
        if str(dst).endswith(".bak"):
            raise PermissionError(13, "Permission denied")
        real_replace(src, dst)

    monkeypatch.setattr(exporter_module.os, "replace", failing_backup)
    with pytest.raises(OSError, match="Permission denied"):
        export_trajectory(traj, "csv", tmp_path / "t.csv", report)
    assert _listing(tmp_path) == before


def test_paths_with_brackets_print_as_they_are(traj: JointTrajectory, tmp_path: Path) -> None:
    """Issue 21 item 8: output goes through no terminal markup: '[bold]y.csv' is not printed
    as 'y.csv' and '[/x]' does not crash."""
    src = tmp_path / "t.json"
    write_trajectory(traj, src, "json")
    for name in ("[bold]y.csv", "[/x].csv"):
        out = tmp_path / name
        res = runner.invoke(app, ["export", "--trajectory", str(src), "-o", str(out)])
        assert res.exit_code == 0, res.output
        assert f"wrote {out}\n" in res.output and out.is_file()
