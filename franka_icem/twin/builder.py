"""Build the twin scene and the FR3 replay scene from one :class:`TwinConfig`, with MjSpec.

Both scenes share :func:`add_environment`: table, floor, objects ``object0``, ``object1``, ...
(free bodies), the shelf, goal markers ``goal0``, ``goal1``, ... (mocap bodies with a
non-colliding site, moved per episode through ``data.mocap_pos``), a camera and lights. The twin
then adds the Franka Hand on three slide joints (:func:`build_twin_spec`); the FR3 scene puts our
``robots/fr3`` arm at the origin instead (:func:`build_fr3_scene_spec`). Since neither scene has
any other source of geometry, the two cannot drift apart.

Collision filtering (contype / conaffinity bits): static geometry (table, shelf, floor) is
``1 / 0``, the hand ``2 / 1`` and objects ``4 / 7``, so the hand touches static geometry and
objects, objects touch everything, and static geometry and the hand's own parts never collide
with themselves. Goal markers are sites and never collide. In the twin only, each shelf board and
post has an invisible copy grown by ``physics.hand_clearance`` (``8 / 2``: only the hand touches
it), so the planned hand keeps the clearance the FR3's IK keeps.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from franka_icem.errors import ModelError
from franka_icem.scene.config import ObjectConfig, TwinConfig
from franka_icem.tasks.base import Episode
from franka_icem.twin.hand import HAND_BODY, HAND_TCP_OFFSET, twin_hand_spec

__all__ = [
    "CONTACT_HAND",
    "CONTACT_OBJECT",
    "CONTACT_STATIC",
    "GOAL_PREFIX",
    "OBJECT_PREFIX",
    "SLIDE_ACTUATORS",
    "SLIDE_JOINTS",
    "add_environment",
    "build_fr3_scene_spec",
    "build_twin_spec",
    "compile_spec",
    "place_episode",
    "solid_inertia",
]

OBJECT_PREFIX = "object"
GOAL_PREFIX = "goal"
SLIDE_JOINTS = ("twin_x", "twin_y", "twin_z")
SLIDE_ACTUATORS = SLIDE_JOINTS

# (contype, conaffinity)
CONTACT_STATIC = (1, 0)
CONTACT_HAND = (2, 1)
CONTACT_OBJECT = (4, 7)
CONTACT_HAND_ONLY = (8, 2)
GHOST_STEPS = 2.0
"""Contact time constant of the grown copies, in physics steps: twice the twin's step (4 ms at
2 ms), the stiffest stable setting, so a fast descent does not sink the fingers through the
clearance (with MuJoCo's default 0.02 s an impact at full speed came within 0.4 mm of the board;
with 4 ms at a 2 ms step, 4.3 mm short of a 7 mm copy)."""
CLEARANCE_PREFIX = "clearance_"
"""Name prefix of the twin's grown, hand-only copies of the shelf geometry."""

FINGER_ARMATURE = 0.1
"""Least armature [kg] of each finger joint in the twin. The fingers are light (~15 g); with less,
the width servo's damping, once its force saturates at the 30 N limit, is integrated explicitly
and the fingers chatter (a two-step limit cycle)."""

TABLE_HEIGHT = 0.75
"""Height [m] of the table top above the (visual) floor."""

_HAND_DOWN_QUAT = [0.0, 1.0, 0.0, 0.0]
"""Hand frame in the base frame with the TCP pointing down: x = x, y = -y, z = -z, as the FR3's
hand at its home pose."""

_BOX = mujoco.mjtGeom.mjGEOM_BOX


def _set_contact(geom: mujoco.MjsGeom, bits: tuple[int, int]) -> None:
    geom.contype, geom.conaffinity = bits


def _look_at_quat(eye: np.ndarray, target: np.ndarray) -> list[float]:
    """Quaternion of a camera at ``eye`` looking at ``target`` with world z up."""
    back = eye - target
    back /= np.linalg.norm(back)
    right = np.cross([0.0, 0.0, 1.0], back)
    right /= np.linalg.norm(right)
    up = np.cross(back, right)
    mat = np.column_stack([right, up, back]).reshape(-1)
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, mat)
    return quat.tolist()


def _set_options(spec: mujoco.MjSpec, cfg: TwinConfig) -> None:
    opt = spec.option
    opt.timestep = cfg.physics.timestep
    opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    opt.cone = mujoco.mjtCone.mjCONE_PYRAMIDAL
    opt.solver = mujoco.mjtSolver.mjSOL_NEWTON
    opt.iterations = 50
    opt.ls_iterations = 20
    _set_visual(spec, cfg)


