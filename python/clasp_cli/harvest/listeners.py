"""What listens to a harvest flow: the simulator's truth scoring each served cluster, the
session records, the live display. None of them moves the robot or changes a decision."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..control.harvest import Outcome, Phase, Step
from ..perception.geometry import axis_error_rad
from .coverage import stop_coverage
from .flow import ClusterWork, HarvestFlow, Listener, StopWork
from .records import SessionRecords
from .summary import is_presented

TRUTH_MATCH_M = 0.08  # a candidate region within this of a true cluster presents that cluster
SAMPLES_PER_WRITE = 50  # gripper samples go to the records (and the display) a second at a time


def nearest_truth(truth, p: np.ndarray, exclude=()):
    """The simulator's cluster a point presents (within TRUTH_MATCH_M), for scoring only."""
    if truth is None:
        return None
    best = min(
        (c for c in truth.clusters if c.id not in exclude),
        key=lambda c: float(np.linalg.norm(c.centroid - p)),
        default=None,
    )
    return best if best is not None and np.linalg.norm(best.centroid - p) <= TRUTH_MATCH_M else None


class TruthScorer(Listener):
    """Each served cluster against the simulator's truth: which true cluster it presents (each
    at most once a stop), the estimate's errors, and the berries the grip took of those still
    on the cluster when it was served; at the end of a stop the robot finished, its coverage
    (harvest/coverage.py). Does nothing where the backend knows no truth."""

    def stop_opened(self, flow, dev) -> None:
        self.truth, self.used = dev.truth, set()
        self.cluster, self.on_cluster = None, []
        self.since = -np.inf  # what the arm met in the bush from then on is the next cluster's

    def cluster_started(self, flow, work: ClusterWork) -> None:
        self.cluster = nearest_truth(self.truth, work.region, self.used)
        self.on_cluster = []
        if self.cluster is None:
            return
        self.used.add(self.cluster.id)
        out = work.out
        out.truth_cluster = self.cluster.id
        # a neighbour's grip, or the arm brushing past, may have taken some berries before:
        # they are neither in its totals nor this harvest's
        gone = self.truth.picked | self.truth.canopy.shed.keys()
        self.on_cluster = [self.truth.berries[b] for b in self.cluster.berries if b not in gone]
        out.mature_total = sum(b.mature for b in self.on_cluster)
        out.immature_total = sum(not b.mature for b in self.on_cluster)

    def transition(self, flow, step: Step) -> None:
        if step.outcome is Outcome.ESTIMATED and self.cluster is not None:
            shape, out = flow.work.shape, flow.work.out
            out.centroid_err_mm = float(np.linalg.norm(shape.centroid - self.cluster.centroid) * 1000)
            out.axis_err_deg = float(np.degrees(axis_error_rad(shape.axis, self.cluster.axis)))

    def stop_closed(self, flow, stop: StopWork) -> None:
        # a stop cut short (a safe stop) leaves its candidates unserved, not missed
        if self.truth is not None and flow.machine.state == Phase.NEXT_STOP:
            stop.coverage = stop_coverage(self.truth, flow.reach, self.used)

    def cluster_ended(self, flow, work: ClusterWork) -> None:
        """The arm's contacts with the bush and the berries they knocked off since the last
        cluster ended: the moves to this one and its work."""
        if self.truth is None:
            return
        log, out, t = self.truth.canopy, work.out, work.out.t_end
        stretches = [c for c in log.since(self.since) if c.t_start <= t]
        out.arm_contacts = len(log.events(stretches))
        out.max_arm_contact_n = max((c.peak_n for c in stretches), default=0.0)
        shed = [self.truth.berries[b] for b, when in log.shed.items() if self.since < when <= t]
        out.collateral_mature = sum(b.mature for b in shed)
        out.collateral_immature = sum(not b.mature for b in shed)
        self.since = t

    def grip_ended(self, flow, work: ClusterWork, t_end: float) -> None:
        if not work.grip.contact or self.cluster is None:
            return
        picked = self.truth.picked
        work.out.mature_harvested = sum(b.mature and b.id in picked for b in self.on_cluster)
        work.out.immature_detached = sum((not b.mature) and b.id in picked for b in self.on_cluster)


