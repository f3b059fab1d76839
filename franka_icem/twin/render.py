"""Offscreen pictures of a twin or FR3 scene, so a user can check the twin against the real table.

Rendering needs an OpenGL context; without a display set ``MUJOCO_GL=egl`` (or ``osmesa``)
*before* MuJoCo is first imported (the ``franka-icem`` CLI does this when it is unset).
"""

from __future__ import annotations

import logging
import struct
import zlib
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
from numpy.typing import NDArray

from franka_icem.errors import ConfigError, ModelError
from franka_icem.scene.config import TwinConfig
from franka_icem.tasks import Episode, get_task
from franka_icem.twin.builder import build_fr3_scene_spec, compile_spec, place_episode
from franka_icem.twin.env import TwinEnv

__all__ = ["CAMERAS", "RenderConfig", "render_scene", "write_png"]

logger = logging.getLogger(__name__)

CAMERAS: tuple[str, ...] = ("overview", "top")
"""Cameras every scene has."""


@dataclass(frozen=True)
class RenderConfig:
    """What to render.

    Attributes:
        seed: episode seed (object starts and goals).
        fr3: render the FR3 scene (arm at its ``home`` keyframe) instead of the twin.
        camera: one of :data:`CAMERAS`.
        width, height: image size [px] (at most 1600 x 1200).
        show_workspace: draw the twin's TCP workspace box (the ``workspace`` site, twin only).
    """

    seed: int = 0
    fr3: bool = False
    camera: str = "overview"
    show_workspace: bool = False
    width: int = 960
    height: int = 720

    def __post_init__(self) -> None:
        from franka_icem.tasks.sampling import check_seed

        check_seed(self.seed, "seed")
        if self.camera not in CAMERAS:
            raise ConfigError(f"unknown camera {self.camera!r}; valid cameras: {', '.join(CAMERAS)}")
        if not (16 <= self.width <= 1600 and 16 <= self.height <= 1200):
            raise ConfigError(f"image size must be within 16..1600 x 16..1200 px, got "
                              f"{self.width} x {self.height}")


def _fr3_model_and_data(cfg: TwinConfig, episode: Episode) -> tuple[mujoco.MjModel, mujoco.MjData]:
    model = compile_spec(build_fr3_scene_spec(cfg, n_goals=max(1, len(episode.goals))))
    data = mujoco.MjData(model)
    try:
        key = model.key("home").id
    except KeyError:
        key = None
    if key is not None:
        mujoco.mj_resetDataKeyframe(model, data, key)
    else:
        logger.warning("the FR3 model has no 'home' keyframe; rendering the arm at qpos0")
    place_episode(model, data, episode)
    return model, data


def render_scene(cfg: TwinConfig, render: RenderConfig | None = None) -> NDArray[np.uint8]:
    """Render the scene of a twin description at an episode's start.

    Args:
        cfg: the twin description (its task draws the episode).
        render: what to render (default: twin, seed 0, overview camera, 960 x 720).

    Returns:
        (height, width, 3) RGB image.

    Raises:
        ModelError: if the FR3 model is needed but missing, or no OpenGL context can be made.
    """
    rc = render or RenderConfig()
    env = TwinEnv(cfg, get_task(cfg.task))
    episode = env.reset(rc.seed)
    if rc.fr3:
        model, data = _fr3_model_and_data(cfg, episode)
    else:
        model, data = env.model, env.data
    mujoco.mj_forward(model, data)
    try:
        renderer = mujoco.Renderer(model, height=rc.height, width=rc.width)
    except Exception as exc:  # MuJoCo raises several types when no GL context can be created
        raise ModelError(f"cannot create an offscreen OpenGL context ({exc}); set MUJOCO_GL=egl "
                         "(or osmesa) before starting Python") from exc
    option = mujoco.MjvOption()
    option.sitegroup[3] = 1 if rc.show_workspace else 0
    try:
        renderer.update_scene(data, camera=rc.camera, scene_option=option)
        if rc.show_workspace:  # a translucent box would still cast a full shadow
            renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
        image = np.array(renderer.render(), dtype=np.uint8)
    finally:
        renderer.close()
    return image


def write_png(image: NDArray[np.uint8], path: str | Path) -> Path:
    """Write an RGB image (H, W, 3) uint8 as a PNG file (no extra dependency)."""
    img = np.ascontiguousarray(image, dtype=np.uint8)
    if img.ndim != 3 or img.shape[2] != 3:
        raise ConfigError(f"expected an (H, W, 3) RGB image, got shape {img.shape}")
    h, w, _ = img.shape
    raw = b"".join(b"\x00" + img[row].tobytes() for row in range(h))

    def chunk(tag: bytes, payload: bytes) -> bytes:
        return (struct.pack(">I", len(payload)) + tag + payload
                + struct.pack(">I", zlib.crc32(tag + payload) & 0xFFFFFFFF))

    png = (b"\x89PNG\r\n\x1a\n"
           + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
           + chunk(b"IDAT", zlib.compress(raw, 6))
           + chunk(b"IEND", b""))
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_bytes(png)
    return out