def _set_visual(spec: mujoco.MjSpec, cfg: TwinConfig) -> None:
    spec.visual.global_.offwidth = 1600
    spec.visual.global_.offheight = 1200
    spec.stat.center = [cfg.table.center[0], cfg.table.center[1], cfg.table.top_z + 0.2]
    spec.stat.extent = 1.2


def solid_inertia(obj: ObjectConfig) -> list[float]:
    """Principal moments of inertia [kg m^2] of a uniform box or upright cylinder."""
    m = obj.mass
    x, y, z = obj.size
    if obj.shape == "box":
        return [m * (y * y + z * z) / 12.0, m * (x * x + z * z) / 12.0, m * (x * x + y * y) / 12.0]
    r = 0.5 * x
    side = m * (3.0 * r * r + z * z) / 12.0
    return [side, side, 0.5 * m * r * r]


def _add_object(world: mujoco.MjsBody, index: int, obj: ObjectConfig, pos: list[float]) -> None:
    name = f"{OBJECT_PREFIX}{index}"
    body = world.add_body(name=name, pos=pos)
    # explicit inertia of a uniform solid, whatever the host model's compiler settings
    body.explicitinertial = True
    body.mass = obj.mass
    body.ipos = [0.0, 0.0, 0.0]
    body.inertia = solid_inertia(obj)
    body.add_freejoint(name=f"{name}_joint")
    if obj.shape == "box":
        geom = body.add_geom(name=name, type=_BOX, size=[0.5 * s for s in obj.size])
    else:
        geom = body.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                             size=[0.5 * obj.size[0], 0.5 * obj.size[2], 0.0])
    geom.friction = [obj.friction, 0.005, 0.0001]
    geom.condim = 3
    geom.rgba = list(obj.rgba)
    _set_contact(geom, CONTACT_OBJECT)


def _add_goal_marker(world: mujoco.MjsBody, index: int, obj: ObjectConfig | None,
                     pos: list[float]) -> None:
    body = world.add_body(name=f"{GOAL_PREFIX}{index}", pos=pos, mocap=True)
    if obj is None:  # the TCP goal of reach
        body.add_site(name=f"{GOAL_PREFIX}{index}", type=mujoco.mjtGeom.mjGEOM_SPHERE,
                      size=[0.02, 0.0, 0.0], rgba=[0.9, 0.1, 0.1, 0.5])
        return
    rgba = [obj.rgba[0], obj.rgba[1], obj.rgba[2], 0.3]
    if obj.shape == "box":
        body.add_site(name=f"{GOAL_PREFIX}{index}", type=_BOX, size=[0.5 * s for s in obj.size],
                      rgba=rgba)
    else:
        body.add_site(name=f"{GOAL_PREFIX}{index}", type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                      size=[0.5 * obj.size[0], 0.5 * obj.size[2], 0.0], rgba=rgba)


