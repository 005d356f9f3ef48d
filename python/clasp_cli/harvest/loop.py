"""The autonomous harvest (SPEC 5): stop after stop, cluster after cluster, the state machine
of control/harvest.py driving perception, planning, arm motion and the gripper controller
through the ports of whichever backend is given. Every transition, cluster, attempt and 50 Hz
gripper sample goes to the session records as it happens."""

from __future__ import annotations

import json
from collections import deque
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ..control.gripper import GripperController, State
from ..control.harvest import HarvestMachine, Phase
from ..errors import ClaspError
from ..perception.detections import CameraDetectors
from ..perception.geometry import axis_error_rad
from ..planning.grasp import plan_grasp_or_hanging, recentring_shift
from ..planning.reach import HarvestReach
from ..planning.scan import plan_scans
from ..robot import Robot
from ..site import Site
from .arm_moves import ArmMover
from .backends import StopDevices
from .gripper_cycle import run_cycle
from .gripper_test import controller_params, offset_for_width
from .records import SessionRecords
from .scanning import SIDE_LOOK_YAW_DEG, global_scan, local_look, mature_in_view, side_looks, wrist_search
from .summary import is_presented

APPROACH_STANDOFF_M = 0.08    # approach pose this far back along z_T from the harvest pose
APPROACH_TOL_M = 0.01         # TCP this far from the planned harvest position: the approach was blocked
GRIPPER_LIMIT_S = 90.0
MAX_RECENTRES = 2             # x_T shifts after a grip that only one finger found the cluster in
POSITION_WINDOW = 25          # the finger positions of the last half second of a cycle
TRUTH_MATCH_M = 0.08          # a candidate region within this of a true cluster presents that cluster


def nearest_truth(field_, p: np.ndarray, exclude=()):
    """The simulator's cluster a point presents (within TRUTH_MATCH_M), for scoring only."""
    if field_ is None:
        return None
    best = min((c for c in field_.clusters if c.id not in exclude),
               key=lambda c: float(np.linalg.norm(c.centroid - p)), default=None)
    return best if best is not None and np.linalg.norm(best.centroid - p) <= TRUTH_MATCH_M else None


@dataclass
class ClusterOutcome:
    stop: int
    k: int
    candidate: list
    truth_cluster: int | None
    outcome: str = "skipped"         # grasped | failed | skipped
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
    motion_s: float = 0.0
    gripping_s: float = 0.0

    def row(self) -> dict:
        return dict(vars(self))


@dataclass
class Live:
    """What the live display shows."""
    stop: int = 0
    cluster: int = 0
    clusters_at_stop: int = 0
    state: str = ""
    detections: int = 0
    currents_ma: tuple = (0.0, 0.0)
    harvested: int = 0
    presented: int = 0
    grasped: int = 0


@dataclass
class HarvestSettings:
    stops: int = 8
    clusters: int | None = None       # stop once this many clusters were presented
    standoff_m: float = APPROACH_STANDOFF_M
    side_looks_deg: tuple[float, ...] = SIDE_LOOK_YAW_DEG   # () for the scan pose's look alone


@dataclass
class HarvestResult:
    clusters: list[ClusterOutcome] = field(default_factory=list)
    sim_seconds: float = 0.0
    interrupted: str | None = None
    stops_done: int = 0


