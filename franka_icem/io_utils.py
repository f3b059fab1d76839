"""Small file helpers shared by every reader and writer.

Reading: :func:`read_input_bytes` / :func:`read_input_text` / :func:`load_json_input` /
:func:`load_toml_input` turn a missing file, a directory, an unreadable or oversized file and
bytes that are not UTF-8 text into one clear error naming the file (of the caller's error class),
instead of an ``OSError`` or ``UnicodeDecodeError`` traceback. At most :data:`MAX_INPUT_BYTES`
are read from any input.

Writing: :func:`check_output_file` refuses a directory, a read-only file or a read-only directory
before anything is written; :func:`atomic_write_bytes` writes through a temporary file beside the
target that gets the permissions the umask gives a new file (``0o666 & ~umask``), so the result
is readable by other users exactly as any other file the user creates.
"""

from __future__ import annotations

import hashlib
import json
import os
import stat
import tempfile
import tomllib
from pathlib import Path
from typing import Any

from franka_icem.errors import ConfigError, FrankaIcemError, OutputFileError, TrajectoryFormatError

__all__ = [
    "MAX_INPUT_BYTES",
    "atomic_write_bytes",
    "atomic_write_text",
    "check_input_file",
    "check_output_file",
    "load_json_input",
    "load_toml_input",
    "new_file_mode",
    "read_input_bytes",
    "read_input_text",
    "sha256_file",
    "temp_file_beside",
]

MAX_INPUT_BYTES = 512 * 2**20
"""Largest input file [bytes] any reader accepts (a 1000-step stack trajectory in the ros2 format
is about 20 MB)."""

ErrorType = type[FrankaIcemError]


def check_input_file(path: str | Path, what: str, error: ErrorType = TrajectoryFormatError) -> Path:
    """``path`` if it names something a file can be read from, else ``error``.

    Raises:
        error: when nothing exists at ``path`` ("does not exist"), it is a directory ("is a
            directory"), or it cannot be examined.
    """
    path = Path(path)
    try:
        st = path.stat()
    except FileNotFoundError:
        raise error(f"{what} {str(path)!r} does not exist") from None
    except OSError as exc:
        raise error(f"cannot read {what} {str(path)!r}: {exc.strerror or exc}") from None
    if stat.S_ISDIR(st.st_mode):
        raise error(f"{what} {str(path)!r} is a directory, not a file")
    return path


def read_input_bytes(path: str | Path, what: str, error: ErrorType = TrajectoryFormatError,
                     max_bytes: int = MAX_INPUT_BYTES) -> bytes:
    """The bytes of an input file, or ``error`` naming ``what`` and the path.

    Args:
        path: the file.
        what: what the file is, for messages (``"trajectory file"``).
        error: the exception class to raise.
        max_bytes: read at most this many bytes; a longer file is refused.

    Raises:
        error: when the file does not exist, is a directory, cannot be read or is too large.
    """
    path = check_input_file(path, what, error)
    size = path.stat().st_size
    if size > max_bytes:
        raise error(f"{what} {str(path)!r} has {size} bytes; at most {max_bytes} are read")
    try:
        with open(path, "rb") as fh:
            data = fh.read(max_bytes + 1)
    except OSError as exc:
        raise error(f"cannot read {what} {str(path)!r}: {exc.strerror or exc}") from None
    if len(data) > max_bytes:
        raise error(f"{what} {str(path)!r} holds more than {max_bytes} bytes, the most that is read")
    return data


def read_input_text(path: str | Path, what: str, error: ErrorType = TrajectoryFormatError,
                    max_bytes: int = MAX_INPUT_BYTES) -> str:
    """The UTF-8 text of an input file (see :func:`read_input_bytes`).

    Raises:
        error: as :func:`read_input_bytes`, and when the bytes are not UTF-8 text (naming the
            offset and line of the first bad byte).
    """
    data = read_input_bytes(path, what, error, max_bytes)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        raise error(
            f"{what} {str(path)!r} is not UTF-8 text (byte 0x{data[exc.start]:02x} at offset "
            f"{exc.start}, line {line}); expected a text file"
        ) from None