class Recorder(Listener):
    """Every transition, stop, cluster, attempt and gripper sample into session.db as it happens."""

    def __init__(self, records: SessionRecords):
        self.records = records
        self.samples: list[tuple] = []

    def transition(self, flow: HarvestFlow, step: Step) -> None:
        sw = flow.stop_work
        self.records.transition(
            step.t, sw.stop if sw else 0, flow.k, step.source.value, step.target.value, step.outcome.value, step.cause
        )
        if step.source == Phase.GLOBAL_SCAN and step.outcome is Outcome.NO_CANDIDATES:
            self.records.stop(sw.stop, sw.t_start, step.t, len(sw.scan.detections), 0, 0, [])
        elif step.source == Phase.SELECT:  # planned; the stop's end is written when it is done with
            self._stop_row(sw, None)
        elif step.outcome is Outcome.NONE_LEFT:
            self._stop_row(sw, step.t)

    def _stop_row(self, sw, t_end: float | None) -> None:
        self.records.stop(
            sw.stop,
            sw.t_start,
            t_end,
            len(sw.scan.detections),
            len(sw.regions),
            len(sw.scans),
            [{"candidate": r.candidate, "reason": r.reason} for r in sw.rejected],
        )

    def gripper_tick(self, flow, work, s, cmd) -> None:
        ctl = work.grip.ctl
        tr = ctl.trace
        self.samples.append(
            (
                s.t,
                ctl.state.value,
                *(s.finger_current * 1000),
                *(np.asarray(tr.threshold[-1]) * 1000),
                *np.asarray(tr.alpha[-1], float),
                float(np.max(cmd.band_velocity_m_s)),
            )
        )
        if len(self.samples) == SAMPLES_PER_WRITE:
            self.records.gripper_samples(work.stop, work.k, self.samples)
            self.samples = []

    def grip_ended(self, flow, work: ClusterWork, t_end: float) -> None:
        self.records.gripper_samples(work.stop, work.k, self.samples)
        self.samples = []
        grip = work.grip
        self.records.attempt(
            work.stop,
            work.k,
            grip.t0,
            t_end,
            grip.ctl.ended_by,
            grip.contact,
            [
                {"t": tr.t, "from": tr.source.value, "to": tr.target.value, "cause": tr.cause}
                for tr in grip.ctl.transitions
            ],
        )

    def cluster_ended(self, flow, work: ClusterWork) -> None:
        self.records.cluster(work.stop, work.k, work.out.row())

    def stop_closed(self, flow, stop: StopWork) -> None:
        if stop.coverage is not None:
            self.records.coverage(stop.stop, stop.coverage.row())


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


class LiveDisplay(Listener):
    def __init__(self, live: Live, on_update: Callable[[Live], None] = lambda live: None):
        self.live, self.on_update = live, on_update
        self.ticks = 0

    def stop_opened(self, flow, dev) -> None:
        self.live.stop = dev.stop

    def transition(self, flow, step: Step) -> None:
        if step.source == Phase.GLOBAL_SCAN and step.target != Phase.SAFE_STOP:  # a scan that ended
            self.live.detections = len(flow.stop_work.scan.detections)
        elif step.source == Phase.SELECT:
            self.live.clusters_at_stop = len(flow.stop_work.scans)
        self.live.state = step.target.value
        self.on_update(self.live)

    def cluster_started(self, flow, work) -> None:
        self.live.cluster = work.k + 1

    def gripper_tick(self, flow, work, s, cmd) -> None:
        self.live.currents_ma = tuple(float(v) for v in s.finger_current * 1000)
        self.ticks += 1
        if self.ticks % SAMPLES_PER_WRITE == 0:
            self.on_update(self.live)

    def grip_ended(self, flow, work, t_end) -> None:
        self.ticks = 0

    def cluster_ended(self, flow, work) -> None:
        done = flow.clusters
        self.live.presented = sum(is_presented(c.truth_cluster, flow.backend.has_truth) for c in done)
        self.live.grasped = sum(c.outcome == "grasped" for c in done)
        self.live.harvested = sum(c.mature_harvested for c in done)
        self.on_update(self.live)
