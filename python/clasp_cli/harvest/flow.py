"""The harvest (SPEC 5) as one handler per phase of control/harvest.py's machine: each does its
phase's work through the ports of whichever backend is given and returns an Outcome with its
cause; the machine's table says which phase comes next. What is not the robot's work —
scoring against the simulator's truth, the session records, the live display — listens to
the flow (harvest.listeners) and never decides anything. `clasp perceive` runs the same
handlers up to the grasp plan (control.harvest.PERCEPTION_TABLE)."""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np

from ..control.gripper import GripperCommand, GripperController, State
from ..control.harvest import TABLE, HarvestMachine, Outcome, Phase, Step
from ..devices.ports import GripperState, StopDevices, Stops
from ..errors import ClaspError, ServoAlert
from ..perception.canopy_map import CanopyMap, open3d, row_box
from ..perception.detections import CameraDetectors
from ..planning.clearance import PLANNERS, ArmBody, OwnCluster, SweptClearance, TransitClearance
from ..planning.cluster_order import order_time, travel_order
from ..planning.grasp import GraspPlan, plan_grasp_or_hanging, recentring_shift
from ..planning.motion import Trajectory
from ..planning.reach import reach_map
from ..planning.scan import plan_scans
from ..robot import Robot
from ..site import Site
from .arm_moves import MOTIONS, ArmMover
from .coverage import StopCoverage
from .grip import grip_params
from .gripper_cycle import GripCycle
from .scanning import (
    MATCH_REGION_M,
    SIDE_LOOK_YAW_DEG,
    GlobalScan,
    LocalLook,
    clear_scan_pose,
    global_scan,
    local_look,
    mature_in_view,
    side_looks,
    sight_offset_deg,
    wrist_search,
)
from .summary import is_presented

APPROACH_STANDOFF_M = 0.08  # approach pose this far back along z_T from the harvest pose
LOOK_MOVE_MAX_OCCUPIED = 2  # occupied map voxels the move to a side look may newly sweep (aware planner)
# TCP farther than this from a planned pose (the harvest pose, a scan pose) once the arm has
# stopped: it was held short. Within it the arm is there, although a cane leaning on it can
# hold a stepper joint a few millimetres past the mover's per-joint arrival tolerance.
POSE_TOL_M = 0.01
GRIPPER_LIMIT_S = 90.0
MAX_RECENTRES = 2  # x_T shifts after a grip that only one finger found the cluster in
MAX_SERVO_REBOOTS = 3  # a session's gripper servos rebooted after a hardware error; one more is a fault
POSITION_WINDOW = 25  # the finger positions of the last half second of a cycle
OWN_MARGIN_M = 0.02  # beyond the cluster's estimated half extents: what the approach is meant to meet
MAX_APPROACH_REPLANS = 1  # approaches tried anew after one was blocked (the aware planner)


@dataclass
class ClusterOutcome:
    """A served cluster's record (one row of session.db's clusters). The flow writes what it
    did; a scorer writes the truth's fields (truth_cluster, errors, berry counts)."""

    stop: int
    k: int
    candidate: list
    truth_cluster: int | None
    outcome: str = "skipped"  # grasped | failed | skipped
    reason: str = ""
    centroid_err_mm: float | None = None
    axis_err_deg: float | None = None
    length_mm: float | None = None
    width_mm: float | None = None
    beta_deg: float | None = None
    gamma_deg: float | None = None
    mature_total: int = 0
    mature_harvested: int = 0
    immature_total: int = 0
    immature_detached: int = 0
    t_start: float = 0.0
    t_end: float = 0.0
    perception_s: float = 0.0
    motion_s: float = 0.0  # every arm move for this cluster, the transit to its scan pose included
    gripping_s: float = 0.0
    transit_s: float = 0.0  # the move to its scan pose, from the last cluster's pose or the start
    # the simulator's, since the last cluster ended (TruthScorer): collision events on the arm,
    # the strongest contact, and berries the arm or the gripper knocked off outside the grasp
    arm_contacts: int = 0
    max_arm_contact_n: float = 0.0
    collateral_mature: int = 0
    collateral_immature: int = 0
    approach_replans: int = 0  # blocked approaches that the aware planner planned anew

    def row(self) -> dict:
        return dict(vars(self))


@dataclass
class Grip:
    """One gripper cycle on the served cluster, from closing until the fingers are open again."""

    ctl: GripperController
    cycle: GripCycle
    t0: float
    positions: deque = field(default_factory=lambda: deque(maxlen=POSITION_WINDOW))
    contact: bool = False


