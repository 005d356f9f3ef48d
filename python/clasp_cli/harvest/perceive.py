"""`clasp perceive`: the perception and planning stages alone on simulated stops (no
harvesting), scored against the simulator's ground truth."""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from ..control.harvest import PERCEPTION_TABLE, Outcome, Phase
from ..devices.ports import Stops
from ..perception.canopy_map import OCCUPIED, UNKNOWN
from ..perception.detections import CameraDetectors
from ..perception.geometry import axis_error_rad
from ..perception.global_stage import candidate_recall
from ..perception.ply import write_ply
from ..robot import Robot
from ..site import Site
from .flow import ClusterWork, HarvestFlow, HarvestSettings, Listener
from .listeners import nearest_truth
from .scanning import SIDE_LOOK_YAW_DEG

CORRIDOR_M = 0.06  # about the gripper's half width: the space the insertion sweeps
CORRIDOR_BACK_M = 0.1  # behind the approach pose: the wrist and forearm's last stretch


@dataclass
class ScanResult:
    stop: int
    k: int
    region: list
    truth_cluster: int | None
    seen: bool
    centroid_err_mm: float | None = None
    depth_err_mm: float | None = None  # signed, along the horizontal from the base: + beyond the cluster
    axis_err_deg: float | None = None
    width_err_mm: float | None = None  # signed: + wider than the cluster
    planned: bool = False
    as_hanging: bool = False  # planned for a hanging axis, the estimate's refused
    reasons: tuple = ()
    ply: str | None = None
    # the stop's canopy map in the cluster's approach corridor against the bush's truth (voxels)
    map_occupied: int = 0  # the map's occupied voxels there
    map_true: int = 0  # voxels the bush really fills there
    map_hits: int = 0  # both
    map_true_unknown: int = 0  # truly filled, unknown to the map


@dataclass
class PerceiveResult:
    scans: list[ScanResult] = field(default_factory=list)
    visible_global: int = 0
    recall: list[float] = field(default_factory=list)
    candidates: int = 0  # the global stage's candidate regions, over the stops
    candidates_on_clusters: int = 0  # of them, those a true cluster lies near (listeners.TRUTH_MATCH_M)
    rejected_scans: Counter = field(default_factory=Counter)
    figure_inputs: list = field(default_factory=list)  # (frame, detections, cloud, shape, truth) per seen scan


def _quantile(v, q):
    v = [x for x in v if x is not None]
    return float(np.percentile(v, q)) if v else None


class PerceptionScorer(Listener):
    """Each stop's candidate recall and each scanned cluster's estimate and plan against the
    simulator's truth; the clusters' clouds written as PLY files under `out`."""

    def __init__(self, out: Path, on_stop: Callable[[int], None]):
        self.res, self.out, self.on_stop = PerceiveResult(), out, on_stop

    def stop_opened(self, flow, dev) -> None:
        self.truth = dev.truth

    def transition(self, flow, step) -> None:
        if step.source == Phase.GLOBAL_SCAN and step.target != Phase.SAFE_STOP:  # a scan that ended
            self._recall(flow, flow.stop_work.scan)
        elif step.source == Phase.SELECT:
            self.res.rejected_scans.update(r.reason.split(" (")[0] for r in flow.stop_work.rejected)
        elif step.outcome is Outcome.ESTIMATED:
            self._errors(flow.work)
        elif step.source == Phase.PLAN_GRASP:
            self._planned(flow, flow.work)

    def _recall(self, flow, scan) -> None:
        visible = self.truth.visible(scan.frame)
        # the global stage looks where the gripper can reach (harvest.scanning.global_scan)
        truth_visible = [
            c.centroid
            for c in self.truth.clusters
            if visible.get(c.id)
            and any(self.truth.berries[b].mature for b in c.berries)
            and flow.reach.contains(c.centroid)[0]
        ]
        self.res.visible_global += len(truth_visible)
        # a candidate on no cluster sends the arm into the bush for nothing (docs/perception.md)
        self.res.candidates += len(scan.candidates)
        self.res.candidates_on_clusters += sum(nearest_truth(self.truth, c.p_base) is not None for c in scan.candidates)
        if truth_visible:
            self.res.recall.append((candidate_recall(scan.candidates, truth_visible), len(truth_visible)))

    def cluster_started(self, flow, work: ClusterWork) -> None:
        matched = nearest_truth(self.truth, work.region)
        self.scan = ScanResult(
            work.stop, work.k, [float(v) for v in work.region], matched.id if matched else None, False
        )

    def _errors(self, work: ClusterWork) -> None:
        r, shape = self.scan, work.shape
        self.near = near = min(self.truth.clusters, key=lambda c: float(np.linalg.norm(c.centroid - shape.centroid)))
        r.centroid_err_mm = float(np.linalg.norm(shape.centroid - near.centroid) * 1000)
        radial = np.array([near.centroid[0], near.centroid[1], 0.0])
        r.depth_err_mm = float((shape.centroid - near.centroid) @ radial / np.linalg.norm(radial) * 1000)
        r.axis_err_deg = float(np.degrees(axis_error_rad(shape.axis, near.axis)))
        r.width_err_mm = float((shape.width_m - near.width_m) * 1000)

    def _planned(self, flow, work: ClusterWork) -> None:
        r, plan, look, shape = self.scan, work.plan, work.look, work.shape
        r.planned, r.reasons = plan.ok, tuple(x.split(" (")[0].split(":")[0] for x in plan.reasons)
        r.as_hanging = work.refused is not None
        track = look.track_near(shape.centroid)
        cloud = np.vstack([c.centres for c in track.seen]) if track else np.zeros((0, 3))
        self._map_in_corridor(flow.stop_work.canopy_map, plan.T_harvest, shape, flow.settings.standoff_m)
        r.ply = f"clouds/stop{r.stop}_scan{r.k}.ply"
        write_ply(self.out / r.ply, cloud)
        self.res.figure_inputs.append((look.frames[-1], look.detections[-1], cloud, shape, self.near))

    def _map_in_corridor(self, cmap, T_harvest, shape, standoff_m: float) -> None:
        """The map's voxels within CORRIDOR_M of the straight insertion to the harvest pose
        (from CORRIDOR_BACK_M behind the approach pose), the cluster itself left out, against
        what the bush fills: a voxel is truly filled when the bush comes within half a voxel of
        its centre."""
        z, end = T_harvest[:3, 2], T_harvest[:3, 3]
        start = end - (standoff_m + CORRIDOR_BACK_M) * z
        low = np.minimum(start, end) - CORRIDOR_M
        high = np.maximum(start, end) + CORRIDOR_M
        ijk = np.stack(
            np.meshgrid(*[np.arange(a, b + 1) for a, b in zip(*(cmap.index(np.array([low, high]))[0]))], indexing="ij"),
            axis=-1,
        ).reshape(-1, 3)
        ijk = ijk[np.all((ijk >= 0) & (ijk < cmap.n), axis=1)]
        c = cmap.centres(ijk)
        d = c - start
        t = np.clip(d @ (end - start) / ((end - start) @ (end - start)), 0.0, 1.0)
        near = np.linalg.norm(d - t[:, None] * (end - start), axis=1) <= CORRIDOR_M
        near &= np.linalg.norm(c - shape.centroid, axis=1) > max(shape.length_m, shape.width_m) / 2 + 0.03
        c, ijk = c[near], ijk[near]
        state = cmap.states()[ijk[:, 0], ijk[:, 1], ijk[:, 2]]
        true = self.truth.occupied(c, cmap.voxel_m / 2)
        mapped = state == OCCUPIED
        r = self.scan
        r.map_occupied, r.map_true = int(mapped.sum()), int(true.sum())
        r.map_hits, r.map_true_unknown = int((mapped & true).sum()), int((true & (state == UNKNOWN)).sum())

    def cluster_ended(self, flow, work: ClusterWork) -> None:
        self.scan.seen = work.shape is not None
        self.res.scans.append(self.scan)

    def stop_closed(self, flow, stop) -> None:
        self.on_stop(stop.stop)


