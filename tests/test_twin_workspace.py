"""The twin's TCP workspace is reachable by our FR3 model with the TCP pointing down."""

from __future__ import annotations

from dataclasses import replace

import mujoco
import numpy as np
from numpy.testing import assert_allclose

from franka_icem.limits import FR3_LIMITS
from franka_icem.robot import load_fr3_model
from franka_icem.tasks import TASK_NAMES
from franka_icem.twin.config import default_twin
from franka_icem.twin.workspace import HAND_DOWN_ROTATION, WorkspaceConfig, check_workspace


def test_every_default_workspace_is_reachable_with_the_tcp_down() -> None:
    bounds = {(default_twin(n).gripper.bounds_low, default_twin(n).gripper.bounds_high): n
              for n in TASK_NAMES}
    for name in bounds.values():
        report = check_workspace(default_twin(name), WorkspaceConfig(grid=(5, 5, 4)))
        assert report.passed, f"{name}: unreachable points {report.unreached.tolist()}"
        # the joint solutions really put the TCP there, pointing down, inside the limits
        model = load_fr3_model()
        data = mujoco.MjData(model)
        for k in range(0, len(report.points), 7):
            data.qpos[:7] = report.q[k]
            mujoco.mj_kinematics(model, data)
            assert_allclose(data.site("tcp").xpos, report.points[k], atol=1e-3)
            assert_allclose(data.site("tcp").xmat.reshape(3, 3), HAND_DOWN_ROTATION, atol=1e-2)
            assert np.all(report.q[k] >= FR3_LIMITS.q_min + 0.05 - 1e-6)
            assert np.all(report.q[k] <= FR3_LIMITS.q_max - 0.05 + 1e-6)


def test_a_too_large_workspace_is_reported() -> None:
    cfg = default_twin("push")
    big = replace(cfg, gripper=replace(cfg.gripper, bounds_low=(0.2, -0.45, 0.01),
                                       bounds_high=(0.85, 0.45, 0.6)))
    report = check_workspace(big, WorkspaceConfig(grid=(2, 2, 2)))
    assert not report.passed
    far = report.unreached
    assert len(far) >= 4 and np.all(far[:, 0] > 0.8)  # the far corners are out of reach
