"""Write the model files of ``robots/fr3`` from the description (``franka-icem model generate``)."""

from __future__ import annotations

import logging
from pathlib import Path

from franka_icem.errors import ModelError
from franka_icem.robot.fr3_description import FR3, FR3Description
from franka_icem.robot.mjcf import fr3_mjcf_text, hand_mjcf_text, scene_mjcf_text
from franka_icem.robot.urdf import fr3_srdf_text, fr3_urdf_text

__all__ = ["MODEL_FILES", "generate_model_files", "render_model_files", "stale_model_files"]

logger = logging.getLogger(__name__)

MODEL_FILES: tuple[str, ...] = ("fr3.xml", "hand.xml", "scene.xml", "fr3.urdf", "fr3.srdf")
"""The generated files, relative to the model directory."""

SCENE_FILES: tuple[str, ...] = ("fr3.xml", "hand.xml", "scene.xml")
"""The MuJoCo files among :data:`MODEL_FILES` (each compiles on its own)."""


def render_model_files(desc: FR3Description = FR3) -> dict[str, str]:
    """The text of every generated file, by file name."""
    return {
        "fr3.xml": fr3_mjcf_text(desc),
        "hand.xml": hand_mjcf_text(desc),
        "scene.xml": scene_mjcf_text("fr3.xml"),
        "fr3.urdf": fr3_urdf_text(desc),
        "fr3.srdf": fr3_srdf_text(desc),
    }


def generate_model_files(out_dir: str | Path, desc: FR3Description = FR3) -> tuple[Path, ...]:
    """Write :data:`MODEL_FILES` into ``out_dir`` (created if missing).

    Returns:
        The written paths, in :data:`MODEL_FILES` order.

    Raises:
        ModelError: if ``out_dir`` exists and is not a directory.
    """
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise ModelError(f"output path {str(out)!r} is not a directory")
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for name, text in render_model_files(desc).items():
        path = out / name
        path.write_text(text, encoding="utf-8")
        written.append(path)
        logger.info("wrote %s", path)
    return tuple(written)


def stale_model_files(model_dir: str | Path, desc: FR3Description = FR3) -> tuple[str, ...]:
    """Names of generated files in ``model_dir`` that are missing or differ from the description."""
    folder = Path(model_dir)
    stale = []
    for name, text in render_model_files(desc).items():
        path = folder / name
        if not path.is_file() or path.read_text(encoding="utf-8") != text:
            stale.append(name)
    return tuple(stale)