def perceive(
    robot: Robot,
    site: Site,
    backend: Stops,
    detectors: CameraDetectors,
    stops: int,
    out: Path,
    on_stop: Callable[[int], None] = lambda k: None,
    side_looks_deg=SIDE_LOOK_YAW_DEG,
    viewers: tuple[Listener, ...] = (),
) -> PerceiveResult:
    """The harvest's phases up to each cluster's grasp plan, on `stops` stops, scored; `viewers`
    listen too (the Rerun recording)."""
    scorer = PerceptionScorer(out, on_stop)
    HarvestFlow(
        robot,
        site,
        backend,
        detectors,
        HarvestSettings(stops=stops, side_looks_deg=side_looks_deg),
        [scorer, *viewers],
        PERCEPTION_TABLE,
    ).run()
    return scorer.res


def _map_figures(scans: list[ScanResult]) -> dict:
    """The canopy map in the approach corridors, pooled over the scans: of its occupied voxels,
    the share the bush fills (precision); of those the bush fills, the share it marks occupied
    (recall) and the share it knows nothing of (what no view reached)."""
    mapped, true = sum(s.map_occupied for s in scans), sum(s.map_true for s in scans)
    hits, unknown = sum(s.map_hits for s in scans), sum(s.map_true_unknown for s in scans)
    return {
        "map_occupied_precision": hits / mapped if mapped else None,
        "map_occupied_recall": hits / true if true else None,
        "map_true_unknown_frac": unknown / true if true else None,
    }


def perceive_summary(res: PerceiveResult) -> dict:
    matched = [s for s in res.scans if s.truth_cluster is not None]
    seen = [s for s in matched if s.seen]
    ce = [s.centroid_err_mm for s in seen]
    ae = [s.axis_err_deg for s in seen]
    we = [s.width_err_mm for s in seen]
    weights = sum(n for _, n in res.recall)
    rejected = Counter(res.rejected_scans)
    for s in seen:
        rejected.update(s.reasons)
    return {
        "clusters": len(matched),
        "visible_global": res.visible_global,
        "candidate_recall": sum(r * n for r, n in res.recall) / weights if weights else None,
        "candidate_precision": res.candidates_on_clusters / res.candidates if res.candidates else None,
        "local_detect_rate": len(seen) / len(matched) if matched else None,
        "centroid_err_mm_median": _quantile(ce, 50),
        "centroid_err_mm_p90": _quantile(ce, 90),
        "depth_err_mm_median": _quantile([s.depth_err_mm for s in seen], 50),
        "axis_err_deg_median": _quantile(ae, 50),
        "axis_err_deg_p90": _quantile(ae, 90),
        # the mean and spread set how far the grip may trust one look's width (the site's grip_width_mm)
        "width_err_mm_mean": float(np.mean(we)) if we else None,
        "width_err_mm_median": _quantile(we, 50),
        "width_err_mm_sd": float(np.std(we, ddof=1)) if len(we) > 1 else None,
        **_map_figures(seen),
        "planned": sum(s.planned for s in seen),
        "planned_as_hanging": sum(s.as_hanging for s in seen),
        "rejected": dict(rejected),
        "scans": [vars(s) for s in res.scans],
    }
