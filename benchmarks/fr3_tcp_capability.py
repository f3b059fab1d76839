"""What the FR3 can do at its TCP over the twin's workspace: the source of the twin's motion bounds.

For every point of a grid over the stack twin's TCP workspace (hand pointing down, reached by the
same differential IK as ``check_workspace``), from our FR3 model:

- the largest TCP speed and acceleration along +-x, +-y, +-z that keep every joint inside the
  export's envelope (``RetimeConfig().envelope()``: 90 % of the FR3's joint velocity and
  acceleration limits), with the orientation held (minimum-norm joint motion, ``J^+``; the
  velocity-product term of the acceleration is left out, it is small at these speeds);
- the translational operational-space inertia ``(J_p M^-1 J_p^T)^-1`` (diagonal), the mass the
  TCP presents to a contact.

Prints the 10th, 25th and 50th percentiles per axis. The twin's defaults
(``franka_icem.twin.config.DEFAULT_TCP_MAX_SPEED``, ``DEFAULT_TCP_MAX_ACCEL``, ``DEFAULT_TCP_MASS``)
come from this output (``docs/tasks.md``). Run: ``python benchmarks/fr3_tcp_capability.py``
(about 30 s).
"""

from __future__ import annotations

import mujoco
import numpy as np

from franka_icem.robot import load_fr3_model
from franka_icem.timing.config import RetimeConfig
from franka_icem.twin.config import default_twin
from franka_icem.twin.workspace import WorkspaceConfig, check_workspace


def main() -> None:
    cfg = default_twin("stack")
    report = check_workspace(cfg, WorkspaceConfig(grid=(5, 5, 4)))
    model = load_fr3_model()
    data = mujoco.MjData(model)
    arm = np.array([model.joint(f"fr3_joint{i}").qposadr[0] for i in range(1, 8)])
    dof = np.array([model.joint(f"fr3_joint{i}").dofadr[0] for i in range(1, 8)])
    site = model.site("tcp").id
    env = RetimeConfig().envelope()
    speed, accel, mass = [], [], []
    for q in report.q[report.reached]:
        data.qpos[arm] = q
        mujoco.mj_forward(model, data)
        jp = np.zeros((3, model.nv))
        jr = np.zeros((3, model.nv))
        mujoco.mj_jacSite(model, data, jp, jr, site)
        pinv = np.linalg.pinv(np.vstack([jp[:, dof], jr[:, dof]]))
        per_axis = np.abs(pinv[:, :3])  # joint rates per unit TCP rate along x, y, z
        speed.append(np.min(env.dq_max[:, None] / per_axis, axis=0))
        accel.append(np.min(env.ddq_max[:, None] / per_axis, axis=0))
        full = np.zeros((model.nv, model.nv))
        mujoco.mj_fullM(model, data, full)
        mass.append(np.diag(np.linalg.inv(jp @ np.linalg.inv(full) @ jp.T)))
    print(f"{int(report.reached.sum())} of {report.reached.size} workspace points reached")
    for name, values, unit in (("TCP speed", speed, "m/s"), ("TCP acceleration", accel, "m/s^2"),
                               ("effective mass", mass, "kg")):
        arr = np.array(values)
        pct = np.percentile(arr, [10, 25, 50], axis=0)
        print(f"{name} [{unit}] along x, y, z:")
        for p, row in zip((10, 25, 50), pct, strict=True):
            print(f"  {p:>2}th percentile: " + ", ".join(f"{v:.2f}" for v in row))


if __name__ == "__main__":
    main()