@dataclass
class ClusterWork:
    """What the handlers found and did for one served cluster."""

    stop: int
    k: int
    region: np.ndarray
    q_scan: np.ndarray
    out: ClusterOutcome
    scan_offset_deg: tuple = (0.0, 0.0)  # (pitch, yaw) of the scan pose taken from the scan approach
    t_perception: float = 0.0  # when the local look began
    motion_at_look: float = 0.0  # the cluster's motion_s then: moves between looks are motion
    look: LocalLook | None = None
    shape: object | None = None  # perception.geometry.ClusterShape
    views: int = 0
    plan: GraspPlan | None = None
    refused: str | None = None  # the estimated axis, where the plan took the hanging one instead
    attempt: int = 0
    shift_m: float | None = None  # the x_T shift the next re-centring moves by
    previous_shift_m: float | None = None
    grip: Grip | None = None
    mapped: tuple = (None, 0)  # (a look, how many of its frames are in the stop's canopy map)
    tried_approaches: frozenset = frozenset()  # GraspPlan.approach of each blocked approach


@dataclass
class StopWork:
    stop: int
    t_start: float
    scan: GlobalScan | None = None
    regions: list = field(default_factory=list)
    scans: list = field(default_factory=list)  # planning.scan's feasible scan poses
    rejected: list = field(default_factory=list)
    next_k: int = 0
    served: int = 0
    coverage: StopCoverage | None = None  # the simulator's, for a stop finished (TruthScorer)
    canopy_map: CanopyMap | None = None  # the bush as the stop's views have shown it


@dataclass
class HarvestSettings:
    stops: int = 8
    clusters: int | None = None  # stop once this many clusters were presented
    standoff_m: float = APPROACH_STANDOFF_M
    side_looks_deg: tuple[float, ...] = SIDE_LOOK_YAW_DEG  # () for the scan pose's look alone
    # "staged": SPEC 5.3 (each stage a trapezoid in turn, back to the scan pose after each
    # cluster, clusters in the global stage's order); "fast": Ruckig's jerk-limited moves with
    # the stages blended, straight on from one cluster to the next, in the order of least travel
    motion: str = MOTIONS[0]
    # "straight": the approach of least swing that SPEC 5.2 admits; "aware": of those it
    # admits, the one whose insertion sweeps the least of the canopy map (planning/clearance.py),
    # and each large move at the extension whose swing sweeps the least of it (harvest/arm_moves.py)
    planner: str = PLANNERS[0]


class Listener:
    """What may listen to a flow. Every method does nothing unless overridden; none may move
    the robot or change what the flow decides."""

    def stop_opened(self, flow: HarvestFlow, dev: StopDevices) -> None: ...
    def transition(self, flow: HarvestFlow, step: Step) -> None: ...
    def cluster_started(self, flow: HarvestFlow, work: ClusterWork) -> None: ...
    def gripper_tick(self, flow: HarvestFlow, work: ClusterWork, s: GripperState, cmd: GripperCommand) -> None: ...
    def arm_moved(self, flow: HarvestFlow, t0: float, traj: Trajectory, t_end: float, q_end: np.ndarray) -> None:
        """A trajectory the arm was sent at t0 (the stop's clock), once it has ended: the joint
        state read at t_end, when the move was done or given up."""

    def grip_ended(self, flow: HarvestFlow, work: ClusterWork, t_end: float) -> None: ...
    def cluster_ended(self, flow: HarvestFlow, work: ClusterWork) -> None: ...
    def stop_closed(self, flow: HarvestFlow, stop: StopWork) -> None:
        """After the stop's devices are closed."""


