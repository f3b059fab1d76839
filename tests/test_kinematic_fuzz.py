"""Seeded differential fuzz of the validator's joint-limit checks.

Random 1 kHz trajectories (smooth jerk-limited motions, cruises just over the velocity limit
towards a position limit followed by hard braking, dithering at a position limit, random walks)
go through :func:`validate_timeline` (kinematics family only) and through a second, independent
implementation of the published FR3 limits written here: the numbers are typed in from Franka's
tables (``/work/shared/reference/fr3.md``, checked against :mod:`franka_icem.limits` below), the
rule from the documentation (backward differences on the robot's 1 kHz clock; every sample
against every bound; the position-dependent bound at both ends of each step; a relative slack of
1e-6 of each bound). Both must flag exactly the same (kind, joint, sample) triples.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from franka_icem.limits import ARM_JOINT_NAMES, FR3_LIMITS
from franka_icem.trajectory_io import Timeline
from franka_icem.validation import ValidationConfig, validate_timeline

DT = 1e-3
SLACK = 1e-6
KINDS = ("position", "velocity", "position_dependent_velocity", "acceleration", "jerk")
N_CASES = 1500
SEED = 21

# --- the published numbers (Franka's limits tables, 2025 and 2022; fr3.md) -----------------------
Q_MAX_2025 = (2.9007, 1.8361, 2.9007, -0.1169, 2.8763, 4.6216, 3.0508)
Q_MIN_2025 = (-2.9007, -1.8361, -2.9007, -3.0770, -2.8763, 0.4398, -3.0508)
Q_MAX_2022 = (2.7437, 1.7837, 2.9007, -0.1518, 2.8065, 4.5169, 3.0159)
Q_MIN_2022 = (-2.7437, -1.7837, -2.9007, -3.0421, -2.8065, 0.5445, -3.0159)
DQ_MAX = (2.62, 2.62, 2.62, 2.62, 5.26, 4.18, 5.26)
DDQ_MAX = (10.0,) * 7
DDDQ_MAX = (5000.0,) * 7
DQ_OFFSET = (0.6599, 0.2517, 0.2000, 0.3533, 0.5757, 0.4878, 0.4628)
DDQ_DEC = (6.0, 2.585, 3.5, 4.0, 17.0, 5.5, 17.0)


@dataclasses.dataclass(frozen=True)
class RefLimits:
    """Per-joint limits as plain tuples, after the margin (docs/validation.md)."""

    q_lo: tuple[float, ...]
    q_hi: tuple[float, ...]
    dq: tuple[float, ...]
    ddq: tuple[float, ...]
    dddq: tuple[float, ...]
    dec: tuple[float, ...]
    offset: tuple[float, ...]


def reference_limits(margin: float, padding: float) -> RefLimits:
    """Intersection of the two position tables, moved in by ``min(padding, (1 - margin) * half
    range)``; velocity, acceleration, jerk and the braking deceleration times ``margin``."""
    lo = [max(a, b) for a, b in zip(Q_MIN_2025, Q_MIN_2022, strict=True)]
    hi = [min(a, b) for a, b in zip(Q_MAX_2025, Q_MAX_2022, strict=True)]
    shift = [min(padding, (1.0 - margin) * (h - lw) / 2.0) for lw, h in zip(lo, hi, strict=True)]
    return RefLimits(
        q_lo=tuple(lw + s for lw, s in zip(lo, shift, strict=True)),
        q_hi=tuple(h - s for h, s in zip(hi, shift, strict=True)),
        dq=tuple(margin * x for x in DQ_MAX), ddq=tuple(margin * x for x in DDQ_MAX),
        dddq=tuple(margin * x for x in DDDQ_MAX), dec=tuple(margin * x for x in DDQ_DEC),
        offset=DQ_OFFSET,
    )


def _outside(value: float, lo: float, hi: float) -> bool:
    """Outside [lo, hi] by more than the relative slack of the bound it breaks."""
    return value > hi + SLACK * abs(hi) or value < lo - SLACK * abs(lo)


def _pd_bounds(lim: RefLimits, j: int, q: float) -> tuple[float, float]:
    """Franka's position-dependent velocity bounds of joint ``j`` at position ``q``."""
    up = math.sqrt(max(0.0, 2.0 * lim.dec[j] * (lim.q_hi[j] - q)))
    down = math.sqrt(max(0.0, 2.0 * lim.dec[j] * (q - lim.q_lo[j])))
    upper = min(lim.dq[j], max(0.0, up - lim.offset[j]))
    lower = max(-lim.dq[j], min(0.0, lim.offset[j] - down))
    return lower, upper