def add_environment(spec: mujoco.MjSpec, cfg: TwinConfig, n_goals: int | None = None) -> None:
    """Add everything but the robot: table, floor, shelf, objects, goal markers, camera, lights.

    Objects start at their fixed start or the centre of their start region, goal markers at the
    objects (the environment moves both per episode).

    Args:
        spec: the scene being built.
        cfg: the twin description.
        n_goals: number of goal markers (default: one per object, at least one).
    """
    world = spec.worldbody
    t = cfg.table
    top = t.top_z
    yaw_quat = [math.cos(0.5 * t.yaw), 0.0, 0.0, math.sin(0.5 * t.yaw)]
    spec.add_texture(name="sky", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
                     builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT, width=512, height=3072,
                     rgb1=[0.55, 0.65, 0.78], rgb2=[0.05, 0.05, 0.08])
    tex = spec.add_texture(name="floor_grid", type=mujoco.mjtTexture.mjTEXTURE_2D,
                           builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER, width=256, height=256,
                           rgb1=[0.35, 0.37, 0.40], rgb2=[0.30, 0.32, 0.35])
    mat = spec.add_material(name="floor_grid", texrepeat=[8.0, 8.0], reflectance=0.05)
    mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = tex.name
    floor = world.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[3.0, 3.0, 0.05],
                           pos=[t.center[0], t.center[1], top - TABLE_HEIGHT], material="floor_grid")
    _set_contact(floor, CONTACT_STATIC)
    table = world.add_geom(
        name="table",
        type=_BOX,
        size=[0.5 * t.size[0], 0.5 * t.size[1], 0.5 * t.size[2]],
        pos=[t.center[0], t.center[1], top - 0.5 * t.size[2]],
        quat=yaw_quat,
        friction=[t.friction, 0.005, 0.0001],
        rgba=[0.80, 0.78, 0.74, 1.0],
    )
    _set_contact(table, CONTACT_STATIC)
    # visual legs
    leg_h = TABLE_HEIGHT - t.size[2]
    c, s = math.cos(t.yaw), math.sin(t.yaw)
    for sx in (-1.0, 1.0):
        for sy in (-1.0, 1.0):
            lx, ly = sx * (0.5 * t.size[0] - 0.04), sy * (0.5 * t.size[1] - 0.04)
            leg = world.add_geom(
                type=_BOX, size=[0.025, 0.025, 0.5 * leg_h],
                pos=[t.center[0] + c * lx - s * ly, t.center[1] + s * lx + c * ly,
                     top - t.size[2] - 0.5 * leg_h],
                quat=yaw_quat, rgba=[0.45, 0.43, 0.40, 1.0])
            _set_contact(leg, (0, 0))
    if cfg.shelf is not None:
        sh = cfg.shelf
        for k, layer in enumerate(sh.layers):
            lc, ls = layer.center, layer.size
            board = world.add_geom(
                name=f"shelf_layer{k}", type=_BOX, size=[0.5 * ls[0], 0.5 * ls[1], 0.5 * ls[2]],
                pos=[lc[0], lc[1], lc[2] - 0.5 * ls[2]], friction=[sh.friction, 0.005, 0.0001],
                rgba=list(sh.rgba))
            _set_contact(board, CONTACT_STATIC)
            if sh.post_size > 0:
                post_h = lc[2] - ls[2] - top
                half = 0.5 * sh.post_size
                for m, (sx, sy) in enumerate(((-1, -1), (-1, 1), (1, -1), (1, 1))):
                    post = world.add_geom(
                        name=f"shelf_layer{k}_post{m}", type=_BOX, size=[half, half, 0.5 * post_h],
                        pos=[lc[0] + sx * (0.5 * ls[0] - half), lc[1] + sy * (0.5 * ls[1] - half),
                             top + 0.5 * post_h],
                        rgba=list(sh.rgba))
                    _set_contact(post, CONTACT_STATIC)
    for i, obj in enumerate(cfg.objects):
        if obj.start is not None:
            xy = [obj.start[0], obj.start[1]]
        else:
            assert obj.start_low is not None and obj.start_high is not None
            xy = [0.5 * (obj.start_low[0] + obj.start_high[0]), 0.5 * (obj.start_low[1] + obj.start_high[1])]
        _add_object(world, i, obj, [xy[0], xy[1], top + obj.half_height])
    n_goals = n_goals if n_goals is not None else max(1, cfg.n_objects)
    for k in range(n_goals):
        marker = cfg.objects[k] if k < cfg.n_objects else None
        _add_goal_marker(world, k, marker, [t.center[0], t.center[1], top + 0.3])
    target = np.array([0.5 * (cfg.gripper.bounds_low[0] + cfg.gripper.bounds_high[0]),
                       0.5 * (cfg.gripper.bounds_low[1] + cfg.gripper.bounds_high[1]), top + 0.2])
    eye = target + np.array([1.1, -0.9, 0.95])
    world.add_camera(name="overview", pos=eye.tolist(), quat=_look_at_quat(eye, target), fovy=45.0)
    eye_top = target + np.array([0.001, 0.0, 1.5])
    world.add_camera(name="top", pos=eye_top.tolist(), quat=_look_at_quat(eye_top, target), fovy=45.0)
    world.add_light(name="key", pos=[t.center[0], t.center[1] - 0.5, top + 2.0], dir=[0.0, 0.25, -1.0],
                    diffuse=[0.7, 0.7, 0.7], castshadow=True)
    world.add_light(name="fill", pos=[t.center[0] + 1.0, t.center[1] + 1.0, top + 1.5],
                    dir=[-0.5, -0.5, -1.0], diffuse=[0.3, 0.3, 0.3], castshadow=False)


def _subtree(body: mujoco.MjsBody) -> list[mujoco.MjsBody]:
    out = [body]
    for child in body.bodies:
        out.extend(_subtree(child))
    return out


