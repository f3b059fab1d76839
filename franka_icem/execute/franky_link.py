"""The robot side of ``execute``: franky (libfranka + Ruckig) driving an FR3 and its Franka Hand.

Only this module imports franky (the optional ``[robot]`` extra). Every motion runs
asynchronously while the calling thread polls, so that Ctrl-C (``KeyboardInterrupt``) reaches
Python at once; the poll then replaces the motion with a stop motion and waits for the arm to come
to rest. franky's control exceptions (reflexes, aborted motions) become a one-line message.

Motion types (``docs/execution.md`` has the measurements):

- ``stream``: a ``JointImpedanceTrackingMotion`` (franky's client-side joint impedance controller
  on libfranka's torque interface) whose reference is set to the file's next 1 kHz sample in
  franky's per-tick motion callback, with the inertia feed-forward ``M(q) ddq``. Stopped by a
  ``TorqueStopMotion``.
- ``waypoints``: a ``JointWaypointMotion`` (libfranka's joint position interface, Ruckig
  between waypoints) through every ``step``-th sample with its velocity and a minimum time equal
  to the file's. Stopped by a ``JointStopMotion``.
"""

from __future__ import annotations

import contextlib
import importlib
import logging
import signal
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from franka_icem.errors import RobotUnavailable
from franka_icem.execute.reference import SegmentReference
from franka_icem.gripper import GripperAction

__all__ = ["FrankyLink", "HandCall", "MotionRecord", "import_franky"]

logger = logging.getLogger(__name__)

Array = NDArray[np.float64]

CTRL_C = threading.Event()
"""Set by the SIGINT handler of :func:`ctrl_c_latch`: a Ctrl-C the polling loops see even when a
franky call consumed the ``KeyboardInterrupt`` it raised (the extension checks Python's signals
inside its own calls; a test's SIGINT during a run was lost three times under load and the run
COMPLETED all its segments)."""


def _on_sigint(signum: int, frame: Any) -> None:
    CTRL_C.set()
    raise KeyboardInterrupt