def reference_violations(q: np.ndarray, lim: RefLimits) -> set[tuple[str, int, int]]:
    """(kind, joint, row) of every sample that breaks a bound: a plain loop over samples."""
    out: set[tuple[str, int, int]] = set()
    rows = [list(map(float, r)) for r in q]
    n = len(rows)
    for j in range(7):
        x = [r[j] for r in rows]
        v = [math.nan] + [(x[k] - x[k - 1]) / DT for k in range(1, n)]
        a = [math.nan, math.nan] + [(v[k] - v[k - 1]) / DT for k in range(2, n)]
        jk = [math.nan] * 3 + [(a[k] - a[k - 1]) / DT for k in range(3, n)]
        for k in range(n):
            if _outside(x[k], lim.q_lo[j], lim.q_hi[j]):
                out.add(("position", j, k))
            if k >= 1:
                if _outside(v[k], -lim.dq[j], lim.dq[j]):
                    out.add(("velocity", j, k))
                # the joint passes every position between the two samples: both ends' bounds hold
                for qq in (x[k - 1], x[k]):
                    lower, upper = _pd_bounds(lim, j, qq)
                    if _outside(v[k], lower, upper):
                        out.add(("position_dependent_velocity", j, k))
            if k >= 2 and _outside(a[k], -lim.ddq[j], lim.ddq[j]):
                out.add(("acceleration", j, k))
            if k >= 3 and _outside(jk[k], -lim.dddq[j], lim.dddq[j]):
                out.add(("jerk", j, k))
    return out


def validator_violations(q: np.ndarray, cfg: ValidationConfig) -> set[tuple[str, int, int]]:
    """The same triples from the validator's report (each run expanded to its samples)."""
    tl = Timeline(t=np.arange(q.shape[0]) * DT, q=q, dq=None, ddq=None, joint_names=ARM_JOINT_NAMES,
                  segment=np.zeros(q.shape[0], dtype=np.int64))
    report = validate_timeline(tl, cfg)
    out: set[tuple[str, int, int]] = set()
    for v in report.violations:
        if v.kind in KINDS:
            j = ARM_JOINT_NAMES.index(v.joint or "")
            out.update((v.kind, j, r) for r in range(v.sample, v.sample + v.count))
    return out


# --- random trajectories --------------------------------------------------------------------
def _integrate(q0: np.ndarray, v0: np.ndarray, acc: np.ndarray) -> np.ndarray:
    v = v0 + np.cumsum(acc, axis=0) * DT
    return np.vstack([q0, q0 + np.cumsum(v, axis=0) * DT])


