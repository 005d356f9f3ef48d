"""Fast arm motion (`--motion fast`): time-optimal, jerk-limited joint moves from Ruckig, and
SPEC 5.3's large move with its stages overlapped where the swept path stays clear.

SPEC 5.3 retracts the extension before the shoulder swings and extends it last, so that the
gripper never sweeps sideways through the canopy. The fast move keeps that intent, not the
strict sequence: the next stage may begin before the last has ended when the tool and the
boom's tip stay inside a conservative corridor (`Corridor`: near the path the staged move
sweeps, or no farther out than its retracted transfer). Where no overlap stays inside, the
stages run one after another, each still a Ruckig profile.

What is planned is what the arm does: it streams setpoints at 50 Hz and each controller
follows them on its own trapezoid (robot/actuator_profile.py), which would trail the path by
v^2 / 2a; so every move streams setpoints led for that law, and the corridor judges the
execution the law predicts from them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from ruckig import InputParameter, Result, Ruckig, RuckigError
from ruckig import Trajectory as RuckigTrajectory

from ..errors import InputError
from ..robot.actuator_profile import leading_setpoints, predicted_execution
from .motion import EXTENSION, SAMPLE_HZ, Trajectory, check_move, transfer_extension

TRANSFER = (0, 1, 3, 4, 5)  # shoulder and wrist together, the extension held retracted
OVERLAPS = (1.0, 0.75, 0.5, 0.25)  # share of a stage the next may overlap, tried in turn
CLEARANCE_M = 0.03  # how far the blended tool may stray from the staged move's swept path
CHECK_EVERY = 2  # samples: the corridor is checked at 25 Hz (under 16 mm of tool travel)
SWEPT_EVERY = 5  # stream periods: the staged path as a 10 Hz polyline (its chords sag well under 1 mm)
BOOM_TIP_FRAME, TOOL_FRAME = 3, 6  # Robot.frame_origins indices: after the extension, the tool


@dataclass(frozen=True)
class Limits:
    """Per joint: speed, acceleration and jerk limits (rad or m, per s, s^2, s^3)."""

    v: np.ndarray
    a: np.ndarray
    j: np.ndarray

    @classmethod
    def of(cls, model) -> Limits:
        acts = model.actuators
        return cls(*(np.array([getattr(a, k) for a in acts]) for k in ("max_speed", "max_accel", "max_jerk")))


class JointProfile:
    """One rest-to-rest Ruckig move of some joints, synchronised (they start and end
    together), time-optimal for the slowest; sampled by evaluating its constant-jerk phases."""

    def __init__(self, q_from: np.ndarray, q_to: np.ndarray, joints: tuple[int, ...], limits: Limits):
        self.q_from = np.asarray(q_from, float)
        self.q_to = self.q_from.copy()
        self.joints = [j for j in joints if abs(q_to[j] - q_from[j]) > 1e-9]
        self.q_to[self.joints] = np.asarray(q_to, float)[self.joints]
        self.duration = 0.0
        if not self.joints:
            return
        n = len(self.joints)
        inp = InputParameter(n)
        inp.current_position = list(self.q_from[self.joints])
        inp.target_position = list(self.q_to[self.joints])
        inp.max_velocity = list(limits.v[self.joints])
        inp.max_acceleration = list(limits.a[self.joints])
        inp.max_jerk = list(limits.j[self.joints])
        traj = RuckigTrajectory(n)
        try:
            result = Ruckig(n).calculate(inp, traj)
        except RuckigError as exc:  # an input it refuses outright (not finite)
            raise InputError(f"no trajectory for this move (Ruckig: {str(exc).strip().splitlines()[0]})") from None
        if result not in (Result.Working, Result.Finished):
            raise InputError(f"no trajectory for this move (Ruckig: {result.name})")
        self.duration = traj.duration
        # Each joint's seven phases: durations, and the state at each phase's start.
        profiles = traj.profiles[0]
        self._knots = np.array([np.concatenate(([0.0], np.cumsum(p.t))) for p in profiles])  # (n, 8)
        self._p, self._v, self._a = (np.array([getattr(p, k) for p in profiles]) for k in ("p", "v", "a"))
        self._j = np.array([p.j for p in profiles])

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(len(t), 6) joint positions and velocities at times t from this profile's start
        (at rest before and after)."""
        t = np.asarray(t, float)
        pos = np.broadcast_to(self.q_from, (len(t), 6)).copy()
        vel = np.zeros((len(t), 6))
        if not self.joints:
            return pos, vel
        tc = np.minimum(np.maximum(t, 0.0), self.duration)
        # each joint's phase at each time: how many phase ends (of its first six) lie behind it
        k = (self._knots[:, None, 1:7] <= tc[None, :, None]).sum(axis=2)  # (joints, times)
        rows = np.arange(len(self.joints))[:, None]
        dt = tc[None] - self._knots[rows, k]
        a, j = self._a[rows, k], self._j[rows, k]
        pos[:, self.joints] = (self._p[rows, k] + dt * (self._v[rows, k] + dt * (a / 2 + dt * j / 6))).T
        vel[:, self.joints] = (self._v[rows, k] + dt * (a + dt * j / 2)).T
        done = t >= self.duration
        pos[done], vel[done] = self.q_to, 0.0
        return pos, vel

    def positions(self, t: np.ndarray) -> np.ndarray:
        return self.evaluate(t)[0]


