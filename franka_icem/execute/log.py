"""The execution log: commanded and measured joint states at 1 kHz and every hand call, as CSV.

Layout (``docs/execution.md``): ``#`` comment lines first (file, host, settings, every
``--force`` override), then one header row and one row per control tick (``kind = sample``) or
hand call (``kind = hand``)::

    kind,t,phase,segment,fr3_joint1_ref..7_ref,fr3_joint1_cmd..7_cmd,fr3_joint1..7,fr3_joint1_vel..7_vel,
    hand_call,hand_width,hand_speed,hand_force,hand_epsilon_inner,hand_epsilon_outer,hand_ok,
    hand_width_measured,hand_duration,note

``t`` is the robot's clock [s] from the start of the run; ``_ref`` the file's sample for that tick
(at the speed factor), ``_cmd`` the robot's desired position ``q_d`` (what the motion generator
or impedance reference commanded), unsuffixed the measured position, ``_vel`` the measured
velocity.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from franka_icem.execute.report import HandResult
from franka_icem.io_utils import atomic_write_bytes
from franka_icem.limits import ARM_JOINT_NAMES

__all__ = ["LOG_COLUMNS", "ExecutionLog", "SampleBlock"]

Array = NDArray[np.float64]

_HAND_COLUMNS = ("hand_call", "hand_width", "hand_speed", "hand_force", "hand_epsilon_inner",
                 "hand_epsilon_outer", "hand_ok", "hand_width_measured", "hand_duration")
LOG_COLUMNS: tuple[str, ...] = (
    "kind", "t", "phase", "segment",
    *(f"{n}_ref" for n in ARM_JOINT_NAMES),
    *(f"{n}_cmd" for n in ARM_JOINT_NAMES),
    *ARM_JOINT_NAMES,
    *(f"{n}_vel" for n in ARM_JOINT_NAMES),
    *_HAND_COLUMNS, "note",
)


@dataclass(frozen=True)
class SampleBlock:
    """Consecutive control ticks of one phase.

    Attributes:
        phase: ``approach`` (to the start), ``segment``, ``settle`` or ``stop``.
        segment: segment index (-1 for the approach).
        t: (n,) [s] robot time from the start of the run.
        q_ref: (n, 7) [rad] the file's sample for each tick (NaN where there is none).
        q_cmd: (n, 7) [rad] the robot's desired position.
        q: (n, 7) [rad] measured position; dq: (n, 7) [rad/s] measured velocity.
    """

    phase: str
    segment: int
    t: Array
    q_ref: Array
    q_cmd: Array
    q: Array
    dq: Array


class ExecutionLog:
    """Collects what a run did and writes it as CSV (see the module docstring)."""

    def __init__(self) -> None:
        self.header: list[str] = []
        self.blocks: list[SampleBlock] = []
        self.hand: list[tuple[float, HandResult]] = []
        self.notes: list[tuple[float, str]] = []

    def add_header(self, key: str, value: object) -> None:
        """One ``# key: value`` comment line (values as JSON)."""
        text = value if isinstance(value, str) else json.dumps(value)
        self.header.append(f"{key}: {text}".replace("\n", " "))

    def add_block(self, block: SampleBlock) -> None:
        if block.t.size:
            self.blocks.append(block)

    def add_hand(self, t: float, result: HandResult) -> None:
        self.hand.append((t, result))

    def add_note(self, t: float, text: str) -> None:
        self.notes.append((t, text.replace("\n", " ").replace(",", ";")))

    @property
    def num_samples(self) -> int:
        return sum(b.t.size for b in self.blocks)

    def render(self) -> str:
        """The CSV text."""
        empty_joint = "," * 27  # 4 x 7 joint cells minus one separator
        rows: list[tuple[float, int, str]] = []
        for b in self.blocks:
            for k in range(b.t.size):
                cells = np.concatenate([b.q_ref[k], b.q_cmd[k], b.q[k], b.dq[k]])
                joint = ",".join("" if not np.isfinite(x) else f"{x:.9f}" for x in cells)
                rows.append((float(b.t[k]), 0, f"sample,{b.t[k]:.4f},{b.phase},{b.segment},{joint}"
                                                f"{',' * len(_HAND_COLUMNS)},"))
        for t, h in self.hand:
            hand = (f"{h.kind},{h.width:.6f},{h.speed:.6f},{h.force:.3f},{h.epsilon_inner:.6f},"
                    f"{h.epsilon_outer:.6f},{int(h.ok)},{h.measured_width:.6f},{h.duration:.4f}")
            note = h.message.replace(",", ";")
            rows.append((t, 1, f"hand,{t:.4f},hand,{h.after_segment},{empty_joint},{hand},{note}"))
        for t, text in self.notes:
            rows.append((t, 2, f"note,{t:.4f},note,,{empty_joint},{',' * (len(_HAND_COLUMNS) - 1)},{text}"))
        rows.sort(key=lambda r: (r[0], r[1]))
        out = [f"# {line}" for line in self.header]
        out.append(",".join(LOG_COLUMNS))
        out.extend(r[2] for r in rows)
        return "\n".join(out) + "\n"

    def write(self, path: str | Path) -> Path:
        """Write the CSV atomically; returns the path."""
        path = Path(path)
        atomic_write_bytes(path, self.render().encode())
        return path
