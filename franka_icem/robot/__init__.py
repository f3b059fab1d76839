"""The FR3 + Franka Hand model: description, generated MJCF/URDF/SRDF files and loaders.

Everything in ``robots/fr3`` is generated from :data:`FR3` (``fr3_description.py``) by
:func:`generate_model_files` (``franka-icem model generate``); ``franka-icem model check`` proves
the files compile, simulate and agree with each other.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from franka_icem.errors import ModelError
from franka_icem.paths import fr3_dir
from franka_icem.robot.fr3_description import FR3, FR3Description
from franka_icem.robot.generate import MODEL_FILES, generate_model_files, render_model_files
from franka_icem.robot.mjcf import hand_spec

if TYPE_CHECKING:
    import mujoco

__all__ = [
    "FR3",
    "MODEL_FILES",
    "FR3Description",
    "fr3_mjcf_path",
    "fr3_scene_path",
    "fr3_srdf_path",
    "fr3_urdf_path",
    "generate_model_files",
    "hand_mjcf_path",
    "hand_spec",
    "load_fr3_model",
    "load_fr3_spec",
    "render_model_files",
]


def _existing(path: Path, what: str) -> Path:
    if not path.is_file():
        raise ModelError(
            f"{what} {str(path)!r} does not exist (regenerate with 'franka-icem model generate')"
        )
    return path


def fr3_mjcf_path() -> Path:
    """``robots/fr3/fr3.xml``: the arm with the hand, no floor."""
    return _existing(fr3_dir() / "fr3.xml", "FR3 MJCF")


def fr3_scene_path() -> Path:
    """``robots/fr3/scene.xml``: the robot on a floor with a light."""
    return _existing(fr3_dir() / "scene.xml", "FR3 scene")


def hand_mjcf_path() -> Path:
    """``robots/fr3/hand.xml``: the Franka Hand alone."""
    return _existing(fr3_dir() / "hand.xml", "Franka Hand MJCF")


def fr3_urdf_path() -> Path:
    """``robots/fr3/fr3.urdf``."""
    return _existing(fr3_dir() / "fr3.urdf", "FR3 URDF")


def fr3_srdf_path() -> Path:
    """``robots/fr3/fr3.srdf``: disabled self-collision pairs."""
    return _existing(fr3_dir() / "fr3.srdf", "FR3 SRDF")


def _mjcf_path(path: str | Path | None) -> Path:
    if path is None:
        return fr3_mjcf_path()
    return _existing(Path(path), "MJCF file")


def load_fr3_spec(path: str | Path | None = None) -> mujoco.MjSpec:
    """The FR3 MJCF (default ``robots/fr3/fr3.xml``) as an editable ``MjSpec``.

    Raises:
        ModelError: if the file does not exist or MuJoCo cannot parse it.
    """
    import mujoco

    file = _mjcf_path(path)
    try:
        return mujoco.MjSpec.from_file(str(file))
    except ValueError as exc:
        raise ModelError(f"cannot parse MJCF {str(file)!r}: {exc}") from exc


def load_fr3_model(path: str | Path | None = None) -> mujoco.MjModel:
    """The compiled FR3 model (default ``robots/fr3/fr3.xml``; pass ``fr3_scene_path()`` for the floor).

    Raises:
        ModelError: if the file does not exist or does not compile.
    """
    import mujoco

    file = _mjcf_path(path)
    try:
        return mujoco.MjModel.from_xml_path(str(file))
    except ValueError as exc:
        raise ModelError(f"cannot compile MJCF {str(file)!r}: {exc}") from exc
