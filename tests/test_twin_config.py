"""Twin description files: the shipped defaults load, bad files are rejected with clear messages."""

from __future__ import annotations

import tomllib
from dataclasses import replace
from pathlib import Path

import pytest

from franka_icem.errors import ConfigError
from franka_icem.paths import scenes_dir
from franka_icem.tasks import TASK_NAMES, get_task
from franka_icem.twin.config import TwinConfig, default_twin, load_twin, parse_twin

DATA = Path(__file__).parent / "data" / "twins"

TIMESTEPS = {"push": 0.001, "stack": 0.004, "stack3": 0.004, "shelf1": 0.004, "shelf2": 0.004}
"""[s] the shipped twins' physics steps where not 2 ms (scenes/<task>.toml)."""


@pytest.mark.parametrize("name", TASK_NAMES)
def test_default_twin_loads_for_every_task(name: str) -> None:
    cfg = default_twin(name)
    assert isinstance(cfg, TwinConfig)
    assert cfg.task == name
    assert cfg.n_objects == get_task(name).n_objects
    assert cfg.source == (scenes_dir() / f"{name}.toml").resolve()
    assert cfg.source_sha256 is not None and len(cfg.source_sha256) == 64
    # push steps at the FR3 replay's 1 ms, the pick-and-place tasks at 4 ms, the others at 2 ms
    assert cfg.physics.timestep == TIMESTEPS.get(name, 0.002)
    assert cfg.control_dt == pytest.approx(0.04)
    assert cfg.action_scale == 0.05


def test_every_default_scene_file_is_a_task() -> None:
    files = sorted(p.stem for p in scenes_dir().glob("*.toml"))
    assert files == sorted(TASK_NAMES)


def test_default_twin_unknown_task_lists_choices() -> None:
    with pytest.raises(ConfigError, match="unknown task 'juggle'; valid: reach, push"):
        default_twin("juggle")


def test_slide_table_is_low_friction() -> None:
    assert default_twin("slide").table.friction == pytest.approx(0.1)
    assert default_twin("push").table.friction == pytest.approx(1.0)


@pytest.mark.parametrize(
    ("filename", "fragments"),
    [
        ("missing_table_size.toml", ["missing field 'table.size'", "3 numbers"]),
        ("wrong_type_mass.toml", ["'objects[0].mass'", "'heavy'", "(0, 5] [kg]"]),
        ("object_outside_table.toml", ["objects[0].start", "[0.6, 0.7, 0.0]", "outside the table"]),
        ("overlapping_objects.toml", ["objects[0].start and objects[1].start overlap", "0.028 m",
                                      "0.071 m"]),
        ("unknown_task.toml", ["'task'", "'juggle'", "valid choices: reach, push, slide"]),
        ("unknown_key.toml", ["unknown field 'table.colour'", "center, friction, size, yaw"]),
        ("bounds_inverted.toml", ["'gripper.bounds_high'", "[0.3, 0.3, 0.4]", "bounds_low"]),
        ("shelf_missing.toml", ["task 'shelf1' needs a [shelf]"]),
        ("stack_one_object.toml", ["task 'stack' needs exactly 2 object(s)", "has 1"]),
        ("not_toml.toml", ["is not valid TOML"]),
    ],
)
def test_bad_twin_file_is_rejected_with_a_clear_message(filename: str, fragments: list[str]) -> None:
    with pytest.raises(ConfigError) as info:
        load_twin(DATA / filename)
    message = str(info.value)
    assert filename in message
    for fragment in fragments:
        assert fragment in message, f"{fragment!r} not in {message!r}"


def test_missing_file() -> None:
    with pytest.raises(ConfigError, match=r"twin file .*does_not_exist\.toml.* does not exist"):
        load_twin(DATA / "does_not_exist.toml")


def _push_data() -> dict:  # type: ignore[type-arg]
    return tomllib.loads((scenes_dir() / "push.toml").read_text())