def jerk_limited(q_from, q_to, limits: Limits, lower, upper) -> Trajectory:
    """A short move (approach to harvest pose and back) as one synchronised Ruckig profile."""
    profile = JointProfile(q_from, q_to, tuple(range(6)), limits)
    return _sampled(profile, limits, lower, upper)


@dataclass(frozen=True)
class StagedProfiles:
    """A large move's three stages (retract, transfer, extend), each a profile of its own
    joints, started at the given times."""

    stages: tuple[JointProfile, JointProfile, JointProfile]
    starts: tuple[float, float, float]

    def overlapped(self, overlap: float) -> StagedProfiles:
        """Each stage begun when `overlap` of the one before remains (0: in turn)."""
        retract, transfer, extend = self.stages
        t_transfer = (1.0 - overlap) * retract.duration
        t_extend = t_transfer + (1.0 - overlap) * transfer.duration
        if retract.joints and extend.joints:  # the extension goes in and out again: one after the other
            t_extend = max(t_extend, retract.duration)
        return StagedProfiles(self.stages, (0.0, t_transfer, t_extend))

    @property
    def duration(self) -> float:
        return max(s + p.duration for s, p in zip(self.starts, self.stages))

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        # The shoulder and wrist move in the transfer only; the extension in the retract, the
        # extend, or both (a swing retracted deeper than either end), the extend's travel
        # added to where the retract leaves it.
        retract, transfer, extend = self.stages
        pos, vel = retract.evaluate(t - self.starts[0])
        p, v = transfer.evaluate(t - self.starts[1])
        pos[:, TRANSFER], vel[:, TRANSFER] = p[:, TRANSFER], v[:, TRANSFER]
        if extend.joints:
            p, v = extend.evaluate(t - self.starts[2])
            pos[:, 2] += p[:, 2] - extend.q_from[2]
            vel[:, 2] += v[:, 2]
        return pos, vel

    def positions(self, t: np.ndarray) -> np.ndarray:
        return self.evaluate(t)[0]


def staged_profiles(q_from, q_to, limits: Limits, retract: float | None = None) -> StagedProfiles:
    """The three stages one after another (SPEC 5.3's order); `overlapped` blends them."""
    q_from, q_to = np.asarray(q_from, float), np.asarray(q_to, float)
    retracted = q_from.copy()
    retracted[2] = transfer_extension(q_from, q_to, retract)
    moved = q_to.copy()
    moved[2] = retracted[2]
    retract = JointProfile(q_from, retracted, EXTENSION, limits)
    transfer = JointProfile(retracted, moved, TRANSFER, limits)
    extend = JointProfile(moved, q_to, EXTENSION, limits)
    return StagedProfiles((retract, transfer, extend), (0.0, retract.duration, retract.duration + transfer.duration))


def _sampled(move, limits: Limits, lower, upper) -> Trajectory:
    """The move at the stream's rate, with the setpoints that make the controllers execute it."""
    n = max(2, int(np.ceil(move.duration * SAMPLE_HZ)) + 1)
    t = np.linspace(0.0, move.duration, n)
    pos, vel = move.evaluate(t)
    return Trajectory(t, pos, leading_setpoints(pos, vel, limits.a, lower, upper))


