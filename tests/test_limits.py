"""franka_icem.limits against the published tables, number for number."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from franka_icem.errors import FrankaIcemError
from franka_icem.limits import (
    FR3_LIMITS,
    HOME_Q,
    POSITION_TABLE_2022,
    POSITION_TABLE_2025,
    RECTANGULAR_LIMITS,
)

# Literal copy of the joint-limit table in shared/reference/fr3.md ("Joint limits"), which collects
# Franka's "Robot and interface specifications" (limits table of 2025-10-14), franka_description
# v1.0.1 joint_limits.yaml (= Franka's 2022 table) and libfranka 0.21 rate_limiting.h.
PUBLISHED = {
    "q_max_2025": [2.9007, 1.8361, 2.9007, -0.1169, 2.8763, 4.6216, 3.0508],
    "q_min_2025": [-2.9007, -1.8361, -2.9007, -3.0770, -2.8763, 0.4398, -3.0508],
    "q_min_2022": [-2.7437, -1.7837, -2.9007, -3.0421, -2.8065, 0.5445, -3.0159],
    "q_max_2022": [2.7437, 1.7837, 2.9007, -0.1518, 2.8065, 4.5169, 3.0159],
    "q_min_rect": [-2.3476, -1.5454, -2.4937, -2.7714, -2.5100, 0.7773, -2.7045],
    "q_max_rect": [2.3476, 1.5454, 2.4937, -0.4226, 2.5100, 4.2841, 2.7045],
    "dq_rect": [2, 1, 1.5, 1.25, 3, 1.5, 3],
    "dq_max": [2.62, 2.62, 2.62, 2.62, 5.26, 4.18, 5.26],
    "ddq_max": [10] * 7,
    "dddq_max": [5000] * 7,
    "tau_max": [87, 87, 87, 87, 12, 12, 12],
    "dtau_max": [1000] * 7,
    "dq_offset": [0.6599, 0.2517, 0.2000, 0.3533, 0.5757, 0.4878, 0.4628],
    "ddq_dec": [6.0, 2.585, 3.5, 4.0, 17.0, 5.5, 17.0],
}

_REPO = Path(__file__).resolve().parents[1]
_FR3_MD_CANDIDATES = (
    Path("/work/shared/reference/fr3.md"),
    _REPO.parent / "shared" / "reference" / "fr3.md",
)


def _fr3_md() -> str | None:
    for path in _FR3_MD_CANDIDATES:
        if path.is_file():
            return path.read_text(encoding="utf-8")
    return None


def _cells(text: str, label: str) -> list[str]:
    """The 7 joint cells of the table row whose first cell starts with ``label``."""
    for line in text.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if cells and cells[0].startswith(label):
            assert len(cells) == 8, line
            return cells[1:]
    raise AssertionError(f"row {label!r} not found in fr3.md")


def _ranges(cells: list[str]) -> tuple[list[float], list[float]]:
    """Parse ``±a`` or ``[lo, hi]`` cells into (lower, upper)."""
    lo, hi = [], []
    for cell in cells:
        if cell.startswith("±"):
            v = float(cell[1:])
            lo.append(-v)
            hi.append(v)
        else:
            m = re.fullmatch(r"\[\s*(-?[\d.]+)\s*,\s*(-?[\d.]+)\s*\]", cell)
            assert m, cell
            lo.append(float(m.group(1)))
            hi.append(float(m.group(2)))
    return lo, hi


def test_limits_module_matches_published_literals() -> None:
    assert_array_equal(POSITION_TABLE_2025[0], PUBLISHED["q_min_2025"])
    assert_array_equal(POSITION_TABLE_2025[1], PUBLISHED["q_max_2025"])
    assert_array_equal(POSITION_TABLE_2022[0], PUBLISHED["q_min_2022"])
    assert_array_equal(POSITION_TABLE_2022[1], PUBLISHED["q_max_2022"])
    assert_array_equal(RECTANGULAR_LIMITS[0], PUBLISHED["q_min_rect"])
    assert_array_equal(RECTANGULAR_LIMITS[1], PUBLISHED["q_max_rect"])
    assert_array_equal(RECTANGULAR_LIMITS[2], PUBLISHED["dq_rect"])
    for name in ("dq_max", "ddq_max", "dddq_max", "tau_max", "dtau_max", "dq_offset", "ddq_dec"):
        assert_array_equal(getattr(FR3_LIMITS, name), PUBLISHED[name], err_msg=name)


def test_position_limits_are_the_intersection_of_both_tables() -> None:
    assert_array_equal(FR3_LIMITS.q_min, np.maximum(PUBLISHED["q_min_2025"], PUBLISHED["q_min_2022"]))
    assert_array_equal(FR3_LIMITS.q_max, np.minimum(PUBLISHED["q_max_2025"], PUBLISHED["q_max_2022"]))
    # the rectangular box lies inside the intersection
    assert np.all(RECTANGULAR_LIMITS[0] >= FR3_LIMITS.q_min)
    assert np.all(RECTANGULAR_LIMITS[1] <= FR3_LIMITS.q_max)
    assert np.all((HOME_Q >= FR3_LIMITS.q_min) & (HOME_Q <= FR3_LIMITS.q_max))


def test_home_pose_is_frankas_ready_pose() -> None:
    assert_allclose(HOME_Q, [0, -math.pi / 4, 0, -3 * math.pi / 4, 0, math.pi / 2, math.pi / 4], atol=0)


def test_limits_match_fr3_md_tables_when_present() -> None:
    text = _fr3_md()
    if text is None:
        pytest.skip("shared/reference/fr3.md not found next to the repository")
    num = lambda cells: [float(c) for c in cells]  # noqa: E731
    assert_array_equal(num(_cells(text, "q_max, 2025")), POSITION_TABLE_2025[1])
    assert_array_equal(num(_cells(text, "q_min, 2025")), POSITION_TABLE_2025[0])
    lo, hi = _ranges(_cells(text, "q range, 2022"))
    assert_array_equal(lo, POSITION_TABLE_2022[0])
    assert_array_equal(hi, POSITION_TABLE_2022[1])
    lo, hi = _ranges(_cells(text, '"rectangular" q '))
    assert_array_equal(lo, RECTANGULAR_LIMITS[0])
    assert_array_equal(hi, RECTANGULAR_LIMITS[1])
    assert_array_equal(num(_cells(text, '"rectangular" dq')), RECTANGULAR_LIMITS[2])
    for label, name in (("dq_max", "dq_max"), ("ddq_max", "ddq_max"), ("dddq_max", "dddq_max"),
                        ("tau_max", "tau_max"), ("dtau_max", "dtau_max"),
                        ("dq_offset", "dq_offset"), ("ddq_dec", "ddq_dec")):
        assert_array_equal(num(_cells(text, label)), getattr(FR3_LIMITS, name), err_msg=label)


@pytest.mark.parametrize("margin", [0.0, -0.1, 1.0001, 2.0, float("nan"), float("inf")])
def test_with_margin_rejects_values_outside_unit_interval(margin: float) -> None:
    with pytest.raises(FrankaIcemError, match=re.escape(repr(margin))):
        FR3_LIMITS.with_margin(margin)


def test_with_margin_rejects_negative_padding() -> None:
    with pytest.raises(FrankaIcemError, match=r"-0\.1"):
        FR3_LIMITS.with_margin(0.5, position_padding=-0.1)


def test_with_margin_scales_rates_and_shrinks_positions() -> None:
    lim = FR3_LIMITS.with_margin(0.5, position_padding=0.02)
    assert_allclose(lim.dq_max, 0.5 * FR3_LIMITS.dq_max, rtol=1e-15)
    assert_allclose(lim.dddq_max, 0.5 * FR3_LIMITS.dddq_max, rtol=1e-15)
    assert_allclose(lim.q_min, FR3_LIMITS.q_min + 0.02, rtol=0, atol=1e-15)
    assert_allclose(lim.q_max, FR3_LIMITS.q_max - 0.02, rtol=0, atol=1e-15)
    same = FR3_LIMITS.with_margin(1.0)
    assert_array_equal(same.q_min, FR3_LIMITS.q_min)
    assert_array_equal(same.dq_max, FR3_LIMITS.dq_max)


def test_velocity_bounds_vanish_at_the_position_limits() -> None:
    lo, hi = FR3_LIMITS.velocity_bounds(FR3_LIMITS.q_max)
    assert_array_equal(hi, 0.0)
    lo, hi = FR3_LIMITS.velocity_bounds(FR3_LIMITS.q_min)
    assert_array_equal(lo, 0.0)
    lo, hi = FR3_LIMITS.velocity_bounds(HOME_Q)
    assert np.all(lo < 0) and np.all(hi > 0)
    assert np.all(hi <= FR3_LIMITS.dq_max) and np.all(lo >= -FR3_LIMITS.dq_max)
