"""Without the fetch extra, the Fetch tasks fail with a message that says how to install it
(runs whether or not gymnasium-robotics is installed)."""

from __future__ import annotations

import importlib.util

import pytest

from franka_icem.errors import ConfigError
from franka_icem.fetch import FetchEnv, FetchPlanConfig


def test_missing_gymnasium_robotics_is_a_config_error(monkeypatch: pytest.MonkeyPatch) -> None:
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "gymnasium_robotics" else real(name, *a))
    with pytest.raises(ConfigError, match=r"pip install -e \"\.\[fetch\]\""):
        FetchEnv("fetch_push")
    with pytest.raises(ConfigError, match="unknown Fetch task 'fetch_reach'; valid: fetch_push"):
        FetchPlanConfig(task="fetch_reach")
    with pytest.raises(ConfigError, match="needs transfer_from"):
        FetchPlanConfig(task="fetch_slide", planner="icem-tl")