class Corridor:
    """Where a blended large move may take the tool and the boom's tip: within CLEARANCE_M of
    the path the staged move sweeps, or no farther from the azimuth axis than the staged move's
    transfer takes them (the retracted arm swinging). Space the staged move sweeps is space
    SPEC 5.3 already accepts; this keeps the blend inside it."""

    def __init__(self, robot, staged: StagedProfiles):
        self.robot = robot
        n = max(2, int(np.ceil(staged.duration * SAMPLE_HZ / SWEPT_EVERY)) + 1)
        # the transfer's ends too: a transfer shorter than the sampling (the wrist turned a
        # little between a retraction and its extension) would otherwise hold no sample
        ends = staged.starts[1] + np.array([0.0, staged.stages[1].duration])
        times = np.union1d(np.linspace(0.0, staged.duration, n), ends)
        self.swept = self._points(staged.positions(times))  # (2, N, 3): boom tip, tool
        transfer = (times >= ends[0]) & (times <= ends[1])
        self.radius = np.linalg.norm(self.swept[:, transfer, :2], axis=2).max(axis=1) + 1e-6

    def _points(self, path: np.ndarray) -> np.ndarray:
        origins = self.robot.frame_origins(path)
        return np.stack([origins[:, BOOM_TIP_FRAME], origins[:, TOOL_FRAME]])

    def admits(self, path: np.ndarray) -> bool:
        points = self._points(path[::CHECK_EVERY])
        for k in range(2):
            p = points[k]
            outside = np.linalg.norm(p[:, :2], axis=1) > self.radius[k]
            if outside.any() and _distance_to_polyline(p[outside], self.swept[k]).max() > CLEARANCE_M:
                return False
        return True


def _executed(traj: Trajectory, limits: Limits, lower, upper) -> np.ndarray:
    return predicted_execution(traj.times, traj.streamed, limits.v, limits.a, lower, upper)[1]


def _distance_to_polyline(points: np.ndarray, line: np.ndarray) -> np.ndarray:
    """Each point's distance to the nearest segment of a polyline (M, 3), (N, 3) -> (M,)."""
    if len(line) == 1:
        return np.linalg.norm(points - line[0], axis=1)
    a, b = line[:-1], line[1:]
    ab = b - a
    ap = points[:, None, :] - a[None]
    s = np.clip((ap * ab).sum(axis=2) / np.maximum((ab * ab).sum(axis=1), 1e-18), 0.0, 1.0)
    nearest = a[None] + s[..., None] * ab[None]
    return np.linalg.norm(points[:, None, :] - nearest, axis=2).min(axis=1)


@dataclass(frozen=True)
class FastMove:
    trajectory: Trajectory  # sampled at 50 Hz, as the arm streams it
    profiles: StagedProfiles  # the continuous move it samples
    overlap: float  # the share of each stage the next overlapped (0: the stages in turn)


def fast_move(robot, q_from, q_to, limits: Limits, retract: float | None = None, blend: bool = True) -> FastMove:
    """SPEC 5.3's large move with its stages blended as far as the corridor allows (with
    `blend`; else in turn); the extension at `retract` (or the nearer end's) while the
    shoulder swings."""
    staged, in_turn = _in_turn(robot, q_from, q_to, limits, retract)
    if not blend or _one_stage(staged):
        return in_turn
    lower, upper = robot.limits
    corridor = Corridor(robot, staged)
    for move in _blends(staged, limits, lower, upper):
        if corridor.admits(_executed(move.trajectory, limits, lower, upper)):
            return move
    return in_turn


def fast_moves(robot, q_from, q_to, limits: Limits, retract: float | None = None) -> list[FastMove]:
    """The large move at every overlap of OVERLAPS, the most first, and last with its stages
    in turn (a move of one stage, having nothing to blend, once), none judged: `fast_move`
    keeps the first its corridor admits, a planner with a map of the canopy judges them there."""
    staged, in_turn = _in_turn(robot, q_from, q_to, limits, retract)
    if _one_stage(staged):
        return [in_turn]
    return [*_blends(staged, limits, *robot.limits), in_turn]


def _in_turn(robot, q_from, q_to, limits: Limits, retract: float | None) -> tuple[StagedProfiles, FastMove]:
    lower, upper = robot.limits
    q_from, q_to = check_move(q_from, q_to, lower, upper)
    staged = staged_profiles(q_from, q_to, limits, retract)
    return staged, FastMove(_sampled(staged, limits, lower, upper), staged, 0.0)


def _one_stage(staged: StagedProfiles) -> bool:
    return sum(p.duration > 0 for p in staged.stages) < 2


def _blends(staged: StagedProfiles, limits: Limits, lower, upper):
    for overlap in OVERLAPS:
        blended = staged.overlapped(overlap)
        yield FastMove(_sampled(blended, limits, lower, upper), blended, overlap)
