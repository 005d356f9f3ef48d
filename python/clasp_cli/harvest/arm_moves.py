"""Moving the arm through the Arm port as the harvest does (SPEC 5.3's staged moves and the
short straight ones), and waiting until it is there. `motion` chooses how a move is planned:
"staged", SPEC 5.3 literally (each stage a trapezoid, one after another), or "fast"
(planning.fast_motion: jerk-limited Ruckig profiles, the stages blended where the corridor
allows). With a `transit` clearance over the canopy map (the collision-aware planner), a
large move is chosen among the extensions its shoulder may swing at: the one whose path sweeps
the least of the map, the quickest among near-equals. A move run with `watch` is stopped where
a joint's drive reports a load past the robot file's contact limit for it (the arm met
something), and `contact` says which and how hard."""

from __future__ import annotations

from typing import Callable

import numpy as np

from ..errors import InputError
from ..planning.clearance import TransitClearance
from ..planning.fast_motion import Limits, fast_move, fast_moves, jerk_limited
from ..planning.motion import Trajectory, concatenate, staged_move, straight_move
from ..robot import Robot

MOTIONS = ("fast", "staged")

# How long after its plan's end a move waits before the arm is used (a look, a grip). A
# staged move's trapezoids end in a step of acceleration that sets the boom swinging; a fast
# move's jerk-limited profile ends with none, so the next look begins once the arm reports it
# has stopped (perception overlapping the settle: docs/motion.md has the accuracy, measured).
SETTLE_S = {"staged": 0.3, "fast": 0.0}
TRANSIT_RETRACTIONS = 4  # extensions a transit's swing is tried at: from the nearer end's to fully retracted
TRANSIT_TIE = 1.0  # occupied voxels' worth (planning/clearance.py) within which the quicker transit is taken
LATE_FACTOR, LATE_S = 1.5, 2.0  # how long after its plan a move may still arrive
ARRIVAL_TOL_RAD, ARRIVAL_TOL_M = 0.01, 0.002  # joint error at which a move counts as arrived
READ_S = 0.02  # how often a move reads the joints (its loads when watched, its arrival): each sample the stream sends


def swing_extensions(q_from, q_to, fully_in: float) -> np.ndarray:
    """The extensions a transit's swing is tried at: TRANSIT_RETRACTIONS from the nearer end's
    (SPEC 5.3's) to fully retracted."""
    nearer = min(q_from[2], q_to[2])
    return np.unique(np.linspace(max(nearer, fully_in), fully_in, TRANSIT_RETRACTIONS))[::-1]


MoveObserver = Callable[[float, Trajectory, float, np.ndarray], None]