class HarvestFlow:
    """Stop after stop, cluster after cluster, until the machine is done; a fault or an
    interrupt leads to the safe stop (bands stopped, fingers relaxed, arm held)."""

    def __init__(
        self,
        robot: Robot,
        site: Site,
        backend: Stops,
        detectors: CameraDetectors,
        settings: HarvestSettings,
        listeners: list[Listener],
        table=TABLE,
    ):
        self.robot, self.site, self.backend, self.detectors = robot, site, backend, detectors
        self.settings, self.listeners = settings, listeners
        self.machine = HarvestMachine(table)
        self.mover = ArmMover(robot, settings.motion, on_move=lambda *move: self._notify("arm_moved", *move))
        self.reach = reach_map(robot.model)
        open3d()  # now, not in the first stop's global scan with the devices' watchdogs running
        self.dev: StopDevices | None = None
        self.stop_work: StopWork | None = None
        self.work: ClusterWork | None = None
        self.k: int | None = None  # the cluster the records file transitions under
        self.clusters: list[ClusterOutcome] = []
        self.sim_seconds = 0.0
        self.stops_done = 0
        self.interrupted: str | None = None
        self.servo_reboots: list[str] = []  # each recovered shutdown: the alert's line
        # a stop's last cluster, ended but told to the listeners only once the arm has stowed:
        # the stow is its move out of the bush, as the retreat is the others'
        self.stowing: ClusterWork | None = None
        # where fast motion's retreat left the arm at a cluster's approach pose, that
        # cluster's scan pose: the next move may go back out by it (_way_out)
        self.came_by: np.ndarray | None = None
        self.handlers = {
            Phase.GLOBAL_SCAN: self.global_scan,
            Phase.SELECT: self.select,
            Phase.NEXT_CLUSTER: self.next_cluster,
            Phase.MOVE_TO_SCAN: self.move_to_scan,
            Phase.LOCAL_SCAN: self.local_scan,
            Phase.WRIST_SEARCH: self.wrist_search,
            Phase.ESTIMATE: self.estimate,
            Phase.PLAN_GRASP: self.plan_grasp,
            Phase.APPROACH: self.approach,
            Phase.GRASP: self.grasp,
            Phase.RECENTRE: self.recentre,
            Phase.HARVEST: self.harvest,
            Phase.INSPECT: self.inspect,
            Phase.RETREAT: self.retreat,
            Phase.STOW: self.stow,
        }

    def _notify(self, event: str, *args) -> None:
        for listener in self.listeners:
            getattr(listener, event)(self, *args)

    @property
    def presented(self) -> int:
        """Clusters served that are real (the simulator tells); on the robot, every one served."""
        return sum(is_presented(c.truth_cluster, self.backend.has_truth) for c in self.clusters)

    def go(self, outcome: Outcome, cause: str = "") -> Phase:
        target = self.machine.report(self.dev.clock.now() if self.dev else 0.0, outcome, cause)
        self._notify("transition", self.machine.steps[-1])
        if self.work is not None and target == Phase.NEXT_CLUSTER:
            self._end_cluster(told=self._another_here())
        return target

    # -- the session ---------------------------------------------------------------------------
    def run(self) -> None:
        stop = 0
        try:
            while not self.machine.finished:
                self.dev = self.backend.open_stop(stop)
                self._notify("stop_opened", self.dev)
                try:
                    self._stop(stop)
                except BaseException:
                    self._hold()  # while the devices are still open
                    self._tell_stowed()  # a cluster ended before the fault is recorded
                    raise
                finally:
                    self.sim_seconds += self.dev.clock.now()
                    self.dev.close()
                self.stops_done += 1
                self._notify("stop_closed", self.stop_work)
                stop += 1
                if self.machine.state == Phase.NEXT_STOP:
                    more = stop < self.settings.stops and not self._enough()
                    self.go(Outcome.NEXT if more else Outcome.NO_MORE_STOPS)
        except KeyboardInterrupt as exc:  # Ctrl-C, or a signal the command turned into one (SIGTERM)
            self._safe_stop(Outcome.INTERRUPT, str(exc) or "operator interrupt (Ctrl-C)")
        except ClaspError as exc:
            self._safe_stop(Outcome.FAULT, str(exc))
            raise

    def _enough(self) -> bool:
        return self.settings.clusters is not None and self.presented >= self.settings.clusters

    def _hold(self) -> None:
        """The safe stop's device side: bands stopped, fingers relaxed, arm held where it is,
        each tried on its own (one that fails must not keep the others from stopping)."""
        for make_safe in (lambda: self.dev.gripper.set_bands(np.zeros(2)), self.dev.gripper.relax, self.dev.arm.stop):
            try:
                make_safe()
            except Exception:  # noqa: BLE001 - already reporting a fault: the devices may be its cause, or gone
                pass

    def _safe_stop(self, outcome: Outcome, cause: str) -> None:
        """After _hold: the machine's safe stop, with its cause."""
        self.interrupted = cause
        if not self.machine.finished:
            if self.machine.state != Phase.SAFE_STOP:
                self.go(outcome, cause)
            self.go(Outcome.SAFE)

    def _stop(self, stop: int) -> None:
        """The phases of one stop, until it is done with (next stop) or the session is."""
        self.k, self.work = None, None
        self.stop_work = StopWork(stop, self.dev.clock.now())
        self.mover.transit = None  # until this stop's map is begun: the last stop's lies elsewhere
        while self.machine.state not in (Phase.NEXT_STOP, Phase.DONE):
            try:
                outcome, cause = self.handlers[self.machine.state]()
            except ServoAlert as alert:
                # recovered while a grip is held or being let go (the host may first hear of a
                # shutdown mid-grip as it opens the fingers); anywhere else it is a fault
                held = self.work is not None and self.work.grip is not None
                if not held or len(self.servo_reboots) >= MAX_SERVO_REBOOTS:
                    raise
                outcome, cause = self._recover(alert)
            self.go(outcome, cause)
            if self.machine.state == Phase.MOVE_TO_SCAN:
                self._start_cluster()

    def _recover(self, alert: ServoAlert):
        """A gripper servo shut down mid-grip: the bands stopped, the servo rebooted and its
        configuration restored (no power cycle); the cluster failed, and the retreat opens the
        fingers as after any grip."""
        self.dev.gripper.set_bands(np.zeros(2))
        self.dev.gripper.recover(alert.servo)
        self.servo_reboots.append(str(alert))
        w = self.work
        w.out.outcome, w.out.reason = "failed", f"gripper servo fault ({alert.servo}: {', '.join(alert.errors)})"
        return Outcome.SERVO_FAULT, f"{alert}; rebooted, configuration restored"

    def _start_cluster(self) -> None:
        sw, dev = self.stop_work, self.dev
        k = sw.next_k
        sp = sw.scans[k]
        sw.next_k += 1
        self.k = k
        region = sw.regions[sp.candidate]
        out = ClusterOutcome(sw.stop, k, [float(v) for v in region], None, t_start=dev.clock.now())
        self.work = ClusterWork(sw.stop, k, region, sp.q, out)
        self._notify("cluster_started", self.work)

    def _end_cluster(self, told: bool = True) -> None:
        """The cluster done with; the listeners told now, or (`told` False: the stop's last)
        once the arm has stowed (_tell_stowed)."""
        work, self.work = self.work, None
        work.out.t_end = self.dev.clock.now()
        self.clusters.append(work.out)
        self.stop_work.served += 1
        if told:
            self._notify("cluster_ended", work)
        else:
            self.stowing = work

    def _tell_stowed(self) -> None:
        """The stop's last cluster told to the listeners, its time running to now."""
        work, self.stowing = self.stowing, None
        if work is not None:
            work.out.t_end = self.dev.clock.now()
            self._notify("cluster_ended", work)

    def _move(self, q_to, straight: bool = False, withdrawn: bool = False) -> bool:
        """A staged (or straight, or withdrawn) move, its time on the served cluster's motion."""
        t0 = self.dev.clock.now()
        move = self.mover.straight if straight else self.mover.withdrawn if withdrawn else self.mover.staged
        ok = move(self.dev, q_to)
        self.work.out.motion_s += self.dev.clock.now() - t0
        return ok

    def _through(self, moves: list[tuple[str, np.ndarray]]) -> bool:
        """Moves in turn (ArmMover.through), their time on the served cluster's motion."""
        t0 = self.dev.clock.now()
        ok = self.mover.through(self.dev, moves)
        self.work.out.motion_s += self.dev.clock.now() - t0
        return ok

    def _short_of(self, q_goal) -> float:
        """How far the TCP, where the arm stopped, is from where `q_goal` puts it."""
        return float(np.linalg.norm(self.robot.fk(self.dev.arm.state().q)[:3, 3] - self.robot.fk(q_goal)[:3, 3]))

    # -- the stop's phases --------------------------------------------------------------------------
    def global_scan(self):
        sw = self.stop_work
        sw.scan = global_scan(self.dev.global_camera, self.detectors.global_camera, self.reach)
        sw.canopy_map = CanopyMap(row_box(self.site.canopy))
        sw.canopy_map.integrate(sw.scan.frame, [d.box for d in sw.scan.detections])
        if self.settings.planner == "aware":
            self.mover.transit = self._transit_clearance(sw.canopy_map)
        n = len(sw.scan.detections)
        if not sw.scan.candidates:
            return Outcome.NO_CANDIDATES, f"{n} detections, no mature region"
        return Outcome.CANDIDATES, f"{len(sw.scan.candidates)} regions from {n} detections"

    def _transit_clearance(self, cmap: CanopyMap) -> TransitClearance:
        body = ArmBody(self.robot, self.site.eye_in_hand_camera.T_believed, cmap.voxel_m)
        return TransitClearance(body, cmap.obstacles_at, cmap.index, cmap.centres, cmap.berry_met)

    def select(self):
        sw = self.stop_work
        sw.regions = [c.p_base for c in sw.scan.candidates]
        q_now = self.dev.arm.state().q
        sw.scans, sw.rejected, tol = plan_scans(self.robot, sw.regions, q_now)
        if not sw.scans:
            return Outcome.NONE_FEASIBLE, f"{len(sw.rejected)} rejected"
        ordered = ""
        if self.settings.motion == "fast":
            sw.scans, travel_s = self._least_travel(q_now, sw.scans)
            ordered = f", ordered for {travel_s:.1f} s of travel"
        feasible = f"{len(sw.scans)} feasible within {tol * 1000:.0f} mm, {len(sw.rejected)} rejected"
        return Outcome.SCAN_POSES, feasible + ordered

    def _least_travel(self, q_now, scans):
        """The scan poses in the order of least travel time, from the generator's own moves."""
        lo, hi = self.robot.limits
        here = q_now.clip(lo, hi)
        plan = self.mover.plan_large
        from_start = np.array([plan(here, sp.q).duration for sp in scans])
        between = np.array([[plan(a.q, b.q).duration if a is not b else 0.0 for b in scans] for a in scans])
        order = travel_order(from_start, between)
        return [scans[i] for i in order], order_time(order, from_start, between)

    def next_cluster(self):
        sw = self.stop_work
        if sw.next_k < len(sw.scans):
            if self._enough():
                return Outcome.ENOUGH, f"{self.presented} presented"
            return Outcome.NEXT, f"cluster {sw.next_k + 1} of {len(sw.scans)}"
        self.k = None
        return Outcome.NONE_LEFT, f"{sw.served} clusters served"

    # -- one cluster's phases ------------------------------------------------------------------------
    def move_to_scan(self):
        w = self.work
        t0 = self.dev.clock.now()
        turned = self._clear_scan_pose() if self.mover.transit is not None else ""
        q_from = self.mover.here(self.dev)
        moves, out_by = self._way_out(w.q_scan)
        self._through(moves)
        cause = ", ".join(filter(None, [turned, out_by]))
        short = self._short_of(w.q_scan)
        if short > POSE_TOL_M:
            cause = self._back_out(q_from)
            if not cause:  # out again: once more, fully withdrawn while the shoulder swings
                self._move(w.q_scan, withdrawn=True)
                short = self._short_of(w.q_scan)
                cause = ", ".join(filter(None, [turned, "reached withdrawn after a block"]))
                if short > POSE_TOL_M:
                    cause = self._back_out(q_from) or "backed out twice"
        w.out.transit_s = self.dev.clock.now() - t0
        if short > POSE_TOL_M:
            w.out.reason = f"scan pose not reached ({short * 1000:.0f} mm short)"
            return Outcome.BLOCKED, f"the arm did not reach the scan pose; {cause}"
        return Outcome.ARRIVED, cause

    def _back_out(self, q_from) -> str:
        """Back to where a blocked transit began. What stopped the arm (a cane across a finger)
        holds on to it: the next move from there would drag the cane along and stop short as
        well, cluster after cluster. Says what went wrong, if anything."""
        self._move(q_from)
        short = self._short_of(q_from)
        return f"backing out stopped {short * 1000:.0f} mm short too" if short > POSE_TOL_M else ""

    def _clear_scan_pose(self) -> str:
        """With the aware planner, the scan pose turned off the scan approach where the move to
        the planned one would brush a detected berry of another cluster (a brushed berry falls;
        leaves and canes bend aside): harvest/scanning.py clear_scan_pose. Says how, if it did."""
        w = self.work
        w.q_scan, w.scan_offset_deg, met = clear_scan_pose(self.robot, w.region, w.q_scan, self._berries_met)
        if w.scan_offset_deg != (0.0, 0.0):
            pitch, yaw = w.scan_offset_deg
            return f"scan approach turned {pitch:+.0f} deg pitch, {yaw:+.0f} deg yaw: brushing {met} detected berries"
        return f"brushing {met} detected berries of other clusters: no scan approach brushes fewer" if met else ""

    def _way_out(self, q_to) -> tuple[list[tuple[str, np.ndarray]], str]:
        """The large moves from here to q_to, and what to say of them: there directly, or, with
        the aware planner where the arm stands at the last cluster's approach pose (fast
        motion's retreat), back by that cluster's scan pose when the direct move brushes
        detected berries of other clusters and that way brushes fewer (the way the arm came in
        was planned clear of them)."""
        via, self.came_by = self.came_by, None
        direct = [("large", np.asarray(q_to, float))]
        if via is None or self.mover.transit is None:
            return direct, ""
        straight_on = self._berries_met(q_to)
        if not straight_on:
            return direct, ""
        by_scan = self._berries_met(via) + self._berries_met(q_to, q_from=via)
        if by_scan >= straight_on:
            return direct, ""
        said = f"out by the last cluster's scan pose: brushing {by_scan} detected berries, not {straight_on}"
        return [("large", via)] + direct, said

    def _berries_met(self, q, q_from=None) -> int:
        """How many detected berries of other clusters than the served region's (within
        MATCH_REGION_M of it: the gripper is to meet those; at the stow, the stop's last
        cluster's) the large move from q_from (here) to q brushes."""
        work = self.work or self.stowing
        path = self.mover.plan_transit(self.mover.here(self.dev) if q_from is None else q_from, q).path
        if work is None:
            return self.mover.transit.berries_met(path)
        return self.mover.transit.berries_met(path, lambda p: np.linalg.norm(p - work.region, axis=1) <= MATCH_REGION_M)

    def local_scan(self):
        w, dev = self.work, self.dev
        w.t_perception, w.motion_at_look = dev.clock.now(), w.out.motion_s
        w.look = local_look(dev.eye_camera, self.detectors.eye_in_hand, w.region, offset_deg=w.scan_offset_deg)
        w.shape = w.look.cluster_near(w.region)
        if w.shape is None:
            return Outcome.NOTHING_SEEN, f"no cluster near the region in {len(w.look.frames)} frames"
        return Outcome.SEEN, ""

    def wrist_search(self):
        w, dev = self.work, self.dev
        shape, look = wrist_search(
            self.robot,
            self._move,
            lambda: dev.arm.state().q,
            dev.eye_camera,
            self.detectors.eye_in_hand,
            w.region,
            self._wrist_pose_clear,
            sight_offset_deg(
                self.robot, w.region, self.site.global_camera.T_believed[:3, 3], self.site.eye_in_hand_camera.T_believed
            ),
        )
        if shape is None:
            self._perceived()
            w.out.reason = "not seen by the eye-in-hand camera"
            return Outcome.EXHAUSTED, "wrist search up to 40 deg found no cluster"
        w.shape, w.look = shape, look
        return Outcome.SEEN, ""

    def estimate(self):
        w, dev = self.work, self.dev
        w.shape, w.views = side_looks(
            self.robot,
            lambda q: self._move(q, straight=True),
            lambda: dev.arm.state().q,
            dev.eye_camera,
            self.detectors.eye_in_hand,
            w.look,
            w.shape,
            self.settings.side_looks_deg,
            self._side_look_clear,
        )
        self._perceived()
        w.out.length_mm, w.out.width_mm = w.shape.length_m * 1000, w.shape.width_m * 1000
        return Outcome.ESTIMATED, f"L {w.out.length_mm:.0f} mm, W {w.out.width_mm:.0f} mm from {1 + w.views} view(s)"

    def _perceived(self) -> None:
        """The look's time, less the moves between its views (they are motion)."""
        w = self.work
        moved = w.out.motion_s - w.motion_at_look
        w.out.perception_s += self.dev.clock.now() - w.t_perception - moved

    def _map_look(self) -> None:
        """The cluster's look's frames, those not in it yet, into the stop's canopy map."""
        w = self.work
        if w.look is None:
            return
        done = w.mapped[1] if w.mapped[0] is w.look else 0
        for frame, dets in list(zip(w.look.frames, w.look.detections))[done:]:
            self.stop_work.canopy_map.integrate(frame, [d.box for d in dets])
        w.mapped = (w.look, len(w.look.frames))

    def _wrist_pose_clear(self, q) -> bool:
        """Whether the wrist search may look from a pose early: with the aware planner, where
        the move there brushes no detected berry of another cluster (the looks so far in the
        map); the others are looked from last (harvest/scanning.py wrist_search)."""
        if self.mover.transit is None:
            return True
        self._map_look()
        return self._berries_met(q) == 0

    def _side_look_clear(self, q) -> bool:
        """Whether a side look's pose may be taken: with the aware planner, the straight move
        to it must newly sweep no more than LOOK_MOVE_MAX_OCCUPIED voxels of what the map (the
        looks so far included) shows occupied. The side looks are optional, unlike the wrist
        search: a cluster the search must find is worth the brush."""
        if self.mover.transit is None:
            return True
        self._map_look()
        path = self.mover.plan_short(self.mover.here(self.dev), q).path
        return self.mover.transit.newly_occupied(path) <= LOOK_MOVE_MAX_OCCUPIED

    def plan_grasp(self):
        w = self.work
        self._map_look()
        w.plan, w.refused = self._plan()
        if w.plan.admissibility is not None:
            w.out.beta_deg = float(np.degrees(w.plan.admissibility.beta_rad))
            w.out.gamma_deg = float(np.degrees(w.plan.admissibility.gamma_rad))
        if not w.plan.ok:
            w.out.reason = "; ".join(w.plan.reasons)
            return Outcome.REJECTED, w.out.reason
        as_hanging = f" (planned as hanging: the estimated axis was {w.refused.split(':')[0]})" if w.refused else ""
        return Outcome.PLANNED, f"beta {w.out.beta_deg:.1f} deg, gamma {w.out.gamma_deg:.1f} deg{as_hanging}"

    def _plan(self, exclude: frozenset = frozenset()):
        """The grasp plan for the cluster's estimate from where the arm is, with the aware
        planner's clearance over the stop's map; approaches in `exclude` left out."""
        s, cmap = self.work.shape, self.stop_work.canopy_map
        clearance = None
        if self.settings.planner == "aware":
            own = OwnCluster(s.centroid, s.axis, s.length_m, s.width_m, OWN_MARGIN_M)
            T_cam, standoff = self.site.eye_in_hand_camera.T_believed, self.settings.standoff_m
            clearance = SweptClearance(self.robot, cmap.obstacles_at, T_cam, standoff, own, cmap.voxel_m)
        q = self.dev.arm.state().q
        return plan_grasp_or_hanging(
            self.robot, s.centroid, s.axis, s.length_m, s.width_m, q, self.settings.standoff_m, clearance, exclude
        )

    def approach(self):
        """The staged move to the approach pose, then the straight insertion. The arm held
        short of the harvest pose has met something the map did not show: with the aware
        planner the move is watched and stopped where a joint's load tells the contact
        (harvest/arm_moves.py), and the arm backs out to the approach pose and tries the best
        approach not yet tried, once (MAX_APPROACH_REPLANS), then gives up with the reason."""
        w, dev = self.work, self.dev
        watch, met = self.settings.planner == "aware", []
        while True:
            t0 = dev.clock.now()
            self.mover.through(dev, [("large", w.plan.q_approach), ("short", w.plan.q_harvest)], watch)
            w.out.motion_s += dev.clock.now() - t0
            short = self._short_of(w.plan.q_harvest)
            if short <= POSE_TOL_M:
                return Outcome.AT_HARVEST_POSE, f"on the replanned approach (the first {met[0]})" if met else ""
            contact = f", stopped on {self.mover.contact}" if self.mover.contact else ""
            met.append(f"{short * 1000:.0f} mm short{contact}")
            if not self._replan_approach():
                w.out.outcome, w.out.reason = "failed", f"approach blocked ({'; replanned: '.join(met)})"
                return Outcome.BLOCKED, w.out.reason

    def _replan_approach(self) -> bool:
        """Back out along the blocked insertion, and the next best approach (aware planner)."""
        w, dev = self.work, self.dev
        if self.settings.planner != "aware" or w.out.approach_replans >= MAX_APPROACH_REPLANS:
            return False
        t0 = dev.clock.now()
        self.mover.through(dev, [("short", w.plan.q_approach)])
        w.out.motion_s += dev.clock.now() - t0
        w.tried_approaches = w.tried_approaches | {w.plan.approach}
        plan, refused = self._plan(w.tried_approaches)
        if not plan.ok:
            return False
        w.plan, w.refused = plan, refused
        w.out.approach_replans += 1
        return True

    def grasp(self):
        """Close until both fingers hold the cluster (the cycle pauses there for the harvest),
        or the cycle ends without: re-centre where one finger alone met it."""
        w, dev = self.work, self.dev
        ctl = GripperController(
            grip_params(self.robot, self.site, w.shape.width_m, self.site.sweep, self.site.grip_width)
        )
        count = dev.vision_count or (lambda: mature_in_view(dev.eye_camera, self.detectors.eye_in_hand))

        def on_tick(s, cmd):
            w.grip.positions.append(s.finger_position)
            self._notify("gripper_tick", w, s, cmd)

        w.grip = Grip(ctl, GripCycle(dev.gripper, dev.clock, ctl, count, GRIPPER_LIMIT_S, on_tick), dev.clock.now())
        if w.grip.cycle.run(until=lambda: ctl.state == State.HARVEST):
            w.grip.contact = True
            return Outcome.CONTACT, "bilateral contact confirmed"
        w.out.outcome, w.out.reason = "failed", f"no bilateral contact ({ctl.ended_by})"
        w.shift_m = None
        if w.attempt < MAX_RECENTRES and ctl.termination == "empty":
            # the contacted finger dithers about where it met the cluster
            w.shift_m = recentring_shift(
                ctl.contact,
                np.median(np.array(w.grip.positions), axis=0),
                self.robot.model.gripper.opening_m,
                w.shape.width_m,
            )
        if w.shift_m is None:
            return Outcome.NO_CONTACT, w.out.reason
        return Outcome.OFF_CENTRE, f"finger {int(np.argmax(ctl.contact))} alone met the cluster"

    def harvest(self):
        """The bands roll until the controller ends the cycle."""
        w = self.work
        w.grip.cycle.run()
        w.out.outcome, w.out.reason = "grasped", ""
        return Outcome.TERMINATED, w.grip.ctl.ended_by

    def _release(self) -> None:
        """Bands stopped and fingers open after a grip: the cycle's end, its time on gripping."""
        w, dev = self.work, self.dev
        grip = w.grip
        if grip is None:
            return
        dev.gripper.set_bands(np.zeros(2))
        params = grip.ctl.p
        end = dev.clock.now() + 2.0
        while dev.clock.now() < end:
            is_open = bool(np.all(dev.gripper.state().finger_position < 0.002))
            # asked once more when open: the simulated gripper hands back its berries then
            dev.gripper.set_fingers(np.zeros(2), grip.ctl.mu + params.approach_current_offset_a)
            if is_open:
                break
            dev.clock.sleep_until(dev.clock.now() + 1.0 / params.rate_hz)
        w.out.gripping_s += dev.clock.now() - grip.t0
        w.attempt += 1
        self._notify("grip_ended", w, dev.clock.now())  # listeners read the cycle that just ended
        w.grip = None

    def inspect(self):
        """What the grip took: the record's count (the simulator's net; on the robot, none yet)."""
        self._release()
        o = self.work.out
        return (
            Outcome.INSPECTED,
            f"mature {o.mature_harvested}/{o.mature_total}, immature detached {o.immature_detached}",
        )

    def recentre(self):
        """Fingers open, the TCP moved along x_T by the shift the grip pointed to."""
        self._release()
        w, dev = self.work, self.dev
        shift = w.shift_m
        if w.previous_shift_m is not None and shift * w.previous_shift_m < 0:
            shift = -w.previous_shift_m / 2  # overshot: the cluster's centre lies between the last two TCPs
        t0 = dev.clock.now()
        q = dev.arm.state().q
        here = self.robot.fk(q)
        T = here.copy()
        T[:3, 3] += shift * T[:3, 0]
        res = self.robot.ik(T, q0=q, mode="task")
        if res.position_error_m > self.robot.model.ik.position_m:
            w.out.reason = f"no bilateral contact; re-centring {shift * 1000:+.0f} mm along x_T out of reach"
            return Outcome.BLOCKED, w.out.reason
        self.mover.straight(dev, np.array(res.q))
        w.out.motion_s += dev.clock.now() - t0
        moved = float((self.robot.fk(dev.arm.state().q)[:3, 3] - here[:3, 3]) @ here[:3, 0])
        if moved / shift < 0.5:  # a shift held back by more than half is no shift
            held = f"held after {moved * 1000:+.0f} mm"
            w.out.reason = f"no bilateral contact; re-centring {shift * 1000:+.0f} mm along x_T {held}"
            return Outcome.BLOCKED, w.out.reason
        w.previous_shift_m = shift
        return Outcome.RECENTRED, f"TCP moved {shift * 1000:+.1f} mm along x_T"

    def retreat(self):
        """Back out along the approach, then to the scan pose; with fast motion, from the
        approach pose straight on to the next cluster's scan pose when one follows here, or to
        the stow when none does."""
        self._release()
        w, dev = self.work, self.dev
        moves, cause = [("short", w.plan.q_approach), ("large", w.q_scan)], ""
        if self.settings.motion == "fast":
            next_move = "the next cluster's scan pose" if self._another_here() else "the stow"
            moves, cause = moves[:1], f"on from the approach pose to {next_move}"
            self.came_by = w.q_scan
        t0 = dev.clock.now()
        self.mover.through(dev, moves)
        w.out.motion_s += dev.clock.now() - t0
        return Outcome.AT_SCAN_POSE, cause

    def stow(self):
        """The arm stowed (Robot.stowed) before the platform moves on or the session ends: the
        next stop's global frame needs the camera's view clear of it, and the platform must
        not drive with the gripper in the bush. SPEC 5.3's large move, the extension in before
        the shoulder swings (the aware planner's against the map); held short, it backs out
        and tries once more fully withdrawn, as a transit does. Its time, contacts and berries
        knocked off are the stop's last cluster's (its move out of the bush, as a retreat is).
        Held short again, the arm is caught: a fault, for the platform must not move."""
        dev, q = self.dev, self.robot.stowed
        t0, q_from = dev.clock.now(), self.mover.here(dev)
        moves, out_by = self._way_out(q)
        self.mover.through(dev, moves)
        if self._short_of(q) > POSE_TOL_M:
            self.mover.staged(dev, q_from)
            self.mover.withdrawn(dev, q)
        took = dev.clock.now() - t0
        if self.stowing is not None:
            self.stowing.out.motion_s += took
        self._tell_stowed()
        short = self._short_of(q)
        if short > POSE_TOL_M:
            held = f"the arm was held {short * 1000:.0f} mm short of its stow"
            raise ClaspError(f"{held}: free it before the platform moves")
        return Outcome.STOWED, ", ".join(filter(None, [f"in {took:.1f} s", out_by]))

    def _another_here(self) -> bool:
        """Whether the stop has another cluster to serve after this one."""
        sw, limit = self.stop_work, self.settings.clusters
        presented = self.presented + is_presented(self.work.out.truth_cluster, self.backend.has_truth)
        return sw.next_k < len(sw.scans) and (limit is None or presented < limit)
