"""Arm motion (SPEC 5.3): large moves in stages, each a synchronised joint-space trapezoid.

Stages of a large move: retract the extension; azimuth and elevation together (trapezoidal
profiles limit structural oscillation); the wrist; the extension last, for a nearly straight
approach. Every sample lies inside the joint limits because every stage interpolates between
configurations that do, joint by joint.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError

SAMPLE_HZ = 50.0
EXTENSION, SHOULDER, WRIST = (2,), (0, 1), (3, 4, 5)


@dataclass(frozen=True)
class Trajectory:
    times: np.ndarray  # (N,) s from the start
    path: np.ndarray  # (N, 6): where the arm is to be
    # (N, 6): what to stream for it, where that differs from the path (the fast planner leads
    # the controllers' own profiles so that they execute the path: robot/actuator_profile.py)
    setpoints: np.ndarray | None = None

    @property
    def streamed(self) -> np.ndarray:
        return self.path if self.setpoints is None else self.setpoints

    @property
    def duration(self) -> float:
        return float(self.times[-1]) if len(self.times) else 0.0


def trapezoid_time(distance: float, v_max: float, a_max: float) -> float:
    """Duration of a rest-to-rest trapezoidal (or triangular) profile over `distance`."""
    d = abs(distance)
    if d < 1e-12:
        return 0.0
    if d <= v_max**2 / a_max:  # never reaches v_max: triangular
        return 2.0 * np.sqrt(d / a_max)
    return d / v_max + v_max / a_max


def trapezoid_fraction(t: np.ndarray, duration: float, shape: float) -> np.ndarray:
    """Progress s(t) in [0, 1] of a symmetric trapezoid whose acceleration phases take
    `shape` (<= 0.5) of the duration each."""
    t = np.clip(np.asarray(t, float) / duration, 0.0, 1.0)
    ta = max(min(shape, 0.5), 1e-9)
    peak = 1.0 / (1.0 - ta)  # normalised top speed
    acc = peak / ta
    s = np.where(
        t < ta,
        0.5 * acc * t**2,
        np.where(t <= 1 - ta, 0.5 * acc * ta**2 + peak * (t - ta), 1.0 - 0.5 * acc * (1.0 - t) ** 2),
    )
    return np.clip(s, 0.0, 1.0)


def segment(q_from: np.ndarray, q_to: np.ndarray, v_max: np.ndarray, a_max: np.ndarray) -> Trajectory:
    """All moving joints on one trapezoid, timed by the slowest joint (they start and stop
    together, so the path is a straight line in joint space)."""
    delta = np.asarray(q_to, float) - np.asarray(q_from, float)
    times = [trapezoid_time(d, v, a) for d, v, a in zip(delta, v_max, a_max)]
    k = int(np.argmax(times))
    duration = times[k]
    if duration <= 0:
        return Trajectory(np.zeros(1), np.asarray(q_from, float)[None])
    # the slowest joint's acceleration share sets the common shape
    d, v, a = abs(delta[k]), v_max[k], a_max[k]
    shape = 0.5 if d <= v**2 / a else (v / a) / duration
    n = max(2, int(np.ceil(duration * SAMPLE_HZ)) + 1)
    t = np.linspace(0.0, duration, n)
    s = trapezoid_fraction(t, duration, shape)
    return Trajectory(t, np.asarray(q_from, float) + np.outer(s, delta))


def concatenate(parts: list[Trajectory]) -> Trajectory:
    """Rest-to-rest parts one after another (each starts where the last ended)."""
    times, path, streamed, t0 = [], [], [], 0.0
    for p in parts:
        if p.duration <= 0 and path:
            continue
        skip = 1 if path else 0  # the joint sample is shared with the previous part
        times.append(p.times[skip:] + t0)
        path.append(p.path[skip:])
        streamed.append(p.streamed[skip:])
        t0 += p.duration
    leads = any(p.setpoints is not None for p in parts)
    return Trajectory(np.concatenate(times), np.vstack(path), np.vstack(streamed) if leads else None)


def check_move(q_from, q_to, lower, upper) -> tuple[np.ndarray, np.ndarray]:
    """A large move's ends as arrays, refused when not 6 finite values inside the limits."""
    q_from, q_to = np.asarray(q_from, float), np.asarray(q_to, float)
    lower, upper = np.asarray(lower, float), np.asarray(upper, float)
    for name, q in (("start", q_from), ("goal", q_to)):
        if q.shape != (6,) or not np.all(np.isfinite(q)):
            raise InputError(f"the {name} of a move needs 6 finite joint values")
        if np.any(q < lower - 1e-9) or np.any(q > upper + 1e-9):
            raise InputError(f"the {name} of a move lies outside the joint limits")
    return q_from, q_to


def transfer_extension(q_from, q_to, retract: float | None) -> float:
    """Where the extension stays while the shoulder swings: retracted to `retract`, and at
    least as far as the nearer of the two ends (SPEC 5.3)."""
    nearer = min(q_from[2], q_to[2])
    return nearer if retract is None else min(nearer, retract)


def staged_move(q_from, q_to, v_max, a_max, lower, upper, retract: float | None = None) -> Trajectory:
    """SPEC 5.3's large move from q_from to q_to, the extension at `retract` (or the nearer
    end's) while the shoulder swings."""
    q_from, q_to = check_move(q_from, q_to, lower, upper)
    waypoints = [q_from]
    q = q_from.copy()
    held = transfer_extension(q_from, q_to, retract)
    for joints, value in ((EXTENSION, held), (SHOULDER, None), (WRIST, None), (EXTENSION, None)):
        q = q.copy()
        for j in joints:
            q[j] = value if value is not None else q_to[j]
        waypoints.append(q)
    v_max, a_max = np.asarray(v_max, float), np.asarray(a_max, float)
    return concatenate([segment(a, b, v_max, a_max) for a, b in zip(waypoints, waypoints[1:])])


def straight_move(q_from, q_to, v_max, a_max) -> Trajectory:
    """A short move (approach to harvest pose and back) as one joint-space segment."""
    return segment(q_from, q_to, np.asarray(v_max, float), np.asarray(a_max, float))
