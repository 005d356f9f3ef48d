"""The Arm port on the robot's two controllers: the azimuth and elevation through the stepper
firmware, the extension and the wrist on the Dynamixel bus. A trajectory is streamed to both
at 50 Hz from a thread, each sample a position goal the controllers' own profiles follow."""

from __future__ import annotations

import threading
import time

import numpy as np

from ...errors import DeviceError
from ..ports import STREAM_HZ, JointState
from .dynamixel_arm import DynamixelJoints
from .stepper_link import StepperJoints

ARRIVED = 2e-3  # rad or m: a joint this close to its goal has arrived


class HardwareArm:
    def __init__(self, names: list[str], steppers: StepperJoints, dynamixels: DynamixelJoints, clock):
        self.names, self.steppers, self.dynamixels, self.clock = names, steppers, dynamixels, clock
        covered = set(steppers.axes) | set(dynamixels.names)
        if covered != set(names):
            raise DeviceError(f"the arm's joints {sorted(set(names) - covered)} have no controller")
        self.io_lock = threading.Lock()  # one exchange with the controllers at a time
        self._thread: threading.Thread | None = None
        self._cancel = threading.Event()
        self.fault: DeviceError | None = None  # what the stream met, raised as it was (a ServoAlert stays one)
        self._last_sent: np.ndarray | None = None

    def _send(self, q: np.ndarray) -> None:
        targets = dict(zip(self.names, q))
        self._last_sent = np.asarray(q, float).copy()
        with self.io_lock:
            self.steppers.command({n: targets[n] for n in self.steppers.axes})
            self.dynamixels.command({n: targets[n] for n in self.dynamixels.names})

    def state(self) -> JointState:
        """The joints as the controllers report them; a fault the stream met (the controllers
        already stopped) is raised here, in the caller's thread, so no move mistakes it for a
        blocked one."""
        if self.fault is not None:
            fault, self.fault = self.fault, None
            raise fault
        with self.io_lock:
            sp, sv, steppers_moving = self.steppers.state()
            dp, dv, dl = self.dynamixels.state()
        pos, vel = {**sp, **dp}, {**sv, **dv}
        q = np.array([pos[n] for n in self.names])
        qd = np.array([vel[n] for n in self.names])
        effort = np.array([dl.get(n, np.nan) for n in self.names])  # the stepper firmware reports no load
        streaming = self._thread is not None and self._thread.is_alive()
        # Still on its way while the last goal sent is not reached: a slow joint near its goal
        # reports almost no speed.
        en_route = self._last_sent is not None and bool(np.any(np.abs(q - self._last_sent) > ARRIVED))
        moving = streaming or en_route or steppers_moving or bool(np.any(np.abs(qd) > 1e-3))
        return JointState(self.clock.now(), q, qd, moving, (), effort)

    def command(self, q_target: np.ndarray) -> None:
        self._stop_stream()
        self._send(np.asarray(q_target, float))

    def follow(self, times, path) -> None:
        times, path = np.asarray(times, float), np.asarray(path, float)
        self._stop_stream()
        self._cancel.clear()
        t0 = time.monotonic()

        def stream():
            # Each goal is the path's sample for the time it is sent at: when the controllers'
            # answers come slowly, late samples are skipped rather than played late, so the
            # move still ends on time.
            try:
                while not self._cancel.is_set():
                    t = time.monotonic() - t0
                    if t >= times[-1]:
                        break
                    self._send(np.array([np.interp(t, times, path[:, k]) for k in range(path.shape[1])]))
                    tick = (np.floor(t * STREAM_HZ) + 1) / STREAM_HZ
                    delay = t0 + tick - time.monotonic()
                    if delay > 0:
                        time.sleep(delay)
                if not self._cancel.is_set():
                    self._send(path[-1])
            except DeviceError as exc:  # the controllers already made themselves safe
                self.fault = exc

        self._thread = threading.Thread(target=stream, daemon=True)
        self._thread.start()

    def _stop_stream(self) -> None:
        if self._thread is not None:
            self._cancel.set()
            self._thread.join(timeout=1.0)
            self._thread = None

    def stop(self) -> None:
        """Stop where the joints are (both controllers decelerate); a controller that fails
        does not keep the other from stopping, and its error is raised after."""
        self._stop_stream()
        errors = []
        with self.io_lock:
            for stop in (self.steppers.stop, self.dynamixels.hold):
                try:
                    stop()
                except DeviceError as exc:
                    errors.append(exc)
        if errors:
            raise errors[0]
