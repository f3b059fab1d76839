"""Offscreen MP4 videos of a replay in the FR3 scene, and of a plan re-simulated in its twin.

Both use the same camera (by default ``wide``, placed from the table's geometry), so a twin video
and an FR3 video of the same plan can be put side by side. Rendering is offscreen with
``mujoco.Renderer``; without a display MuJoCo needs ``MUJOCO_GL=egl`` (works without a GPU through
Mesa) or ``osmesa`` set *before* it is first imported: this module sets ``egl`` when the variable
is unset and MuJoCo is not imported yet, and the ``franka-icem`` replay commands do the same.
Frames are encoded with imageio + imageio-ffmpeg (H.264, yuv420p).
"""

from __future__ import annotations

import os
import sys

if "mujoco" not in sys.modules:
    os.environ.setdefault("MUJOCO_GL", "egl")

import logging
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from franka_icem.cartesian_plan import CartesianPlan
from franka_icem.errors import ConfigError, FrankaIcemError
from franka_icem.replay.fr3_scene import FR3Scene
from franka_icem.replay.replayer import episode_from_plan
from franka_icem.replay.report import ReplayReport
from franka_icem.scene.config import TwinConfig

__all__ = ["CAMERAS", "PlanVideo", "VideoConfig", "VideoError", "render_plan_video", "render_replay_video"]

logger = logging.getLogger(__name__)

CAMERAS: tuple[str, ...] = ("wide", "overview", "top")
"""``wide``: a free camera placed from the table's geometry that shows the table and the whole arm
(the same view in the twin and the FR3 scene); ``overview`` and ``top``: the scenes' fixed cameras
(framed for the twin's gripper workspace)."""


class VideoError(FrankaIcemError):
    """A video cannot be rendered or written (no OpenGL context, no encoder)."""


@dataclass(frozen=True)
class VideoConfig:
    """How a video is rendered.

    Attributes:
        fps: frames per second of the file.
        width, height: frame size [px] (multiples of 16, at most 1600 x 1200).
        camera: one of :data:`CAMERAS` (default ``wide``).
        speed: playback speed (2 plays twice as fast as real time).
        quality: imageio-ffmpeg quality, 0 (worst) to 10 (best).
    """

    fps: int = 25
    width: int = 640
    height: int = 480
    camera: str = "wide"
    speed: float = 1.0
    quality: float = 7.0

    def __post_init__(self) -> None:
        if not 1 <= self.fps <= 120:
            raise ConfigError(f"video fps must lie in 1..120, got {self.fps}")
        if not (16 <= self.width <= 1600 and 16 <= self.height <= 1200 and self.width % 16 == 0
                and self.height % 16 == 0):
            raise ConfigError(f"video size must be multiples of 16 within 16..1600 x 16..1200 px, got "
                              f"{self.width} x {self.height}")
        if self.camera not in CAMERAS:
            raise ConfigError(f"unknown camera {self.camera!r}; valid cameras: {', '.join(CAMERAS)}")
        if not (np.isfinite(self.speed) and 0.05 <= self.speed <= 20.0):
            raise ConfigError(f"video speed must lie in [0.05, 20], got {self.speed!r}")
        if not 0.0 <= self.quality <= 10.0:
            raise ConfigError(f"video quality must lie in [0, 10], got {self.quality!r}")


@dataclass(frozen=True)
class PlanVideo:
    """What :func:`render_plan_video` wrote.

    Attributes:
        path: the MP4 file.
        frames: number of frames.
        tcp_deviation_max: [m] largest distance between the re-simulated twin TCP and the plan's
            recorded TCP (0 when the twin reproduces the plan exactly).
        success: the task's success test at the end of the re-simulation.
    """

    path: Path
    frames: int
    tcp_deviation_max: float
    success: bool


def _camera(cfg: VideoConfig, twin: TwinConfig) -> str | mujoco.MjvCamera:
    """The named camera, or the ``wide`` free camera: looking at the middle between the FR3 base
    and the table centre from the same direction as ``overview``, far enough to see the arm."""
    if cfg.camera != "wide":
        return cfg.camera
    t = twin.table
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = [0.5 * t.center[0], 0.5 * t.center[1], t.top_z + 0.25]
    cam.distance = 1.2 * max(t.size[0], t.size[1]) + 0.2
    cam.azimuth = 138.6
    cam.elevation = -24.0
    return cam


def _renderer(model: mujoco.MjModel, cfg: VideoConfig) -> mujoco.Renderer:
    try:
        return mujoco.Renderer(model, height=cfg.height, width=cfg.width)
    except Exception as exc:  # MuJoCo raises several types when no GL context can be created
        raise VideoError(f"cannot create an offscreen OpenGL context ({exc}); set MUJOCO_GL=egl (or osmesa) "
                         "before starting Python") from exc