def build_twin_spec(cfg: TwinConfig, n_goals: int | None = None) -> mujoco.MjSpec:
    """The 4-DoF twin: the Franka Hand on x/y/z slides above the table, plus the environment.

    The slide joints ``twin_x/y/z`` are set up so that their ``qpos`` *is* the TCP position in the
    base frame (their ranges are the workspace bounds, ``qpos0`` the gripper start). Their
    position actuators (same names) and the gripper actuator ``fr3_gripper`` (control: opening
    width [m]) use the gains of ``cfg.physics`` (defaults: slides kp 2000 N/m, kv 100 N s/m,
    60 N; gripper kp 1000 N/m, kv 20 N s/m, 30 N), replacing whatever the hand file sets; the
    finger joints get ``cfg.physics.finger_damping`` and at least :data:`FINGER_ARMATURE`.
    The hand is gravity-compensated, as the real arm holds it.

    Args:
        cfg: the twin description.
        n_goals: goal markers to add, the task's number of goals (default: one per object, at
            least one; the builder knows nothing of the tasks).

    Returns:
        The spec (compile with :func:`compile_spec`).
    """
    spec = twin_hand_spec()
    spec.modelname = f"twin_{cfg.task}"
    _set_options(spec, cfg)
    hand = spec.body(HAND_BODY)
    if hand is None:
        raise ModelError(f"the hand model has no body {HAND_BODY!r}")
    start = cfg.gripper.start
    hand.pos = [start[0], start[1], start[2] + HAND_TCP_OFFSET]
    hand.quat = _HAND_DOWN_QUAT
    # axes in the hand frame that map to base x, y, z under the down-pointing rotation
    axes = ((1.0, 0.0, 0.0), (0.0, -1.0, 0.0), (0.0, 0.0, -1.0))
    lo, hi = cfg.gripper.bounds_low, cfg.gripper.bounds_high
    if hand.first_joint() is not None:
        raise ModelError(f"the hand body {HAND_BODY!r} already has joints; cannot mount it on slides")
    ph = cfg.physics
    hand_mass = sum(float(b.mass) for b in _subtree(hand))
    for i, name in enumerate(SLIDE_JOINTS):
        # with tcp_limits the hand weighs what the FR3 weighs at its TCP
        armature = max(ph.tcp_mass[i] - hand_mass, 0.0) if ph.tcp_limits else 0.1
        hand.add_joint(name=name, type=mujoco.mjtJoint.mjJNT_SLIDE, axis=list(axes[i]),
                       ref=start[i], range=[lo[i], hi[i]], limited=mujoco.mjtLimited.mjLIMITED_TRUE,
                       armature=armature)
    for body in _subtree(hand):
        body.gravcomp = 1.0
        for geom in body.geoms:
            if geom.contype or geom.conaffinity:
                _set_contact(geom, CONTACT_HAND)
    for i, name in enumerate(SLIDE_ACTUATORS):
        act = spec.add_actuator(name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        if ph.tcp_limits:
            # control: commanded TCP velocity [m/s]; the activation (the TCP target) integrates
            # it and stays inside the workspace
            mass, w = max(ph.tcp_mass[i], hand_mass), ph.tcp_bandwidth
            act.set_to_intvelocity(kp=mass * w**2, kv=2.0 * ph.tcp_damping_ratio * w * mass)
            act.actrange = [lo[i], hi[i]]
            act.actlimited = mujoco.mjtLimited.mjLIMITED_TRUE
            act.ctrlrange = [-ph.tcp_max_speed[i], ph.tcp_max_speed[i]]
        else:
            act.set_to_position(kp=ph.slide_kp, kv=ph.slide_kv)
            act.ctrlrange = [lo[i], hi[i]]
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        force = ph.tcp_force[i] if ph.tcp_limits else ph.slide_force
        act.forcerange = [-force, force]
        act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
    for k in (1, 2):
        finger = spec.joint(f"fr3_finger_joint{k}")
        if finger is None:
            raise ModelError(f"the hand model has no joint 'fr3_finger_joint{k}'")
        finger.armature = max(finger.armature, FINGER_ARMATURE)
        finger.damping = [cfg.physics.finger_damping, 0.0, 0.0]
    grip = spec.actuator("fr3_gripper")
    if grip is None:
        raise ModelError("the hand model has no actuator 'fr3_gripper'")
    # our gains, whatever the hand file says
    grip.set_to_position(kp=ph.gripper_kp, kv=ph.gripper_kv)
    grip.forcerange = [-ph.gripper_force, ph.gripper_force]
    grip.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
    # visual aids: the TCP workspace (site group 3, hidden unless enabled) and the FR3 base
    centre = [0.5 * (lo[i] + hi[i]) for i in range(3)]
    spec.worldbody.add_site(name="workspace", type=_BOX, pos=centre, group=3,
                            size=[0.5 * (hi[i] - lo[i]) for i in range(3)], rgba=[0.2, 0.6, 1.0, 0.08])
    base = spec.worldbody.add_geom(name="fr3_base_marker", type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                                   size=[0.08, 0.005, 0.0], pos=[0.0, 0.0, cfg.table.top_z + 0.005],
                                   rgba=[0.3, 0.3, 0.3, 1.0])
    _set_contact(base, (0, 0))
    add_environment(spec, cfg, n_goals=n_goals)
    _add_hand_clearance(spec, ph.hand_clearance, GHOST_STEPS * ph.timestep)
    return spec


def _add_hand_clearance(spec: mujoco.MjSpec, clearance: float, timeconst: float) -> None:
    """Give every shelf box a copy grown by ``clearance`` [m] that only the hand collides with,
    with contact time constant ``timeconst`` [s]."""
    if clearance <= 0.0:
        return
    for geom in list(spec.worldbody.geoms):
        if not geom.name.startswith("shelf_layer") or geom.type != _BOX:
            continue
        ghost = spec.worldbody.add_geom(
            name=CLEARANCE_PREFIX + geom.name, type=_BOX, pos=list(geom.pos), quat=list(geom.quat),
            size=[float(h) + clearance for h in geom.size[:3]], group=3,
            rgba=[1.0, 0.3, 0.2, 0.0], contype=CONTACT_HAND_ONLY[0],
            conaffinity=CONTACT_HAND_ONLY[1], friction=list(geom.friction),
            solref=[timeconst, 1.0])
        ghost.mass = 0.0


def build_fr3_scene_spec(cfg: TwinConfig, n_goals: int | None = None) -> mujoco.MjSpec:
    """The FR3 replay scene: our ``robots/fr3`` arm with hand at the origin, same environment.

    The physics options (timestep, integrator) are the arm model's own; table, objects, shelf,
    goal markers, cameras and lights come from :func:`add_environment`, as in the twin.

    Args:
        cfg: the twin description.
        n_goals: goal markers to add (default: one per object, at least one).

    Raises:
        ModelError: if the FR3 model files (``robots/fr3``) are missing or do not parse.
    """
    from franka_icem.robot import load_fr3_spec

    spec: mujoco.MjSpec = load_fr3_spec()
    spec.modelname = f"fr3_{cfg.task}"
    # keep the arm model's own physics options (its servos are tuned for its timestep)
    _set_visual(spec, cfg)
    add_environment(spec, cfg, n_goals=n_goals)
    return spec


def compile_spec(spec: mujoco.MjSpec) -> mujoco.MjModel:
    """Compile a spec, turning MuJoCo's error into a :class:`ModelError`."""
    try:
        return spec.compile()
    except ValueError as exc:
        raise ModelError(f"cannot compile scene {spec.modelname!r}: {exc}") from exc


def place_episode(model: mujoco.MjModel, data: mujoco.MjData, episode: Episode) -> None:
    """Put an episode's object starts and goals into any scene built by this module.

    Works on the twin and the FR3 scene alike: objects are found by their free joints
    ``object<i>_joint``, goals by their mocap bodies ``goal<k>``. The robot is left alone; call
    ``mj_forward`` afterwards.

    Raises:
        ModelError: if the scene lacks an object or goal of the episode.
    """
    for i in range(episode.n_objects):
        try:
            joint = model.joint(f"{OBJECT_PREFIX}{i}_joint")
        except KeyError as exc:
            raise ModelError(f"scene has no object {i} (joint '{OBJECT_PREFIX}{i}_joint')") from exc
        adr = int(joint.qposadr[0])
        data.qpos[adr:adr + 7] = episode.object_start[i]
        dof = int(joint.dofadr[0])
        data.qvel[dof:dof + 6] = 0.0
    for k, goal in enumerate(episode.goals):
        try:
            mocap = int(model.body(f"{GOAL_PREFIX}{k}").mocapid[0])
        except KeyError as exc:
            raise ModelError(f"scene has no goal marker '{GOAL_PREFIX}{k}'") from exc
        data.mocap_pos[mocap] = goal
