"""The FR3 + Franka Hand model files in robots/fr3: generated, consistent, simulable.

Forward kinematics is checked four ways: our MJCF in MuJoCo, our URDF in pinocchio, an
independent modified-DH implementation written here, and the Panda URDF of example-robot-data
(FR3 and Panda share their kinematics, fr3.md).
"""

from __future__ import annotations

import itertools
import math
import re
import xml.etree.ElementTree as ET
from importlib import metadata
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin
import pytest
from numpy.testing import assert_allclose, assert_array_equal
from typer.testing import CliRunner

from franka_icem.cli import app
from franka_icem.errors import FrankaIcemError, ModelError
from franka_icem.limits import FR3_LIMITS, HOME_Q, POSITION_TABLE_2022, POSITION_TABLE_2025
from franka_icem.robot import (
    FR3,
    MODEL_FILES,
    fr3_mjcf_path,
    fr3_srdf_path,
    fr3_urdf_path,
    generate_model_files,
    hand_spec,
    load_fr3_model,
    load_fr3_spec,
)
from franka_icem.robot.check import (
    check_model_files,
    mujoco_frames,
    pinocchio_frames,
    random_configurations,
    rotation_angle,
    simulate_from_home,
)
from franka_icem.robot.mjcf import COLLISION_GROUP, VISUAL_GROUP

ROBOT_DIR = Path(__file__).resolve().parents[1] / "robots" / "fr3"
TOL = 1e-6  # [m] and [rad]

# Franka's modified DH table (Craig convention: a_{i-1}, d_i, alpha_{i-1}, theta_i = q_i), as
# published in Franka's "Robot and interface specifications" and shared/reference/fr3.md.
DH_TABLE = [  # (a [m], d [m], alpha [rad])
    (0.0, 0.333, 0.0),
    (0.0, 0.0, -math.pi / 2),
    (0.0, 0.316, math.pi / 2),
    (0.0825, 0.0, math.pi / 2),
    (-0.0825, 0.384, -math.pi / 2),
    (0.0, 0.0, math.pi / 2),
    (0.088, 0.0, math.pi / 2),
]
FLANGE_D = 0.107  # DH "flange" row: a = 0, d = 0.107, alpha = 0
HAND_YAW = -math.pi / 4  # Franka Hand on the flange
TCP_Z = 0.1034  # Franka Hand TCP along the hand z axis