def _write_mp4(frames: Iterator[NDArray[np.uint8]], path: Path, cfg: VideoConfig) -> int:
    try:
        import imageio.v2 as iio
    except ImportError as exc:
        raise VideoError("writing MP4 needs imageio and imageio-ffmpeg "
                         "(pip install imageio imageio-ffmpeg)") from exc
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.tmp{path.suffix or '.mp4'}")
    count = 0
    try:
        writer: Any = iio.get_writer(str(tmp), format="FFMPEG", mode="I", fps=cfg.fps, codec="libx264",
                                     quality=cfg.quality, pixelformat="yuv420p", macro_block_size=16)
    except Exception as exc:  # imageio raises its own and ffmpeg's errors
        raise VideoError(f"cannot open an MP4 writer for {str(path)!r} ({exc}); is imageio-ffmpeg "
                         "installed?") from exc
    try:
        for frame in frames:
            writer.append_data(frame)
            count += 1
    except BaseException:
        writer.close()
        tmp.unlink(missing_ok=True)
        raise
    writer.close()
    os.replace(tmp, path)
    return count


def _frame_rows(duration: float, dt: float, cfg: VideoConfig) -> NDArray[np.int64]:
    """Row index (time / dt) of every frame."""
    times = np.arange(0.0, duration + 1e-9, cfg.speed / cfg.fps)
    return np.minimum(np.round(times / dt).astype(np.int64), max(0, round(duration / dt)))


def render_replay_video(report: ReplayReport, scene: FR3Scene, path: str | Path,
                        config: VideoConfig | None = None) -> Path:
    """Render a replay (its recorded ``qpos``) as an MP4.

    Args:
        report: a report from :func:`~franka_icem.replay.replay_trajectory` with
            ``ReplayConfig.record_qpos`` (the default).
        scene: the FR3 scene it was replayed in.
        path: output ``.mp4``.
        config: rendering settings.

    Raises:
        ConfigError: when the report has no recorded ``qpos``.
        VideoError: when no OpenGL context or encoder is available.
    """
    cfg = config or VideoConfig()
    rec = report.recording
    if rec is None or rec.qpos.shape[1] != scene.model.nq:
        raise ConfigError("the replay report has no recorded qpos of this scene; replay with "
                          "ReplayConfig(record_qpos=True)")
    m = scene.model
    data = scene.new_data()
    data.mocap_pos[scene.goal_mocap] = rec.goals[: len(scene.goal_mocap)]
    rows = _frame_rows(float(rec.t[-1]), float(m.opt.timestep), cfg)
    rows = np.minimum(rows, rec.num_rows - 1)
    renderer = _renderer(m, cfg)
    camera = _camera(cfg, scene.cfg)

    def frames() -> Iterator[NDArray[np.uint8]]:
        for r in rows:
            data.qpos[:] = rec.qpos[r]
            mujoco.mj_forward(m, data)
            renderer.update_scene(data, camera=camera)
            yield np.asarray(renderer.render(), dtype=np.uint8)

    out = Path(path)
    try:
        n = _write_mp4(frames(), out, cfg)
    finally:
        renderer.close()
    logger.info("wrote %s: %d frames of the FR3 replay", out, n)
    return out


def render_plan_video(plan: CartesianPlan, twin: TwinConfig, path: str | Path,
                      config: VideoConfig | None = None) -> PlanVideo:
    """Re-simulate a plan's actions in its twin (from its episode) and render it as an MP4.

    The twin is stepped exactly as the planner's environment steps it (one control per
    ``substeps`` physics steps); frames are taken at the video's rate in between.

    Raises:
        ConfigError: when the plan records no episode or does not fit the twin.
        VideoError: when no OpenGL context or encoder is available.
    """
    from franka_icem.twin.env import TwinEnv

    cfg = config or VideoConfig()
    if plan.task != twin.task:
        raise ConfigError(f"the plan is for task {plan.task!r} but the twin describes {twin.task!r}")
    episode = episode_from_plan(plan)
    env = TwinEnv(twin)
    env.reset_to(episode)
    m, d = env.model, env.data
    dt = float(m.opt.timestep)
    total = plan.num_steps * env.substeps
    rows = _frame_rows(total * dt, dt, cfg)
    renderer = _renderer(m, cfg)
    camera = _camera(cfg, twin)
    deviation = [0.0]
    if plan.num_steps:
        deviation[0] = float(np.linalg.norm(env.tcp - plan.tcp[0]))

    def frames() -> Iterator[NDArray[np.uint8]]:
        nxt = 0

        def due(step: int) -> Iterator[NDArray[np.uint8]]:
            nonlocal nxt
            while nxt < rows.size and rows[nxt] <= step:
                renderer.update_scene(d, camera=camera)
                yield np.asarray(renderer.render(), dtype=np.uint8)
                nxt += 1

        step = 0
        yield from due(step)
        for t in range(plan.num_steps):
            env.apply_action(d.qpos, d.qvel, d.ctrl, d.act, plan.actions[t])
            for _ in range(env.substeps):
                mujoco.mj_step(m, d)
                step += 1
                yield from due(step)
            deviation[0] = max(deviation[0], float(np.linalg.norm(env.tcp - plan.tcp[t + 1])))

    out = Path(path)
    try:
        n = _write_mp4(frames(), out, cfg)
    finally:
        renderer.close()
    success = env.success()
    if deviation[0] > 1e-3:
        logger.info("the twin re-simulation leaves the plan's recorded TCP by up to %.1f mm",
                       1e3 * deviation[0])
    logger.info("wrote %s: %d frames of the twin plan", out, n)
    return PlanVideo(path=out, frames=n, tcp_deviation_max=deviation[0], success=success)
