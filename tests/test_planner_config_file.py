"""Planner settings from TOML files and ``--set KEY=VALUE``."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from franka_icem.errors import ConfigError
from franka_icem.planners import PlannerConfig
from franka_icem.planners.config_file import load_planner_config, parse_planner_settings


def test_toml_file_sets_planner_and_transfer_fields(tmp_path: Path) -> None:
    path = tmp_path / "p.toml"
    path.write_text(
        "[planner]\nsamples = 100\nelites = 20\nnoise_beta = 2\nkeep_elites = false\n"
        "[planner.transfer]\nelite_split = [5, 10, 5]\nalignment = 'phase'\n"
    )
    cfg = load_planner_config(path)
    assert (cfg.samples, cfg.elites, cfg.noise_beta, cfg.keep_elites) == (100, 20, 2.0, False)
    assert cfg.transfer.elite_split == (5, 10, 5)
    assert cfg.transfer.alignment == "phase"
    assert cfg.horizon == PlannerConfig().horizon  # untouched fields keep their defaults


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("[planner]\nsampels = 3\n", r"unknown field 'planner\.sampels'; valid fields of 'planner': elites"),
        ("[planner]\nsamples = 'many'\n", "field 'planner.samples' = 'many' is invalid; expected an integer"),
        ("[planner]\nkeep_elites = 1\n", "field 'planner.keep_elites' = 1 is invalid; expected true or fals"),
        ("[planer]\nsamples = 3\n", "unknown field 'planer'; valid fields: planner"),
        ("[planner.transfer]\nelite_split = [1, 2]\n",
         r"'planner\.transfer\.elite_split' = \[1, 2\] is invalid; expected a list of 3 items \(integers"),
        ("[planner]\nsamples = 5\nelites = 10\n", "must not exceed samples"),
        ("[planner.transfer]\nalignment = 'sideways'\n",
         "field 'planner.transfer.alignment' = 'sideways' is invalid; valid choices: clamp, stop, phase"),
        ("[planner]\nrobust_score = 3\n", "field 'planner.robust_score' = 3 is invalid; valid choices: mean"),
        ("planner = 3\n", "field 'planner' must be a table, got 3"),
        ("[planner\n", "not valid TOML"),
    ],
)
def test_bad_files_are_rejected(tmp_path: Path, text: str, match: str) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=match):
        load_planner_config(path)


def test_missing_file() -> None:
    with pytest.raises(ConfigError, match="does not exist"):
        load_planner_config("/nonexistent/planner.toml")


def test_set_items() -> None:
    cfg = parse_planner_settings(
        ["fraction_elites_reused=0.5", "use_mean_actions=false", "transfer.alignment=clamp",
         "transfer.elite_split=[6, 10, 4]", "momentum = 0.2"], PlannerConfig())
    assert cfg.fraction_elites_reused == 0.5 and not cfg.use_mean_actions and cfg.momentum == 0.2
    assert cfg.transfer.alignment == "clamp" and cfg.transfer.elite_split == (6, 10, 4)
    with pytest.raises(ConfigError, match="expected KEY=VALUE"):
        parse_planner_settings(["samples"], PlannerConfig())
    with pytest.raises(ConfigError, match=r"--set: unknown field 'planner\.transfer\.sideways'; valid fields "
                                          r"of 'planner\.transfer': alignment"):
        parse_planner_settings(["transfer.sideways=1"], PlannerConfig())


# --- the reference's options and the reference preset (issue 17) -----------------------------------
def test_reference_options_from_a_file(tmp_path: Path) -> None:
    path = tmp_path / "p.toml"
    path.write_text("[planner]\nfraction_elites_kept = 0.3\nnoise_normalisation = 'colorednoise_v2'\n"
                    "[planner.transfer]\nelite_split_mode = 'scaled'\n")
    cfg = load_planner_config(path)
    assert (cfg.fraction_elites_kept, cfg.noise_normalisation) == (0.3, "colorednoise_v2")
    assert cfg.transfer.elite_split_mode == "scaled"


def test_reference_preset_then_the_tables_keys(tmp_path: Path) -> None:
    path = tmp_path / "p.toml"
    path.write_text("[planner]\nelites = 20\nfraction_elites_kept = 0.5\npreset = 'reference'\n")
    base = PlannerConfig(robust_trials=4)
    cfg = load_planner_config(path, base)
    assert cfg == base.with_preset("reference").replace(elites=20, fraction_elites_kept=0.5)
    assert cfg.noise_normalisation == "colorednoise_v1" and cfg.transfer.elite_split_mode == "scaled"
    assert cfg.robust_trials == 4  # a preset changes only its own fields
    ref = parse_planner_settings(["preset=reference"], PlannerConfig())
    assert (ref.fraction_elites_kept, ref.noise_normalisation, ref.transfer.elite_split_mode) == (
        0.3, "colorednoise_v1", "scaled")


def test_defaults_keep_todays_behaviour() -> None:
    cfg = PlannerConfig()
    assert (cfg.fraction_elites_kept, cfg.noise_normalisation, cfg.transfer.elite_split_mode) == (
        1.0, "unit", "counts")


@pytest.mark.parametrize(
    ("items", "match"),
    [
        (["noise_normalisation=pink"], "field 'planner.noise_normalisation' = 'pink' is invalid; valid "
                                       "choices: unit, colorednoise_v1, colorednoise_v2"),
        (["fraction_elites_kept=1.5"], "fraction_elites_kept must be a number in"),
        (["fraction_elites_kept=all"], "'planner.fraction_elites_kept' = 'all' is invalid; expected a num"),
        (["transfer.elite_split_mode=auto"], "field 'planner.transfer.elite_split_mode' = 'auto' is invalid; "
                                             "valid choices: counts, scaled"),
        (["preset=fast"], "field 'planner.preset' = 'fast' is invalid; valid choices: reference"),
        (["transfer.elite_split=[0, 0, 0]", "transfer.elite_split_mode=scaled"], "share > 0"),
    ],
)
def test_bad_reference_options_are_rejected(items: list[str], match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        parse_planner_settings(items, PlannerConfig())


def test_cli_request_takes_the_preset_on_top_of_the_task_defaults() -> None:
    from franka_icem.cli._planner_options import planning_request
    from franka_icem.plan_task import TASK_DEFAULTS

    req = planning_request("slide", settings=["preset=reference", "transfer.elite_split=[6, 14, 0]"],
                           samples=60)
    assert req.config == TASK_DEFAULTS["slide"].config.with_preset("reference").replace(
        samples=60, transfer=dataclasses.replace(
            TASK_DEFAULTS["slide"].config.with_preset("reference").transfer, elite_split=(6, 14, 0)))
    assert req.config.transfer.quotas(req.config.elites) == (3, 7, 0)  # zero fresh, asked for