# --- independent reference: modified DH -----------------------------------------------------------
def _rot_x(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def _rot_z(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def _trans(x: float, y: float, z: float) -> np.ndarray:
    t = np.eye(4)
    t[:3, 3] = (x, y, z)
    return t


def dh_flange_and_tcp(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World transforms (4x4) of the flange and the hand TCP from the modified-DH table."""
    t = np.eye(4)
    for (a, d, alpha), qi in zip(DH_TABLE, q, strict=True):
        t = t @ _rot_x(alpha) @ _trans(a, 0, 0) @ _rot_z(qi) @ _trans(0, 0, d)
    flange = t @ _trans(0, 0, FLANGE_D)
    tcp = flange @ _rot_z(HAND_YAW) @ _trans(0, 0, TCP_Z)
    return flange, tcp


def _panda_urdf() -> Path:
    """The Panda URDF shipped (as data) by example-robot-data, found via its file list."""
    dist = metadata.distribution("example-robot-data")
    for file in dist.files or ():
        if str(file).replace("\\", "/").endswith("panda_description/urdf/panda.urdf"):
            return Path(str(dist.locate_file(file)))
    raise FileNotFoundError("example-robot-data has no panda_description/urdf/panda.urdf")


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return load_fr3_model()


@pytest.fixture(scope="module")
def pin_model() -> pin.Model:
    return pin.buildModelFromUrdf(str(fr3_urdf_path()))


@pytest.fixture(scope="module")
def q_random() -> np.ndarray:
    return random_configurations(500, seed=20240607)


# --- kinematics ----------------------------------------------------------------------------------
def test_dh_table_matches_fr3_md_when_present() -> None:
    for path in (Path("/work/shared/reference/fr3.md"), ROBOT_DIR.parents[2] / "shared/reference/fr3.md"):
        if path.is_file():
            break
    else:
        pytest.skip("shared/reference/fr3.md not found")
    rows = re.findall(r"^\|\s*(\d)\s*\|\s*(-?[\d.]+)\s*\|\s*(-?[\d.]+)\s*\|\s*(-?pi/2|0)\s*\|",
                      path.read_text(), flags=re.MULTILINE)
    assert len(rows) == 7
    for (_, a, d, alpha), (a0, d0, alpha0) in zip(rows, DH_TABLE, strict=True):
        angle = 0.0 if alpha == "0" else math.copysign(math.pi / 2, -1.0 if alpha.startswith("-") else 1.0)
        assert (float(a), float(d), angle) == (a0, d0, alpha0)


def test_description_uses_the_dh_table() -> None:
    assert [(j.dh.a, j.dh.d, j.dh.alpha) for j in FR3.joints] == DH_TABLE
    assert FR3.flange_offset == FLANGE_D
    assert FR3.hand.yaw == HAND_YAW
    assert FR3.hand.tcp_offset == TCP_Z


def test_fk_agrees_mujoco_pinocchio_dh_and_panda(model: mujoco.MjModel, pin_model: pin.Model,
                                                 q_random: np.ndarray) -> None:
    m_pos, m_rot = mujoco_frames(model, q_random, ("flange", "tcp"))
    p_pos, p_rot = pinocchio_frames(pin_model, q_random, ("fr3_link8", "fr3_tcp"))
    dh = [dh_flange_and_tcp(q) for q in q_random]
    d_pos = np.array([[f[:3, 3], t[:3, 3]] for f, t in dh])
    d_rot = np.array([[f[:3, :3], t[:3, :3]] for f, t in dh])
    # The Panda URDF: panda_link8 is the flange, panda_hand carries the -pi/4 yaw and
    # panda_hand_tcp sits 0.1034 m along its z axis, so both frames are comparable.
    panda = pin.buildModelFromUrdf(str(_panda_urdf()))
    k_pos, k_rot = pinocchio_frames(panda, q_random, ("panda_link8", "panda_hand_tcp"),
                                    joint_names=tuple(f"panda_joint{i}" for i in range(1, 8)))
    for name, pos, rot in (("pinocchio", p_pos, p_rot), ("DH", d_pos, d_rot), ("Panda", k_pos, k_rot)):
        assert_allclose(m_pos, pos, rtol=0, atol=TOL, err_msg=f"MuJoCo vs {name} position")
        assert np.max(rotation_angle(m_rot, rot)) < TOL, f"MuJoCo vs {name} rotation"
    # the TCP is 0.1034 m from the flange along the flange z axis
    assert_allclose(np.linalg.norm(m_pos[:, 1] - m_pos[:, 0], axis=-1), TCP_Z, atol=1e-12)


def test_placo_loads_the_urdf_with_the_same_tcp(model: mujoco.MjModel, q_random: np.ndarray) -> None:
    import placo

    robot = placo.RobotWrapper(str(fr3_urdf_path()))
    assert list(robot.joint_names())[:7] == [f"fr3_joint{i}" for i in range(1, 8)]
    m_pos, m_rot = mujoco_frames(model, q_random[:20], ("tcp",))
    for k, q in enumerate(q_random[:20]):
        for i, qi in enumerate(q):
            robot.set_joint(f"fr3_joint{i + 1}", qi)
        robot.update_kinematics()
        t = robot.get_T_world_frame("fr3_tcp")
        assert_allclose(t[:3, 3], m_pos[k, 0], atol=TOL)
        assert rotation_angle(t[:3, :3], m_rot[k, 0]) < TOL


def test_home_tcp_points_down_at_the_ready_pose(model: mujoco.MjModel) -> None:
    pos, rot = mujoco_frames(model, HOME_Q[None], ("tcp",))
    assert_allclose(rot[0, 0][:, 2], [0.0, 0.0, -1.0], atol=TOL)
    assert_allclose(pos[0, 0], [0.307, 0.0, 0.487], atol=1e-3)  # fr3.md: 0.307 m ahead, 0.487 m high


# --- files ---------------------------------------------------------------------------------------
def test_generated_files_are_identical_to_the_committed_ones(tmp_path: Path) -> None:
    written = generate_model_files(tmp_path)
    assert [p.name for p in written] == list(MODEL_FILES)
    for path in written:
        committed = ROBOT_DIR / path.name
        assert committed.read_bytes() == path.read_bytes(), (
            f"robots/fr3/{path.name} is stale: run 'franka-icem model generate'"
        )


@pytest.mark.parametrize("scene", sorted(p.name for p in ROBOT_DIR.glob("*.xml")))
def test_every_scene_compiles_and_steps_one_second_without_warnings(scene: str) -> None:
    m = mujoco.MjModel.from_xml_path(str(ROBOT_DIR / scene))
    steps, warnings = simulate_from_home(m, 1.0)
    assert steps == round(1.0 / m.opt.timestep)
    assert warnings == {}


def test_model_names_and_classes(model: mujoco.MjModel) -> None:
    names = lambda obj, n: [getattr(model, obj)(i).name for i in range(n)]  # noqa: E731
    assert names("body", model.nbody) == [
        "world", *(f"fr3_link{i}" for i in range(8)), "fr3_hand", "fr3_leftfinger", "fr3_rightfinger"
    ]
    assert names("joint", model.njnt) == [*(f"fr3_joint{i}" for i in range(1, 8)),
                                         "fr3_finger_joint1", "fr3_finger_joint2"]
    assert names("actuator", model.nu) == [*(f"fr3_joint{i}" for i in range(1, 8)), "fr3_gripper"]
    assert {"tcp", "flange"} <= set(names("site", model.nsite))
    assert model.key("home").id == 0
    spec = load_fr3_spec()
    assert spec.find_default("visual") is not None and spec.find_default("collision") is not None
    collision = model.geom_group == COLLISION_GROUP
    visual = model.geom_group == VISUAL_GROUP
    assert collision.sum() == visual.sum() > 0
    assert np.all(model.geom_contype[visual] == 0) and np.all(model.geom_conaffinity[visual] == 0)
    assert np.all(model.geom_contype[collision] == 1)
    # the arm keeps the finger joints open by 0.04 m each at home, gripper command 0.08 m
    assert_allclose(model.key_qpos[0], [*HOME_Q, 0.04, 0.04], atol=1e-12)
    assert_allclose(model.key_ctrl[0], [*HOME_Q, 0.08], atol=1e-12)


def test_joint_ranges_actuators_and_urdf_limits_come_from_the_limits_module(model: mujoco.MjModel) -> None:
    rng = model.jnt_range[:7]
    assert_allclose(rng[:, 0], FR3_LIMITS.q_min, atol=1e-12)
    assert_allclose(rng[:, 1], FR3_LIMITS.q_max, atol=1e-12)
    for lo, hi in (POSITION_TABLE_2025, POSITION_TABLE_2022):
        assert np.all(rng[:, 0] >= lo) and np.all(rng[:, 1] <= hi)
    assert_allclose(model.actuator_ctrlrange[:7], rng, atol=0)
    assert_allclose(model.actuator_forcerange[:7, 1], FR3_LIMITS.tau_max, atol=0)
    assert_allclose(model.jnt_actfrcrange[:7, 1], FR3_LIMITS.tau_max, atol=0)
    assert_allclose(model.jnt_range[7:], [[0, 0.04], [0, 0.04]], atol=0)
    g = model.actuator("fr3_gripper").id
    assert_allclose(model.actuator_ctrlrange[g], [0, 0.08], atol=0)
    assert_allclose(model.actuator_forcerange[g], [-70, 70], atol=0)

    urdf = ET.parse(fr3_urdf_path()).getroot()
    for i, name in enumerate(f"fr3_joint{k}" for k in range(1, 8)):
        limit = urdf.find(f"joint[@name='{name}']/limit")
        assert limit is not None
        got = [float(limit.get(k, "nan")) for k in ("lower", "upper", "velocity", "effort")]
        want = [FR3_LIMITS.q_min[i], FR3_LIMITS.q_max[i], FR3_LIMITS.dq_max[i], FR3_LIMITS.tau_max[i]]
        assert_allclose(got, want, atol=1e-12, err_msg=name)


# --- dynamics ------------------------------------------------------------------------------------
def _urdf_inertials() -> dict[str, tuple[float, np.ndarray, np.ndarray]]:
    out = {}
    for link in ET.parse(fr3_urdf_path()).getroot().iter("link"):
        el = link.find("inertial")
        if el is None:
            continue
        origin, mass, inertia = el.find("origin"), el.find("mass"), el.find("inertia")
        assert origin is not None and mass is not None and inertia is not None
        assert origin.get("rpy") == "0 0 0"
        i = {k: float(v) for k, v in inertia.attrib.items()}
        mat = np.array([[i["ixx"], i["ixy"], i["ixz"]], [i["ixy"], i["iyy"], i["iyz"]],
                        [i["ixz"], i["iyz"], i["izz"]]])
        out[link.get("name", "")] = (float(mass.get("value", "nan")),
                                     np.array(origin.get("xyz", "").split(), float), mat)
    return out


def test_mjcf_and_urdf_inertials_agree(model: mujoco.MjModel, pin_model: pin.Model,
                                       q_random: np.ndarray) -> None:
    urdf = _urdf_inertials()
    assert set(urdf) == set(FR3.link_names)
    for name, (mass, com, inertia) in urdf.items():
        b = model.body(name)
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, b.iquat)
        r = rot.reshape(3, 3)
        assert_allclose(b.mass[0], mass, rtol=1e-12, err_msg=name)
        assert_allclose(b.ipos, com, atol=1e-12, err_msg=name)
        assert_allclose(r @ np.diag(b.inertia) @ r.T, inertia, atol=1e-12, err_msg=name)
    # joint-space inertia and gravity agree (MuJoCo adds armature on the diagonal)
    data = mujoco.MjData(model)
    pdata = pin_model.createData()
    armature = model.dof_armature.copy()
    mass = np.zeros((model.nv, model.nv))
    for q in q_random[:50]:
        full = np.r_[q, 0.02, 0.02]
        data.qpos[:] = full
        data.qvel[:] = 0
        mujoco.mj_forward(model, data)
        mujoco.mj_fullM(model, data, mass)
        assert_allclose(mass - np.diag(armature), pin.crba(pin_model, pdata, full), atol=1e-9)
        gravity = pin.computeGeneralizedGravity(pin_model, pdata, full)
        assert_allclose(data.qfrc_bias, gravity, atol=1e-9)


def test_position_servos_track_a_fast_reference_with_velocity_feedforward(model: mujoco.MjModel) -> None:
    """A replay commanding ``q_ref + (kv + damping) / kp * dq_ref`` stays within 1.5 mrad."""
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    ff = np.array([j.velocity_feedforward for j in FR3.joints])
    w = np.array([2.0, 2.2, 2.4, 2.6, 3.0, 3.2, 3.4])  # [rad/s]
    amp = np.array([0.5, 0.4, 0.5, 0.4, 0.8, 0.5, 0.8])  # peak acc 1.9..9.2 rad/s^2
    dt = model.opt.timestep
    worst = 0.0
    for k in range(2000):
        t = k * dt
        data.ctrl[:7] = HOME_Q + amp * (1 - np.cos(w * t)) + ff * amp * w * np.sin(w * t)
        mujoco.mj_step(model, data)
        worst = max(worst, float(np.max(np.abs(data.qpos[:7] - HOME_Q - amp * (1 - np.cos(w * (t + dt)))))))
    assert worst < 1.5e-3
    assert sum(w.number for w in data.warning) == 0


@pytest.mark.parametrize("width", [0.0, 0.015, 0.05, 0.08])
def test_gripper_actuator_reaches_the_commanded_width(model: mujoco.MjModel, width: float) -> None:
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    data.ctrl[model.actuator("fr3_gripper").id] = width
    for _ in range(1500):  # 1.5 s: the hand opens at about 0.1 m/s
        mujoco.mj_step(model, data)
    mujoco.mj_forward(model, data)
    q1, q2 = data.qpos[7], data.qpos[8]
    assert abs(q1 + q2 - width) < 2e-3
    assert abs(q1 - q2) < 1e-6
    assert abs(data.ten_length[model.tendon("fr3_gripper_width").id] - (q1 + q2)) < 1e-12


# --- collisions ----------------------------------------------------------------------------------
def test_home_pose_has_no_self_collision(model: mujoco.MjModel) -> None:
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    mujoco.mj_forward(model, data)
    assert data.ncon == 0

    urdf, srdf = str(fr3_urdf_path()), str(fr3_srdf_path())
    pmodel = pin.buildModelFromUrdf(urdf)
    gmodel = pin.buildGeomFromUrdf(pmodel, urdf, pin.GeometryType.COLLISION)
    gmodel.addAllCollisionPairs()
    n_all = len(gmodel.collisionPairs)
    pin.removeCollisionPairs(pmodel, gmodel, srdf, False)
    assert 0 < len(gmodel.collisionPairs) < n_all
    q = np.r_[HOME_Q, 0.04, 0.04]
    assert not pin.computeCollisions(pmodel, pmodel.createData(), gmodel, pin.GeometryData(gmodel), q, False)
    # Both checkers see the same collisions elsewhere: over random configurations, MuJoCo (with
    # the same excludes) and pinocchio+coal agree whenever MuJoCo's penetration exceeds 0.1 mm.
    pdata, gdata = pmodel.createData(), pin.GeometryData(gmodel)
    robot = set(FR3.link_names)
    n_hits = 0
    for qa in random_configurations(400, seed=5):
        data.qpos[:] = np.r_[qa, 0.04, 0.04]
        mujoco.mj_kinematics(model, data)
        mujoco.mj_collision(model, data)
        depth = min((c.dist for c in data.contact[: data.ncon]
                     if {model.body(model.geom_bodyid[c.geom1]).name,
                         model.body(model.geom_bodyid[c.geom2]).name} <= robot), default=np.inf)
        hit = pin.computeCollisions(pmodel, pdata, gmodel, gdata, data.qpos.copy(), True)
        if abs(depth) > 1e-4:
            assert hit == (depth < 0), f"MuJoCo depth {depth} vs pinocchio {hit} at {qa}"
        n_hits += int(hit)
    assert n_hits > 0


def test_never_pairs_stay_apart_and_contacts_of_adjacent_links_are_excluded() -> None:
    spec = load_fr3_spec()
    never = {frozenset((p.link1, p.link2)) for p in FR3.disabled_pairs if p.reason == "Never"}
    adjacent = {frozenset((p.link1, p.link2)) for p in FR3.disabled_pairs if p.reason == "Adjacent"}
    excluded = {frozenset((e.bodyname1, e.bodyname2)) for e in spec.excludes}
    assert excluded == never | adjacent
    chain = [f"fr3_link{i}" for i in range(8)] + ["fr3_hand"]
    assert {frozenset(p) for p in itertools.pairwise(chain)} <= adjacent
    for ex in list(spec.excludes):
        if frozenset((ex.bodyname1, ex.bodyname2)) in never:
            spec.delete(ex)
    m = spec.compile()
    m.geom_margin[m.geom_group == COLLISION_GROUP] = 0.03
    data = mujoco.MjData(m)
    closest = np.inf
    for q in random_configurations(2000, seed=7):
        data.qpos[:7] = q
        data.qpos[7:] = 0.04
        mujoco.mj_kinematics(m, data)
        mujoco.mj_collision(m, data)
        for c in data.contact[: data.ncon]:
            pair = frozenset((m.body(m.geom_bodyid[c.geom1]).name, m.body(m.geom_bodyid[c.geom2]).name))
            if pair in never:
                closest = min(closest, c.dist)
    assert closest > 0.03  # no "Never" pair came within 3 cm


_MJ_KIND = {
    int(mujoco.mjtGeom.mjGEOM_CAPSULE): "capsule",
    int(mujoco.mjtGeom.mjGEOM_CYLINDER): "cylinder",
    int(mujoco.mjtGeom.mjGEOM_BOX): "box",
    int(mujoco.mjtGeom.mjGEOM_SPHERE): "sphere",
}


def _mujoco_world_geoms(model: mujoco.MjModel, data: mujoco.MjData, body: str) -> list[tuple]:
    out = []
    bid = model.body(body).id
    for g in np.flatnonzero((model.geom_bodyid == bid) & (model.geom_group == COLLISION_GROUP)):
        kind = _MJ_KIND[int(model.geom_type[g])]
        out.append((kind, data.geom_xpos[g].copy(), data.geom_xmat[g].reshape(3, 3).copy(),
                    model.geom_size[g].copy()))
    return out


def _pinocchio_world_geoms(gmodel: pin.GeometryModel, gdata: pin.GeometryData, link: str) -> list[tuple]:
    import coal

    out = []
    for k, obj in enumerate(gmodel.geometryObjects):
        if not re.fullmatch(rf"{link}_\d+", obj.name):
            continue
        pose = gdata.oMg[k]
        geo = obj.geometry
        if isinstance(geo, coal.Cylinder):
            size = np.array([geo.radius, geo.halfLength, 0.0])
            kind = "cylinder"
        elif isinstance(geo, coal.Sphere):
            size, kind = np.array([geo.radius, 0.0, 0.0]), "sphere"
        elif isinstance(geo, coal.Box):
            size, kind = np.asarray(geo.halfSide, float), "box"
        else:
            raise AssertionError(f"unexpected URDF geometry {geo!r}")
        out.append((kind, pose.translation.copy(), pose.rotation.copy(), size))
    return out


def _inside(points: np.ndarray, geoms: list[tuple]) -> np.ndarray:
    inside = np.zeros(len(points), bool)
    for kind, pos, rot, size in geoms:
        local = (points - pos) @ rot  # into the geom frame
        if kind == "sphere":
            inside |= np.linalg.norm(local, axis=1) <= size[0]
        elif kind == "box":
            inside |= np.all(np.abs(local) <= size, axis=1)
        elif kind == "cylinder":
            inside |= (np.hypot(local[:, 0], local[:, 1]) <= size[0]) & (np.abs(local[:, 2]) <= size[1])
        else:  # capsule: radius, half length along z
            z = np.clip(local[:, 2], -size[1], size[1])
            inside |= np.linalg.norm(local - np.c_[0 * z, 0 * z, z], axis=1) <= size[0]
    return inside


def test_mjcf_and_urdf_collision_geometry_cover_the_same_volume(model: mujoco.MjModel) -> None:
    urdf = str(fr3_urdf_path())
    pmodel = pin.buildModelFromUrdf(urdf)
    gmodel = pin.buildGeomFromUrdf(pmodel, urdf, pin.GeometryType.COLLISION)
    pdata, gdata = pmodel.createData(), pin.GeometryData(gmodel)
    data = mujoco.MjData(model)
    rng = np.random.default_rng(3)
    for q in random_configurations(3, seed=11):
        data.qpos[:] = np.r_[q, 0.01, 0.03]
        mujoco.mj_kinematics(model, data)
        pin.updateGeometryPlacements(pmodel, pdata, gmodel, gdata, np.r_[q, 0.01, 0.03])
        for link in FR3.link_names:
            mj = _mujoco_world_geoms(model, data, link)
            pn = _pinocchio_world_geoms(gmodel, gdata, link)
            centre = np.mean([g[1] for g in mj], axis=0)
            reach = max(np.linalg.norm(g[1] - centre) + np.linalg.norm(g[3]) for g in mj) + 0.005
            pts = centre + rng.uniform(-reach, reach, (20000, 3))
            a, b = _inside(pts, mj), _inside(pts, pn)
            assert 200 < a.sum() < 0.95 * len(pts), link
            # identical membership up to points within 1e-9 m of a surface
            assert np.count_nonzero(a != b) <= 2, f"{link}: {np.count_nonzero(a != b)} points differ"


# --- loaders, hand, CLI --------------------------------------------------------------------------
def test_missing_or_broken_model_files_raise_model_error(tmp_path: Path) -> None:
    missing = tmp_path / "nope" / "fr3.xml"
    for loader in (load_fr3_model, load_fr3_spec):
        with pytest.raises(ModelError, match=re.escape(str(missing))):
            loader(missing)
    broken = tmp_path / "broken.xml"
    broken.write_text("<mujoco><worldbody><body name='a'><geom size='x'/></body></worldbody></mujoco>")
    with pytest.raises(FrankaIcemError, match=r"broken\.xml"):
        load_fr3_model(broken)
    assert fr3_mjcf_path().name == "fr3.xml"


def test_hand_spec_attaches_pointing_down_on_xyz_slides() -> None:
    host = mujoco.MjSpec()
    host.add_default("visual", host.default)  # a class name clash the prefix must resolve
    carriage = host.worldbody.add_body(name="carriage", pos=[0.4, 0.0, 0.3])
    for axis in ([1, 0, 0], [0, 1, 0], [0, 0, 1]):
        carriage.add_joint(type=mujoco.mjtJoint.mjJNT_SLIDE, axis=axis)
    carriage.add_geom(size=[0.01, 0, 0], mass=1.0, contype=0, conaffinity=0)
    frame = carriage.add_frame(quat=[0, 1, 0, 0])  # rotate pi about x: hand z down
    host.attach(hand_spec(), prefix="hand/", frame=frame)
    m = host.compile()
    assert {"hand/fr3_hand", "hand/fr3_leftfinger", "hand/fr3_rightfinger"} <= {
        m.body(i).name for i in range(m.nbody)
    }
    assert m.actuator("hand/fr3_gripper").id >= 0 and m.site("hand/tcp").id >= 0
    assert m.neq == 1 and m.ntendon == 1
    data = mujoco.MjData(m)
    mujoco.mj_forward(m, data)
    assert_allclose(data.site("hand/tcp").xmat.reshape(3, 3)[:, 2], [0, 0, -1], atol=1e-12)
    assert_allclose(data.site("hand/tcp").xpos, [0.4, 0, 0.3 - TCP_Z], atol=1e-12)
    # the attached gripper works, and the host saves and reloads
    data.ctrl[m.actuator("hand/fr3_gripper").id] = 0.06
    for _ in range(1000):
        mujoco.mj_step(m, data)
    j1, j2 = (m.joint(f"hand/fr3_finger_joint{i}").qposadr[0] for i in (1, 2))
    assert abs(data.qpos[j1] + data.qpos[j2] - 0.06) < 2e-3
    reloaded = mujoco.MjModel.from_xml_string(host.to_xml())
    assert reloaded.nu == m.nu and reloaded.nbody == m.nbody


def test_standalone_hand_file_matches_the_arm_hand() -> None:
    hand = mujoco.MjModel.from_xml_path(str(ROBOT_DIR / "hand.xml"))
    arm = load_fr3_model()
    for name in ("fr3_hand", "fr3_leftfinger", "fr3_rightfinger"):
        assert_allclose(hand.body(name).mass, arm.body(name).mass, rtol=0)
        assert_allclose(hand.body(name).inertia, arm.body(name).inertia, rtol=0)
    assert_allclose(hand.site("tcp").pos, arm.site("tcp").pos, atol=0)
    assert_array_equal(hand.actuator("fr3_gripper").gainprm, arm.actuator("fr3_gripper").gainprm)


def test_cli_generate_and_check(tmp_path: Path) -> None:
    runner = CliRunner()
    out = tmp_path / "fr3"
    res = runner.invoke(app, ["model", "generate", "-o", str(out)])
    assert res.exit_code == 0, res.output
    assert sorted(p.name for p in out.iterdir()) == sorted(MODEL_FILES)
    res = runner.invoke(app, ["model", "check", "--dir", str(out), "--configurations", "50"])
    assert res.exit_code == 0, res.output
    assert "all checks passed" in res.output
    # a hand-edited file fails the check
    xml = out / "fr3.xml"
    xml.write_text(xml.read_text().replace('pos="0 0 0.333"', 'pos="0 0 0.334"'))
    res = runner.invoke(app, ["model", "check", "--dir", str(out), "--configurations", "50"])
    assert res.exit_code == 1
    assert "FAILED" in res.output
    report = check_model_files(out)
    assert {r.name for r in report.failures} == {"files up to date", "FK MuJoCo vs pinocchio"}