@contextlib.contextmanager
def ctrl_c_latch() -> Iterator[None]:
    """Within: SIGINT sets :data:`CTRL_C` and raises ``KeyboardInterrupt`` (Python's default
    does only the latter); the previous handler comes back after. A no-op off the main thread."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    CTRL_C.clear()
    previous = signal.signal(signal.SIGINT, _on_sigint)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
        CTRL_C.clear()


def _raise_if_ctrl_c() -> None:
    """Raise the ``KeyboardInterrupt`` of a latched Ctrl-C (and unlatch it)."""
    if CTRL_C.is_set():
        CTRL_C.clear()
        raise KeyboardInterrupt


POLL_PERIOD = 0.002
"""[s] how often the calling thread looks at a running motion."""
STOP_SAMPLES = 10
"""Robot states logged (5 ms apart) after a stop motion has ended."""


def import_franky() -> Any:
    """The ``franky`` module.

    Raises:
        RobotUnavailable: when franky-control is not installed or does not load.
    """
    try:
        return importlib.import_module("franky")
    except ImportError as exc:
        raise RobotUnavailable(
            f"franky is not available ({exc}); install the robot extra: pip install -e '.[robot]'"
        ) from exc


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


@dataclass(frozen=True)
class MotionRecord:
    """What the robot reported during one motion, one row per control tick.

    Attributes:
        t: (n,) [s] robot time (franky's ``RobotState.time``).
        rel: (n,) [s] time since the motion started.
        q_ref: (n, 7) [rad] the file's sample for each tick (NaN for the approach).
        q_cmd: (n, 7) [rad] commanded position (the impedance reference in effect, or ``q_d``).
        q: (n, 7) [rad] measured position; dq: (n, 7) [rad/s] measured velocity.
        end_index: first row at or after the reference's last sample (n when never reached).
        stop_index: row at which the motion was replaced by a stop motion (n when it was not).
        settled: whether the arm came to rest at the last sample within the tolerance.
        settle_time: [s] from the last sample to rest.
        final_q: (7,) [rad] measured position once the motion (and any stop) ended.
        final_dq: (7,) [rad/s] measured velocity then.
        interrupted: Ctrl-C stopped the motion.
        error: franky's control exception in one line (None when the motion ended normally).
    """

    t: Array
    rel: Array
    q_ref: Array
    q_cmd: Array
    q: Array
    dq: Array
    end_index: int
    stop_index: int
    settled: bool
    settle_time: float
    final_q: Array
    final_dq: Array
    interrupted: bool = False
    error: str | None = None


@dataclass(frozen=True)
class HandCall:
    """What one Franka Hand call returned.

    Attributes:
        ok: the hand's answer (False on a failed grasp, a timeout or an exception).
        width: [m] finger opening afterwards; is_grasped: the hand's grasp flag afterwards.
        duration: [s] wall time of the call.
        message: why it failed (empty when ok).
        interrupted: Ctrl-C stopped it.
    """

    ok: bool
    width: float
    is_grasped: bool
    duration: float
    message: str = ""
    interrupted: bool = False


class _Recorder:
    """Preallocated buffers written from franky's motion callback (the 1 kHz control thread)."""

    def __init__(self, capacity: int) -> None:
        self.capacity = capacity
        self.n = 0
        self.t = np.full(capacity, np.nan)
        self.rel = np.full(capacity, np.nan)
        self.q_ref = np.full((capacity, 7), np.nan)
        self.q_cmd = np.full((capacity, 7), np.nan)
        self.q = np.full((capacity, 7), np.nan)
        self.dq = np.full((capacity, 7), np.nan)

    def add(self, t: float, rel: float, q_ref: Array | None, q_cmd: Array, q: Array, dq: Array) -> None:
        k = self.n
        if k >= self.capacity:
            return
        self.t[k], self.rel[k] = t, rel
        if q_ref is not None:
            self.q_ref[k] = q_ref
        self.q_cmd[k], self.q[k], self.dq[k] = q_cmd, q, dq
        self.n = k + 1

    def last(self) -> tuple[float, Array, Array] | None:
        k = self.n - 1
        if k < 0:
            return None
        return float(self.rel[k]), self.q[k], self.dq[k]


class FrankyLink:
    """A connection to one FR3 (and its hand) through franky.

    Args:
        host: FCI address.
        with_hand: also connect to the Franka Hand.

    Raises:
        RobotUnavailable: when franky is missing or the robot (or hand) cannot be reached.
    """

    def __init__(self, host: str, with_hand: bool = True) -> None:
        self.franky = import_franky()
        fr = self.franky
        self.host = host
        try:
            self.robot = fr.Robot(host, realtime_config=fr.RealtimeConfig.Ignore)
        except Exception as exc:
            raise RobotUnavailable(f"cannot connect to the robot at {host}: {_one_line(exc)}") from exc
        self.gripper: Any = None
        if with_hand:
            try:
                self.gripper = fr.Gripper(host)
            except Exception as exc:
                raise RobotUnavailable(
                    f"cannot connect to the Franka Hand at {host}: {_one_line(exc)}") from exc
        try:
            self.robot.recover_from_errors()
        except Exception as exc:  # pragma: no cover - depends on the robot's state
            logger.warning("recover_from_errors failed: %s", _one_line(exc))
        self.robot.relative_dynamics_factor = 1.0

    # -- state ----------------------------------------------------------------------------------
    def joint_state(self) -> tuple[Array, Array]:
        """(q (7,) [rad], dq (7,) [rad/s]) measured now."""
        s = self.robot.state
        return np.array(s.q, dtype=np.float64), np.array(s.dq, dtype=np.float64)

    def time(self) -> float:
        """[s] the robot's clock."""
        return float(self.robot.state.time.to_sec())

    def hand_width(self) -> float:
        """[m] finger opening (NaN without a hand)."""
        return float("nan") if self.gripper is None else float(self.gripper.width)

    def versions(self) -> dict[str, str]:
        try:
            from importlib.metadata import version
            return {"franky-control": version("franky-control")}
        except Exception:  # pragma: no cover
            return {}

    # -- motions --------------------------------------------------------------------------------
    def _run(self, motion: Any, rec: _Recorder, stop_motion: Callable[[], Any],
             end_motion: Callable[[], Any], end_rel: float,
             q_end: Array | None, settle_tol: float, settle_vel: float, settle_timeout: float,
             in_motion_settle: bool) -> MotionRecord:
        """Start ``motion`` and poll it; see :class:`MotionRecord` for what comes back."""
        robot = self.robot
        interrupted = False
        error: str | None = None
        stop_index = -1
        settled = False
        settle_time = float("nan")
        t_end_wall: float | None = None
        try:
            robot.move(motion, asynchronous=True)
            t_start = time.monotonic()
            while True:
                time.sleep(POLL_PERIOD)
                _raise_if_ctrl_c()
                if not robot.is_in_control:
                    if rec.n > 0 or time.monotonic() - t_start > 2.0:
                        break
                    continue
                last = rec.last()
                if not in_motion_settle or last is None or q_end is None:
                    continue
                rel, q, dq = last
                if rel < end_rel:
                    continue
                t_end_wall = t_end_wall or time.monotonic()
                at_rest = (np.max(np.abs(q - q_end)) < settle_tol and np.max(np.abs(dq)) < settle_vel)
                if at_rest or time.monotonic() - t_end_wall > settle_timeout:
                    settled, settle_time = bool(at_rest), rel - end_rel
                    stop_index = rec.n
                    robot.move(end_motion(), asynchronous=True)
                    break
        except KeyboardInterrupt:
            CTRL_C.clear()
            interrupted = True
            stop_index = rec.n
            logger.warning("Ctrl-C: stopping the arm with a stop motion")
            try:
                robot.move(stop_motion(), asynchronous=True)
            except Exception as exc:
                error = _one_line(exc)
        except Exception as exc:
            error = _one_line(exc)
        error, late = self._join(error, interrupted, stop_motion)
        if late:  # Ctrl-C while waiting for the motion to end: stopped there
            interrupted, stop_index = True, rec.n
        if stop_index >= 0:  # the stop motion runs without our callback: sample the arm at rest
            for _ in range(STOP_SAMPLES):
                s = robot.state
                rec.add(float(s.time.to_sec()), float("nan"), None, np.asarray(s.q), np.asarray(s.q),
                        np.asarray(s.dq))
                time.sleep(0.005)
        q_f, dq_f = self.joint_state()
        if not in_motion_settle and q_end is not None and error is None and not interrupted:
            settled, settle_time, q_f, dq_f = self._settle_idle(q_end, settle_tol, settle_vel, settle_timeout)
        n = rec.n
        rels = rec.rel[:n]
        m = int(np.sum(np.isfinite(rels)))
        end_index = int(np.searchsorted(rels[:m], end_rel - 1e-9)) if m else n
        if end_index >= m:  # never reached the last sample
            end_index = n
        return MotionRecord(
            t=rec.t[:n].copy(), rel=rec.rel[:n].copy(), q_ref=rec.q_ref[:n].copy(),
            q_cmd=rec.q_cmd[:n].copy(), q=rec.q[:n].copy(), dq=rec.dq[:n].copy(),
            end_index=end_index, stop_index=n if stop_index < 0 else stop_index,
            settled=settled, settle_time=settle_time, final_q=q_f, final_dq=dq_f,
            interrupted=interrupted, error=error,
        )

    def _join(self, error: str | None, interrupted: bool, stop_motion: Callable[[], Any]
              ) -> tuple[str | None, bool]:
        """Wait (interruptibly) for the current motion, stop included, to end.

        Returns:
            (its error, whether a first Ctrl-C came while waiting: the motion was then stopped
            with ``stop_motion`` as in the polling loop, and the run counts as interrupted).
        """
        late = False
        while True:
            try:
                while self.robot.is_in_control:
                    time.sleep(POLL_PERIOD)
                    _raise_if_ctrl_c()
                self.robot.join_motion()
                _raise_if_ctrl_c()
                return error, late
            except KeyboardInterrupt:
                CTRL_C.clear()
                if interrupted or late:  # a second Ctrl-C while stopping: keep waiting for the stop
                    logger.warning("Ctrl-C again: waiting for the stop motion to end")
                    continue
                late = True
                logger.warning("Ctrl-C: stopping the arm with a stop motion")
                try:
                    self.robot.move(stop_motion(), asynchronous=True)
                except Exception as exc:
                    error = error or _one_line(exc)
            except Exception as exc:
                text = _one_line(exc)
                if (interrupted or late) and "preempted" in text.lower():
                    return error, late
                return error or text, late

    def _settle_idle(self, q_end: Array, tol: float, vel: float, timeout: float
                     ) -> tuple[bool, float, Array, Array]:
        t0 = time.monotonic()
        while True:
            q, dq = self.joint_state()
            if np.max(np.abs(q - q_end)) < tol and np.max(np.abs(dq)) < vel:
                return True, time.monotonic() - t0, q, dq
            if time.monotonic() - t0 > timeout:
                return False, time.monotonic() - t0, q, dq
            time.sleep(0.005)

    def move_to(self, q_target: Array, speed: float, settle_tol: float, settle_vel: float,
                settle_timeout: float) -> MotionRecord:
        """A slow joint motion (Ruckig, joint position interface) to ``q_target``."""
        fr = self.franky
        motion = fr.JointMotion(np.asarray(q_target, dtype=np.float64), relative_dynamics_factor=float(speed))
        rec = _Recorder(600_000)

        def callback(state: Any, dt: Any, rel: Any, abs_time: Any, signal: Any) -> None:
            rec.add(state.time.to_sec(), rel.to_sec(), None, state.q_d, state.q, state.dq)

        motion.register_callback(callback)
        return self._run(motion, rec, fr.JointStopMotion, fr.JointStopMotion, 0.0, np.asarray(q_target),
                         settle_tol,
                         settle_vel, settle_timeout, in_motion_settle=False)

    def stream_segment(self, ref: SegmentReference, stiffness: Array, settle_tol: float, settle_vel: float,
                       settle_timeout: float) -> MotionRecord:
        """Every sample of ``ref`` as the joint impedance reference, one per control tick."""
        fr = self.franky
        n = ref.num_samples
        motion = fr.JointImpedanceTrackingMotion(stiffness=np.asarray(stiffness, dtype=np.float64))
        Q, DQ, DDQ = ref.q, ref.dq, ref.ddq
        motion.set_reference(fr.JointReference(q=Q[0], dq=DQ[0]))
        model = self.robot.model
        JointReference = fr.JointReference
        rec = _Recorder(n + int((settle_timeout + 2.0) * 1000))
        current = [0]

        def callback(state: Any, dt: Any, rel: Any, abs_time: Any, signal: Any) -> None:
            t_rel = rel.to_sec()
            k = min(int(t_rel * 1000.0 + 0.5), n - 1)
            rec.add(state.time.to_sec(), t_rel, Q[k], Q[current[0]], state.q, state.dq)
            nxt = min(k + 1, n - 1)
            current[0] = nxt
            motion.set_reference(JointReference(q=Q[nxt], dq=DQ[nxt], tau_ff=model.mass(state) @ DDQ[nxt]))

        motion.register_callback(callback)

        def end_motion() -> Any:
            # the arm is at rest at the last sample: end the torque loop at once, without the
            # damping-only ramp (under a payload the controller does not know, the arm would sag)
            return fr.TorqueStopMotion(ramp_duration=0.0, velocity_epsilon=2.0 * settle_vel,
                                       max_duration=0.05)

        return self._run(motion, rec, fr.TorqueStopMotion, end_motion, ref.duration, Q[-1], settle_tol,
                         settle_vel, settle_timeout, in_motion_settle=True)

    def waypoint_segment(self, ref: SegmentReference, step: int, settle_tol: float, settle_vel: float,
                         settle_timeout: float) -> MotionRecord:
        """A Ruckig waypoint motion through every ``step``-th sample of ``ref``."""
        fr = self.franky
        n = ref.num_samples
        idx = [*range(step, n - 1, step), n - 1]
        waypoints = []
        prev = 0
        for i in idx:
            dq = ref.dq[i] if i < n - 1 else np.zeros(7)
            waypoints.append(fr.JointWaypoint(fr.JointState(ref.q[i], dq),
                                              minimum_time=fr.Duration(int(i - prev))))
            prev = i
        motion = fr.JointWaypointMotion(waypoints)
        Q = ref.q
        rec = _Recorder(n + 600_000)

        def callback(state: Any, dt: Any, rel: Any, abs_time: Any, signal: Any) -> None:
            t_rel = rel.to_sec()
            k = min(int(t_rel * 1000.0 + 0.5), n - 1)
            rec.add(state.time.to_sec(), t_rel, Q[k], state.q_d, state.q, state.dq)

        motion.register_callback(callback)
        return self._run(motion, rec, fr.JointStopMotion, fr.JointStopMotion, ref.duration, Q[-1],
                         settle_tol, settle_vel,
                         settle_timeout, in_motion_settle=False)

    # -- hand -----------------------------------------------------------------------------------
    def hand_call(self, action: GripperAction, timeout: float) -> HandCall:
        """Run one hand call and wait (interruptibly) for its answer."""
        g = self.gripper
        if g is None:
            return HandCall(False, float("nan"), False, 0.0, "no Franka Hand connected")
        t0 = time.monotonic()
        try:
            if action.kind == "grasp":
                future = g.grasp_async(action.width, action.speed, action.force,
                                       action.epsilon_inner, action.epsilon_outer)
            else:
                future = g.move_async(action.width, action.speed)
            while not future.wait(0.02):
                _raise_if_ctrl_c()
                if time.monotonic() - t0 > timeout:
                    g.stop()
                    return HandCall(False, float(g.width), bool(g.is_grasped), time.monotonic() - t0,
                                    f"no answer within {timeout:.1f} s (hand stopped)")
            ok = bool(future.get())
            _raise_if_ctrl_c()
        except KeyboardInterrupt:
            CTRL_C.clear()
            try:
                g.stop()
            except Exception as exc:  # pragma: no cover
                logger.warning("stopping the hand failed: %s", _one_line(exc))
            return HandCall(False, float(g.width), bool(g.is_grasped), time.monotonic() - t0,
                            "interrupted (hand stopped)", interrupted=True)
        except Exception as exc:  # franky raises CommandException when the hand reports a failure
            ok, failure = False, _one_line(exc)
        else:
            failure = ""
        width = float(g.width)
        message = ""
        if not ok:
            if action.kind == "grasp":
                message = (f"the fingers stopped at {1e3 * width:.1f} mm, outside "
                           f"{1e3 * (action.width - action.epsilon_inner):.1f}.."
                           f"{1e3 * (action.width + action.epsilon_outer):.1f} mm")
            else:
                message = f"move to {1e3 * action.width:.1f} mm failed (at {1e3 * width:.1f} mm)"
            if failure:
                message += f" ({failure})"
        return HandCall(ok, width, bool(g.is_grasped), time.monotonic() - t0, message)