def test_parse_accepts_defaults_for_optional_sections() -> None:
    data = _push_data()
    del data["physics"], data["sampling"]
    del data["objects"][0]["friction"]
    cfg = parse_twin(data)
    assert cfg.physics.substeps == 20 and cfg.sampling.min_gripper_distance == 0.10
    assert cfg.objects[0].friction == 1.0 and cfg.objects[0].shape == "box"


@pytest.mark.parametrize(
    ("path", "value", "fragment"),
    [
        (("physics", "substeps"), 0, "'physics.substeps' = 0"),
        (("physics", "substeps"), 2.5, "expected an integer"),
        (("physics", "timestep"), -0.001, "'physics.timestep' = -0.001"),
        (("objects", 0, "shape"), "sphere", "valid choices: box, cylinder"),
        (("objects", 0, "size"), [0.05, 0.05], "'objects[0].size'"),
        (("goals", "air_probability"), 1.5, "'goals.air_probability' = 1.5"),
        (("gripper", "start"), [0.9, 0.0, 0.1], "'gripper.start'"),
        (("table", "size"), [1.0, True, 0.04], "'table.size'"),
    ],
)
def test_bad_values_name_field_value_and_range(path: tuple, value: object, fragment: str) -> None:  # type: ignore[type-arg]
    data = _push_data()
    node = data
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    with pytest.raises(ConfigError) as info:
        parse_twin(data, origin="mytwin.toml")
    assert fragment in str(info.value)
    assert str(info.value).startswith("mytwin.toml: ")


def test_object_region_outside_workspace_is_rejected() -> None:
    data = _push_data()
    data["objects"][0]["start_low"] = [0.20, -0.15]
    with pytest.raises(ConfigError, match="outside the gripper workspace"):
        parse_twin(data)


def test_start_and_region_together_is_rejected() -> None:
    data = _push_data()
    data["objects"][0]["start"] = [0.5, 0.0, 0.0]
    with pytest.raises(ConfigError, match="both 'start' and 'start_low'"):
        parse_twin(data)


def test_goal_region_outside_table_or_workspace_is_rejected() -> None:
    data = _push_data()
    data["goals"]["high"] = [0.9, 0.15]
    with pytest.raises(ConfigError, match="leaves the gripper workspace"):
        parse_twin(data)


def test_air_goals_above_workspace_are_rejected() -> None:
    data = tomllib.loads((scenes_dir() / "pick_and_place.toml").read_text())
    data["goals"]["height"] = [0.0, 0.45]
    with pytest.raises(ConfigError, match=r"'goals\.height'"):
        parse_twin(data)


def test_shelf_task_rejects_goal_table_and_too_few_layers() -> None:
    data = tomllib.loads((scenes_dir() / "shelf2.toml").read_text())
    data["goals"] = {"low": [0.4, -0.1], "high": [0.6, 0.1]}
    with pytest.raises(ConfigError, match="remove the \\[goals\\] table"):
        parse_twin(data)
    data = tomllib.loads((scenes_dir() / "shelf2.toml").read_text())
    data["shelf"]["layers"] = data["shelf"]["layers"][:1]
    with pytest.raises(ConfigError, match="the shelf has 1 layer"):
        parse_twin(data)


def test_shelf_board_below_table_is_rejected() -> None:
    data = tomllib.loads((scenes_dir() / "shelf1.toml").read_text())
    data["shelf"]["layers"][0]["center"] = [0.455, 0.20, 0.01]
    with pytest.raises(ConfigError, match="underside at or below the table top"):
        parse_twin(data)


def test_yawed_table_edge_check() -> None:
    import math

    cfg = default_twin("push")
    table = replace(cfg.table, yaw=0.5)
    corner = [cfg.table.center[0] + 0.64, cfg.table.center[1] + 0.59]
    assert bool(cfg.table.contains_xy(corner))
    assert not bool(table.contains_xy(corner))  # the yawed table no longer covers the corner
    # a point on the yawed table's local x axis, just inside its half length
    p = [table.center[0] + 0.64 * math.cos(0.5), table.center[1] + 0.64 * math.sin(0.5)]
    assert bool(table.contains_xy(p))
    assert not bool(table.contains_xy(p, margin=0.02))