def _smooth(rng: np.random.Generator, lim: RefLimits) -> np.ndarray:
    n = int(rng.integers(30, 250))
    q0 = rng.uniform(np.array(lim.q_lo) + 0.05, np.array(lim.q_hi) - 0.05)
    jerk = np.repeat(rng.uniform(-1.3, 1.3, (n // 10 + 1, 7)), 10, axis=0)[: n - 1] * np.array(lim.dddq)
    acc = np.cumsum(jerk, axis=0) * DT
    return _integrate(q0, rng.uniform(-0.5, 0.5, 7) * np.array(lim.dq), acc)


def _cruise_and_brake(rng: np.random.Generator, lim: RefLimits) -> np.ndarray:
    """The issue's construction: a cruise within a few 1e-6 of dq_max towards a position limit
    until the position-dependent bound there is a little below dq_max, then hard braking."""
    j = int(rng.integers(0, 7))
    sign = 1.0 if rng.random() < 0.5 else -1.0
    v_cruise = lim.dq[j] * (1.0 + rng.uniform(-3e-6, 3e-6))
    gap = rng.uniform(0.0, 4e-4)
    room = (lim.dq[j] - gap + lim.offset[j]) ** 2 / (2.0 * lim.dec[j])
    end = lim.q_hi[j] - room if sign > 0 else lim.q_lo[j] + room
    cruise = int(rng.integers(5, 60))
    decel = rng.uniform(0.5, 1.6) * lim.ddq[j]
    if rng.random() < 0.5:  # jerk-limited braking: the rest of the motion is within the limits
        decel = min(decel, 0.95 * lim.ddq[j])
        ramp = np.minimum(0.95 * lim.dddq[j] * DT * np.arange(1, 2000), decel)
    else:  # hard braking
        ramp = np.full(1999, decel)
    brake = v_cruise - np.cumsum(ramp) * DT
    speed = np.concatenate([np.full(cruise, v_cruise), brake[brake > 0][:300]])
    q = np.tile(rng.uniform(np.array(lim.q_lo) + 0.3, np.array(lim.q_hi) - 0.3), (speed.size + 1, 1))
    q[:, j] = end - sign * v_cruise * DT * cruise + sign * np.concatenate([[0.0], np.cumsum(speed) * DT])
    return q


def _at_position_limit(rng: np.random.Generator, lim: RefLimits) -> np.ndarray:
    n = int(rng.integers(20, 120))
    q0 = rng.uniform(np.array(lim.q_lo) + 0.2, np.array(lim.q_hi) - 0.2)
    j = int(rng.integers(0, 7))
    q0[j] = (lim.q_hi[j] if rng.random() < 0.5 else lim.q_lo[j]) + rng.normal(0.0, 1e-5)
    q = np.tile(q0, (n, 1))
    q[:, j] += np.cumsum(rng.normal(0.0, 2e-6, n))
    return q


def _random_walk(rng: np.random.Generator, lim: RefLimits) -> np.ndarray:
    n = int(rng.integers(10, 80))
    q0 = rng.uniform(np.array(lim.q_lo) + 0.1, np.array(lim.q_hi) - 0.1)
    steps = rng.normal(0.0, 1.0, (n - 1, 7)) * np.array(lim.dq) * DT * rng.uniform(0.001, 1.2)
    return np.vstack([q0, q0 + np.cumsum(steps, axis=0)])


GENERATORS = (_smooth, _cruise_and_brake, _at_position_limit, _random_walk)


def test_the_typed_in_numbers_are_the_projects_limits() -> None:
    """The reference's numbers (typed in from the tables) equal franka_icem.limits'."""
    raw = reference_limits(1.0, 0.0)
    np.testing.assert_array_equal(raw.q_lo, FR3_LIMITS.q_min)
    np.testing.assert_array_equal(raw.q_hi, FR3_LIMITS.q_max)
    for mine, theirs in ((raw.dq, FR3_LIMITS.dq_max), (raw.ddq, FR3_LIMITS.ddq_max),
                         (raw.dddq, FR3_LIMITS.dddq_max), (raw.dec, FR3_LIMITS.ddq_dec),
                         (raw.offset, FR3_LIMITS.dq_offset)):
        np.testing.assert_array_equal(mine, theirs)
    scaled = reference_limits(0.9, 0.02)
    used = ValidationConfig().joint_limits
    np.testing.assert_allclose(scaled.q_hi, used.q_max, rtol=0, atol=1e-15)
    np.testing.assert_allclose(scaled.dq, used.dq_max, rtol=1e-15)
    np.testing.assert_allclose(scaled.dec, used.ddq_dec, rtol=1e-15)


@pytest.mark.parametrize(("margin", "padding"), [(1.0, 0.0), (0.9, 0.02)])
def test_kinematic_checks_agree_with_an_independent_implementation(margin: float, padding: float) -> None:
    rng = np.random.default_rng([SEED, int(margin * 100)])
    lim = reference_limits(margin, padding)
    cfg = ValidationConfig(margin=margin, position_padding=padding, checks=("kinematics",),
                           max_violations_per_check=10**9)
    disagreements = []
    flagged = {k: 0 for k in KINDS}
    for case in range(N_CASES):
        gen = GENERATORS[case % len(GENERATORS)]
        q = gen(rng, lim)
        want = reference_violations(q, lim)
        got = validator_violations(q, cfg)
        for kind in {k for k, _, _ in want}:
            flagged[kind] += 1
        if want != got:
            disagreements.append((case, gen.__name__, sorted(want - got)[:3], sorted(got - want)[:3]))
    assert not disagreements, f"{len(disagreements)} of {N_CASES} cases differ, e.g. {disagreements[:3]}"
    # the fuzz reaches every bound, and also passes trajectories that break none
    assert all(n > 20 for n in flagged.values()), flagged