class HarvestRun:
    def __init__(self, robot: Robot, site: Site, backend, detectors: CameraDetectors, records: SessionRecords,
                 settings: HarvestSettings, on_update: Callable[[Live], None] = lambda live: None):
        self.robot, self.site, self.backend, self.detectors = robot, site, backend, detectors
        self.records, self.settings, self.on_update = records, settings, on_update
        self.machine = HarvestMachine()
        self.live = Live()
        self.result = HarvestResult()
        self.mover = ArmMover(robot)
        self.reach = HarvestReach(robot)
        self.dev: StopDevices | None = None
        self.k: int | None = None
        self._on_cluster: list = []      # the served cluster's berries not yet picked (simulator)
        self.sweep = json.loads(site.force_sweep.read_text()) if site.force_sweep is not None else None

    # -- bookkeeping ------------------------------------------------------------------------
    def _go(self, outcome: str, cause: str = "") -> Phase:
        source = self.machine.state
        target = self.machine.report(self.dev.clock.now() if self.dev else 0.0, outcome, cause)
        self.records.transition(self.machine.steps[-1].t, self.live.stop, self.k, source.value, target.value, outcome, cause)
        self.live.state = target.value
        self.on_update(self.live)
        return target

    @property
    def presented(self) -> int:
        """Clusters served that are real (the simulator tells); on the robot, every one served."""
        return sum(is_presented(c.truth_cluster, self.backend.has_truth) for c in self.result.clusters)

    # -- arm ------------------------------------------------------------------------------------
    def _move(self, q_to, outcome_time: ClusterOutcome | None, straight: bool = False) -> bool:
        t0 = self.dev.clock.now()
        ok = (self.mover.straight if straight else self.mover.staged)(self.dev, q_to)
        if outcome_time is not None:
            outcome_time.motion_s += self.dev.clock.now() - t0
        return ok

    # -- the session ---------------------------------------------------------------------------
    def run(self) -> HarvestResult:
        stop = 0
        try:
            while not self.machine.finished:
                self.dev = self.backend.open_stop(stop)
                self.live.stop = stop
                try:
                    self._stop(stop)
                finally:
                    self.result.sim_seconds += self.dev.clock.now()
                    self.dev.close()
                self.result.stops_done += 1
                stop += 1
                if self.machine.state == Phase.NEXT_STOP:
                    more = stop < self.settings.stops and not self._enough()
                    self._go("next" if more else "no more stops")
        except KeyboardInterrupt:
            self._safe_stop("interrupt", "operator interrupt (Ctrl-C)")
        except ClaspError as exc:
            self._safe_stop("fault", str(exc))
            raise
        return self.result

    def _enough(self) -> bool:
        return self.settings.clusters is not None and self.presented >= self.settings.clusters

    def _safe_stop(self, outcome: str, cause: str) -> None:
        """Bands stopped, fingers relaxed, arm held where it is; then the machine ends."""
        self.result.interrupted = cause
        if self.dev is not None:
            try:
                self.dev.gripper.set_bands(np.zeros(2))
                self.dev.gripper.relax()
                self.dev.arm.stop()
            except Exception:  # noqa: BLE001 - already reporting a fault: the devices may be its cause, or gone
                pass
        if not self.machine.finished:
            if self.machine.state != Phase.SAFE_STOP:
                self._go(outcome, cause)
            self._go("safe")

    def _stop(self, stop: int) -> None:
        dev, k_done = self.dev, 0
        self.k = None
        t_start = dev.clock.now()
        scan = global_scan(dev.global_camera, self.detectors.global_camera, self.reach)
        self.live.detections = len(scan.detections)
        if not scan.candidates:
            self.records.stop(stop, t_start, dev.clock.now(), len(scan.detections), 0, 0, [])
            self._go("no candidates", f"{len(scan.detections)} detections, no mature region")
            return
        self._go("candidates", f"{len(scan.candidates)} regions from {len(scan.detections)} detections")
        regions = [c.p_base for c in scan.candidates]
        scans, rejected, tol = plan_scans(self.robot, regions, dev.arm.state().q)
        self.records.stop(stop, t_start, None, len(scan.detections), len(regions), len(scans),
                          [{"candidate": r.candidate, "reason": r.reason} for r in rejected])
        if not scans:
            self._go("none feasible", f"{len(rejected)} rejected")
            return
        self._go("scan poses", f"{len(scans)} feasible within {tol * 1000:.0f} mm, {len(rejected)} rejected")
        self.live.clusters_at_stop = len(scans)
        truth_used: set[int] = set()
        for k, sp in enumerate(scans):
            if self._enough():
                self._go("enough clusters", f"{self.presented} presented")
                return
            self._go("next", f"cluster {k + 1} of {len(scans)}")
            self.k, self.live.cluster = k, k + 1
            outcome = self._cluster(stop, k, regions[sp.candidate], sp.q, truth_used)
            self.result.clusters.append(outcome)
            self.records.cluster(stop, k, outcome.row())
            self.live.presented = self.presented
            self.live.grasped = sum(c.outcome == "grasped" for c in self.result.clusters)
            self.live.harvested = sum(c.mature_harvested for c in self.result.clusters)
            self.on_update(self.live)
            k_done += 1
        self.k = None
        self._go("none left", f"{k_done} clusters served")
        self.records.stop(stop, t_start, dev.clock.now(), len(scan.detections), len(regions), len(scans),
                          [{"candidate": r.candidate, "reason": r.reason} for r in rejected])

    # -- one cluster ------------------------------------------------------------------------------
    def _cluster(self, stop: int, k: int, p_region, q_scan, truth_used: set[int]) -> ClusterOutcome:
        dev = self.dev
        truth = nearest_truth(dev.truth, p_region, truth_used)
        if truth is not None:
            truth_used.add(truth.id)
        out = ClusterOutcome(stop, k, [float(v) for v in p_region], truth.id if truth is not None else None,
                             t_start=dev.clock.now())
        self._on_cluster = []
        if truth is not None:
            self._on_cluster = [dev.truth.berries[b] for b in truth.berries if b not in dev.picked]
            out.mature_total = sum(b.mature for b in self._on_cluster)
            out.immature_total = sum(not b.mature for b in self._on_cluster)
        try:
            self._serve(out, p_region, q_scan, truth)
        finally:
            out.t_end = dev.clock.now()
        return out

    def _serve(self, out: ClusterOutcome, p_region, q_scan, truth) -> None:
        dev = self.dev
        if not self._move(q_scan, out):
            self._go("blocked", "the arm did not reach the scan pose")
            out.reason = "scan pose not reached"
            return
        self._go("arrived")
        t0 = dev.clock.now()
        look = local_look(dev.eye_camera, self.detectors.eye_in_hand, p_region)
        shape = look.cluster_near(p_region)
        if shape is None:
            self._go("nothing seen", f"no cluster near the region in {len(look.frames)} frames")
            shape, look = wrist_search(self.robot, lambda q: self._move(q, out), lambda: dev.arm.state().q,
                                       dev.eye_camera, self.detectors.eye_in_hand, p_region)
            if shape is None:
                out.perception_s += dev.clock.now() - t0
                out.reason = "not seen by the eye-in-hand camera"
                self._go("exhausted", "wrist search up to 40 deg found no cluster")
                return
        self._go("cluster seen")
        shape, views = side_looks(self.robot, lambda q: self._move(q, out, straight=True), lambda: dev.arm.state().q,
                                  dev.eye_camera, self.detectors.eye_in_hand, look, shape, self.settings.side_looks_deg)
        out.perception_s += dev.clock.now() - t0
        out.length_mm, out.width_mm = shape.length_m * 1000, shape.width_m * 1000
        if truth is not None:
            out.centroid_err_mm = float(np.linalg.norm(shape.centroid - truth.centroid) * 1000)
            out.axis_err_deg = float(np.degrees(axis_error_rad(shape.axis, truth.axis)))
        self._go("estimated", f"L {out.length_mm:.0f} mm, W {out.width_mm:.0f} mm from {1 + views} view(s)")
        plan, refused = plan_grasp_or_hanging(self.robot, shape.centroid, shape.axis, shape.length_m, shape.width_m,
                                              dev.arm.state().q, self.settings.standoff_m)
        as_hanging = f" (planned as hanging: the estimated axis was {refused.split(':')[0]})" if refused else ""
        if plan.admissibility is not None:
            out.beta_deg = float(np.degrees(plan.admissibility.beta_rad))
            out.gamma_deg = float(np.degrees(plan.admissibility.gamma_rad))
        if not plan.ok:
            out.reason = "; ".join(plan.reasons)
            self._go("rejected", out.reason)
            return
        self._go("planned", f"beta {out.beta_deg:.1f} deg, gamma {out.gamma_deg:.1f} deg{as_hanging}")
        t0 = dev.clock.now()
        arrived = self._move(plan.q_approach, None) and self.mover.straight(dev, plan.q_harvest)
        out.motion_s += dev.clock.now() - t0
        reached = np.linalg.norm(self.robot.fk(dev.arm.state().q)[:3, 3] - self.robot.fk(plan.q_harvest)[:3, 3])
        if not arrived or reached > APPROACH_TOL_M:
            out.outcome, out.reason = "failed", f"approach blocked ({reached * 1000:.0f} mm short)"
            self._go("blocked", out.reason)
        else:
            self._go("at harvest pose")
            previous = None
            for attempt in range(MAX_RECENTRES + 1):
                shift = self._grip(out, shape.width_m, may_recentre=attempt < MAX_RECENTRES)
                if shift is not None and previous is not None and shift * previous < 0:
                    shift = -previous / 2   # overshot: the cluster's centre lies between the last two TCPs
                if shift is None or not self._recentre(out, shift):
                    break
                previous = shift
        t0 = dev.clock.now()
        self.mover.straight(dev, plan.q_approach)
        self._move(q_scan, None)
        out.motion_s += dev.clock.now() - t0
        self._go("at scan pose")

    def _recentre(self, out: ClusterOutcome, shift_m: float) -> bool:
        """Fingers open, move the TCP `shift_m` along x_T (a short straight move)."""
        dev = self.dev
        t0 = dev.clock.now()
        q = dev.arm.state().q
        T = self.robot.fk(q)
        T[:3, 3] += shift_m * T[:3, 0]
        res = self.robot.ik(T, q0=q, mode="task")
        moved = res.position_error_m <= self.robot.model.ik.position_m and self.mover.straight(dev, np.array(res.q))
        out.motion_s += dev.clock.now() - t0
        if not moved:
            out.reason = f"no bilateral contact; re-centring {shift_m * 1000:+.0f} mm along x_T out of reach"
            self._go("blocked", out.reason)
            return False
        self._go("re-centred", f"TCP moved {shift_m * 1000:+.1f} mm along x_T")
        return True

    # -- the gripper -------------------------------------------------------------------------------
    def _grip(self, out: ClusterOutcome, width_m: float, may_recentre: bool = False) -> float | None:
        """One gripper cycle. Returns the x_T shift to try again with when only one finger
        found the cluster (planning.grasp.recentring_shift) and `may_recentre`, else None."""
        dev = self.dev
        grip_width_m = width_m if self.site.grip_width is None else self.site.grip_width.for_estimate(width_m)
        offset_ma = offset_for_width(self.sweep, grip_width_m) if self.sweep is not None else None
        params = controller_params(self.robot, self.site, offset_ma)
        ctl = GripperController(params)
        t0 = dev.clock.now()
        samples, onset = [], []
        positions = deque(maxlen=POSITION_WINDOW)

        def on_tick(s, cmd):
            positions.append(s.finger_position)
            if ctl.state == State.HARVEST and not onset:
                onset.append(s.t)
                self._go("contact", "bilateral contact confirmed")
            tr = ctl.trace
            samples.append((s.t, ctl.state.value, *(s.finger_current * 1000), *(np.asarray(tr.threshold[-1]) * 1000),
                            *np.asarray(tr.alpha[-1], float), float(np.max(cmd.band_velocity_m_s))))
            self.live.currents_ma = tuple(float(v) for v in s.finger_current * 1000)
            if len(samples) % 50 == 0:
                self.records.gripper_samples(out.stop, out.k, samples[-50:])
                self.on_update(self.live)

        count = dev.vision_count or (lambda: mature_in_view(dev.eye_camera, self.detectors.eye_in_hand))
        run_cycle(dev.gripper, dev.clock, ctl, count, GRIPPER_LIMIT_S, on_tick)
        self.records.gripper_samples(out.stop, out.k, samples[len(samples) // 50 * 50:])
        contact = bool(onset)
        termination = ctl.termination
        shift = None
        if not contact:
            out.outcome, out.reason = "failed", f"no bilateral contact ({termination})"
            if may_recentre and termination == "empty":
                # the contacted finger dithers about where it met the cluster
                shift = recentring_shift(ctl.contact, np.median(np.array(positions), axis=0),
                                         self.robot.model.gripper.opening_m, width_m)
            if shift is None:
                self._go("no contact", out.reason)
            else:
                self._go("off centre", f"finger {int(np.argmax(ctl.contact))} alone met the cluster")
        else:
            out.outcome, out.reason = "grasped", ""
            self._go("terminated", termination)
        self._open_fingers(params, ctl.mu)
        out.gripping_s += dev.clock.now() - t0
        self.records.attempt(out.stop, out.k, t0, dev.clock.now(), termination, contact,
                             [{"t": tr.t, "from": tr.source.value, "to": tr.target.value, "cause": tr.cause}
                              for tr in ctl.transitions])
        if contact:
            self._inspect(out)
            self._go("inspected", f"mature {out.mature_harvested}/{out.mature_total}, "
                                  f"immature detached {out.immature_detached}")
        return shift

    def _open_fingers(self, params, mu: np.ndarray) -> None:
        dev = self.dev
        dev.gripper.set_bands(np.zeros(2))
        end = dev.clock.now() + 2.0
        while dev.clock.now() < end:
            is_open = bool(np.all(dev.gripper.state().finger_position < 0.002))
            # asked once more when open: the simulated gripper hands back its berries then
            dev.gripper.set_fingers(np.zeros(2), mu + params.approach_current_offset_a)
            if is_open:
                break
            dev.clock.sleep_until(dev.clock.now() + 1.0 / params.rate_hz)

    def _inspect(self, out: ClusterOutcome) -> None:
        """What the gripper took (the simulator's net; on hardware the operator's count)."""
        dev = self.dev
        if out.truth_cluster is None or dev.truth is None:
            return
        # of the berries still on the cluster when it was served: a neighbour's grip may have
        # taken some before, which are neither in its totals nor this harvest's
        berries = self._on_cluster
        out.mature_harvested = sum(b.mature and b.id in dev.picked for b in berries)
        out.immature_detached = sum((not b.mature) and b.id in dev.picked for b in berries)
