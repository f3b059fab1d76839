"""Robustness: in how many plausible versions of the real table does a trajectory still do its task?

:func:`score_robustness` replays an exported trajectory open loop on N FR3 scenes drawn from the
twin's ``[robustness]`` envelope (:class:`~franka_icem.scene.config.RobustnessEnvelope`: object
pose and size, friction, mass, table height, hand-call and tracking delays) and reports the
success rate with its Wilson interval, the failures by kind and the worst trial with the seed
that reproduces it. ``franka-icem robustness`` and ``franka-icem pipeline --robustness N`` call it;
see docs/replay.md, "Robustness".
"""

from __future__ import annotations

from franka_icem.robustness.envelope import (
    Perturbation,
    draw_perturbation,
    perturb_replay_config,
    perturb_scene,
)
from franka_icem.robustness.failures import DROP_DISTANCE, FAILURE_KINDS, dropped_objects, failure_kinds
from franka_icem.robustness.score import (
    MAX_TRIALS,
    RobustnessReport,
    TrialResult,
    replay_trial,
    score_file,
    score_robustness,
)

__all__ = [
    "DROP_DISTANCE",
    "FAILURE_KINDS",
    "MAX_TRIALS",
    "Perturbation",
    "RobustnessReport",
    "TrialResult",
    "draw_perturbation",
    "dropped_objects",
    "failure_kinds",
    "perturb_replay_config",
    "perturb_scene",
    "replay_trial",
    "score_file",
    "score_robustness",
]