class ArmMover:
    """`on_move(t0, traj, t_end, q_end)`: told of every trajectory when it has ended, with the
    joint state the mover read then (the viewers' recording: planned and executed)."""

    def __init__(
        self, robot: Robot, motion: str = "staged", on_move: MoveObserver = lambda t0, traj, t_end, q_end: None
    ):
        if motion not in MOTIONS:
            raise InputError(f"motion must be one of {', '.join(MOTIONS)}, not {motion!r}")
        self.robot, self.motion, self.on_move = robot, motion, on_move
        self.lo, self.hi = robot.limits
        self.limits = Limits.of(robot.model)
        self.transit: TransitClearance | None = None
        self.arrival_tol = np.array(
            [ARRIVAL_TOL_M if j.type == "prismatic" else ARRIVAL_TOL_RAD for j in robot.model.joints]
        )
        self.contact_limit = np.array([a.contact_effort for a in robot.model.actuators])
        self.contact: str | None = None  # the last watched move's stop on a contact: joint and load

    def follow(self, dev, traj: Trajectory, watch: bool = False) -> bool:
        """Run a trajectory to its end; True when the arm arrived at its last sample. With
        `watch`, stopped where it meets something (`contact`); the controllers' trailing is
        waited for as after any move."""
        dev.arm.follow(traj.times, traj.streamed)
        start = dev.clock.now()
        self.contact = None
        if watch:
            self._watch(dev, start + traj.duration)
        # a move stopped on a contact settles from where it stopped, not from its plan's end
        dev.clock.sleep_until((dev.clock.now() if self.contact else start + traj.duration) + SETTLE_S[self.motion])
        # Real controllers may trail their plan: wait on until the arm has stopped (a joint
        # still creeping in must not be left to itself while the host looks away), or clearly
        # is not going to.
        give_up = start + LATE_FACTOR * traj.duration + LATE_S
        s = dev.arm.state()
        while s.moving and dev.clock.now() < give_up:
            dev.clock.sleep_until(dev.clock.now() + READ_S)
            s = dev.arm.state()
        if s.moving:
            # Too late: halt it here rather than leave it moving while the host renders or
            # plans (the stepper firmware's watchdog would stop it mid-way, as a fault).
            dev.arm.stop()
            s = dev.arm.state()
        self.on_move(start, traj, dev.clock.now(), s.q)
        return bool(np.all(np.abs(s.q - traj.path[-1]) < self.arrival_tol))

    def _watch(self, dev, end: float) -> None:
        """Read the joints' loads until `end`; halt the arm at the first past its limit."""
        while dev.clock.now() < end:
            dev.clock.sleep_until(min(end, dev.clock.now() + READ_S))
            effort = dev.arm.state().effort
            if effort is None:
                return  # a port that reads no loads: nothing to watch
            over = np.abs(np.nan_to_num(effort)) > self.contact_limit
            if over.any():
                dev.arm.stop()
                k = int(np.argmax(np.where(over, np.abs(effort) / self.contact_limit, 0.0)))
                joint = self.robot.model.joints[k]
                self.contact = f"{joint.name} {abs(effort[k]):.1f} {'N' if joint.type == 'prismatic' else 'N m'}"
                return

    def here(self, dev) -> np.ndarray:
        return dev.arm.state().q.clip(self.lo, self.hi)

    def plan_large(self, q_from, q_to, retract: float | None = None, blend: bool = True) -> Trajectory:
        if self.motion == "fast":
            return fast_move(self.robot, q_from, q_to, self.limits, retract, blend).trajectory
        return staged_move(q_from, q_to, self.limits.v, self.limits.a, self.lo, self.hi, retract)

    def plan_transit(self, q_from, q_to) -> Trajectory:
        """The large move to run: against the map where there is one (`transit`), chosen
        among the extensions the shoulder may swing at and, with fast motion, every overlap
        of the stages and the stages in turn, judged on the map alone (a blend extends while
        the shoulder still swings: sideways; the corridor, which judges a blend where there is
        no map, is the map's stand-in)."""
        if self.transit is None:
            return self.plan_large(q_from, q_to)
        retractions = swing_extensions(q_from, q_to, self.lo[2])
        if self.motion == "fast":
            moves = [m.trajectory for r in retractions for m in fast_moves(self.robot, q_from, q_to, self.limits, r)]
        else:
            moves = [self.plan_large(q_from, q_to, r) for r in retractions]
        costs = [self.transit.cost(m.path) for m in moves]
        near_best = [m for m, c in zip(moves, costs) if c <= min(costs) + TRANSIT_TIE]
        return min(near_best, key=lambda m: m.duration)

    def withdrawn(self, dev, q_to) -> bool:
        """A large move with the extension fully retracted for the swing and the stages in
        turn: SPEC 5.3's move at its most cautious, out of the bush before the shoulder turns."""
        return self.follow(dev, self.plan_large(self.here(dev), q_to, self.lo[2], blend=False))

    def plan_short(self, q_from, q_to) -> Trajectory:
        if self.motion == "fast":
            return jerk_limited(q_from, q_to, self.limits, self.lo, self.hi)
        return straight_move(q_from, q_to, self.limits.v, self.limits.a)

    def staged(self, dev, q_to) -> bool:
        """A large move (SPEC 5.3's stages)."""
        return self.follow(dev, self.plan_transit(self.here(dev), q_to))

    def straight(self, dev, q_to) -> bool:
        """A short move, all joints at once."""
        return self.follow(dev, self.plan_short(self.here(dev), q_to))

    def through(self, dev, moves: list[tuple[str, np.ndarray]], watch: bool = False) -> bool:
        """Moves in turn, each ("large" | "short", goal): with fast motion sent as one
        trajectory, as nothing is done between them (an approach pose passed on the way in).
        Watched, the first contact ends them all."""
        plans = {"large": self.plan_transit, "short": self.plan_short}
        if self.motion == "staged":
            return all(self.follow(dev, plans[kind](self.here(dev), q), watch) for kind, q in moves)
        parts, q_from = [], self.here(dev)
        for kind, q in moves:
            q = np.asarray(q, float)
            parts.append(plans[kind](q_from, q))
            q_from = q
        return self.follow(dev, concatenate(parts), watch)