def load_json_input(path: str | Path, what: str, error: ErrorType = TrajectoryFormatError) -> Any:
    """Parse an input file as JSON (see :func:`read_input_text`).

    Raises:
        error: when the file cannot be read or is not valid JSON (with line and column).
    """
    text = read_input_text(path, what, error)
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise error(f"{path}:{exc.lineno}:{exc.colno}: not valid JSON ({what}): {exc.msg}") from None
    except RecursionError:
        raise error(f"{what} {str(path)!r}: JSON nested too deeply to read") from None
    except ValueError as exc:  # e.g. an integer with more digits than Python converts
        raise error(f"{what} {str(path)!r} is not valid JSON: {exc}") from None


def load_toml_input(path: str | Path, what: str, error: ErrorType = ConfigError) -> dict[str, Any]:
    """Parse an input file as TOML (see :func:`read_input_text`).

    Raises:
        error: when the file cannot be read or is not valid TOML.
    """
    text = read_input_text(path, what, error)
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{what} {str(path)!r} is not valid TOML: {exc}") from None
    except RecursionError:
        raise error(f"{what} {str(path)!r}: TOML nested too deeply to read") from None


def _existing_ancestor(path: Path) -> Path:
    parent = path.parent
    while not parent.exists() and parent != parent.parent:
        if parent.is_symlink():  # a dangling link: creating the directory would fail
            return parent
        parent = parent.parent
    return parent


def check_output_file(path: str | Path, what: str = "output file") -> Path:
    """Refuse an output path that cannot be written as a file, before anything is written.

    Refused: an existing directory, an existing file without write permission (it is not
    replaced behind the user's back), and a target whose nearest existing directory is not a
    directory or is read-only. Write permission is judged by the mode bits (and, for other
    users than root, by ``os.access``), so the verdict is the same for every user.

    Raises:
        OutputFileError: naming the path and why it cannot be written.
    """
    path = Path(path)
    if path.is_dir():
        raise OutputFileError(f"{what} {str(path)!r} is a directory; give a file name")
    if path.exists():
        mode = path.stat().st_mode
        if not mode & 0o222 or not os.access(path, os.W_OK):
            raise OutputFileError(f"{what} {str(path)!r} is read-only; not overwritten (make it "
                                  "writable or choose another name)")
    parent = _existing_ancestor(path)
    if not parent.is_dir():
        raise OutputFileError(f"cannot create {what} {str(path)!r}: {str(parent)!r} is not a directory")
    mode = parent.stat().st_mode
    if not mode & 0o222 or not os.access(parent, os.W_OK | os.X_OK):
        raise OutputFileError(f"cannot create {what} {str(path)!r}: directory {str(parent)!r} is "
                              "read-only")
    return path


def new_file_mode() -> int:
    """Permissions of a newly created file under the current umask (``0o666 & ~umask``)."""
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


def temp_file_beside(path: Path, suffix: str = ".tmp") -> tuple[int, Path]:
    """Create a hidden temporary file in ``path``'s directory with the umask's permissions.

    ``mkstemp`` creates files 0600; they are given :func:`new_file_mode`, so that a file renamed
    into place is readable by whoever may read any other new file of this user.

    Returns:
        (open file descriptor, temporary path).
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix, dir=path.parent)
    try:
        os.fchmod(fd, new_file_mode())
    except BaseException:
        os.close(fd)
        Path(tmp).unlink(missing_ok=True)
        raise
    return fd, Path(tmp)


def atomic_write_bytes(path: str | Path, data: bytes, what: str = "output file") -> Path:
    """Write ``data`` to ``path`` through a temporary file in the same directory.

    An interrupted or failing write leaves either the old file or nothing, never a half-written
    file or a temporary.

    Raises:
        OutputFileError: when ``path`` cannot be written (see :func:`check_output_file`) or the
            write fails.
    """
    path = check_output_file(path, what)
    tmp: Path | None = None
    try:
        fd, tmp = temp_file_beside(path)
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except OSError as exc:
        if tmp is not None:
            tmp.unlink(missing_ok=True)
        raise OutputFileError(f"cannot write {what} {str(path)!r}: {exc.strerror or exc}") from exc
    except BaseException:
        if tmp is not None:
            tmp.unlink(missing_ok=True)
        raise
    return path


def atomic_write_text(path: str | Path, text: str, what: str = "output file") -> Path:
    """Text version of :func:`atomic_write_bytes` (UTF-8)."""
    return atomic_write_bytes(path, text.encode("utf-8"), what)


def sha256_file(path: str | Path) -> str:
    """Hex sha256 of a file's bytes."""
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            digest.update(chunk)
    return digest.hexdigest()
