"""`clasp perceive`: the perception and planning stages alone on simulated stops (no
harvesting), scored against the simulator's ground truth."""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from ..perception.detections import CameraDetectors
from ..perception.geometry import axis_error_rad
from ..perception.global_stage import candidate_recall
from ..perception.ply import write_ply
from ..planning.grasp import plan_grasp_or_hanging
from ..planning.reach import HarvestReach
from ..planning.scan import plan_scans
from ..robot import Robot
from ..sim.render import cluster_visibility
from .arm_moves import ArmMover
from .loop import APPROACH_STANDOFF_M, nearest_truth
from .scanning import SIDE_LOOK_YAW_DEG, global_scan, local_look, side_looks, wrist_search


@dataclass
class ScanResult:
    stop: int
    k: int
    region: list
    truth_cluster: int | None
    seen: bool
    centroid_err_mm: float | None = None
    depth_err_mm: float | None = None    # signed, along the horizontal from the base: + beyond the cluster
    axis_err_deg: float | None = None
    width_err_mm: float | None = None    # signed: + wider than the cluster
    planned: bool = False
    as_hanging: bool = False             # planned for a hanging axis, the estimate's refused
    reasons: tuple = ()
    ply: str | None = None


@dataclass
class PerceiveResult:
    scans: list[ScanResult] = field(default_factory=list)
    visible_global: int = 0
    recall: list[float] = field(default_factory=list)
    rejected_scans: Counter = field(default_factory=Counter)
    figure_inputs: list = field(default_factory=list)   # (frame, detections, cloud, shape, truth) per seen scan


def _quantile(v, q):
    v = [x for x in v if x is not None]
    return float(np.percentile(v, q)) if v else None


def perceive(robot: Robot, backend, detectors: CameraDetectors, stops: int, out: Path,
             on_stop: Callable[[int], None] = lambda k: None, side_looks_deg=SIDE_LOOK_YAW_DEG) -> PerceiveResult:
    res = PerceiveResult()
    mover = ArmMover(robot)
    reach = HarvestReach(robot)
    for stop in range(stops):
        dev = backend.open_stop(stop)
        try:
            def move(q):
                mover.staged(dev, q)

            scan = global_scan(dev.global_camera, detectors.global_camera, reach)
            visible = cluster_visibility(dev.truth, scan.frame.extra["labels"])
            # the global stage looks where the gripper can reach (harvest.scanning.global_scan)
            truth_visible = [c.centroid for c in dev.truth.clusters
                             if visible.get(c.id) and any(dev.truth.berries[b].mature for b in c.berries)
                             and reach.contains(c.centroid)[0]]
            res.visible_global += len(truth_visible)
            if truth_visible:
                res.recall.append((candidate_recall(scan.candidates, truth_visible), len(truth_visible)))
            regions = [c.p_base for c in scan.candidates]
            scans, rejected, _ = plan_scans(robot, regions, dev.arm.state().q)
            res.rejected_scans.update(r.reason.split(" (")[0] for r in rejected)
            for k, sp in enumerate(scans):
                p = regions[sp.candidate]
                move(sp.q)
                look = local_look(dev.eye_camera, detectors.eye_in_hand, p)
                shape = look.cluster_near(p)
                if shape is None:
                    shape, look2 = wrist_search(robot, move, lambda: dev.arm.state().q, dev.eye_camera,
                                                detectors.eye_in_hand, p)
                    look = look2 or look
                if shape is not None:
                    shape, _ = side_looks(robot, lambda q: mover.straight(dev, q), lambda: dev.arm.state().q,
                                          dev.eye_camera, detectors.eye_in_hand, look, shape, side_looks_deg)
                matched = nearest_truth(dev.truth, p)
                r = ScanResult(stop, k, [float(v) for v in p], matched.id if matched else None, shape is not None)
                if shape is not None:
                    near = min(dev.truth.clusters, key=lambda c: float(np.linalg.norm(c.centroid - shape.centroid)))
                    r.centroid_err_mm = float(np.linalg.norm(shape.centroid - near.centroid) * 1000)
                    radial = np.array([near.centroid[0], near.centroid[1], 0.0])
                    r.depth_err_mm = float((shape.centroid - near.centroid) @ radial / np.linalg.norm(radial) * 1000)
                    r.axis_err_deg = float(np.degrees(axis_error_rad(shape.axis, near.axis)))
                    r.width_err_mm = float((shape.width_m - near.width_m) * 1000)
                    plan, refused = plan_grasp_or_hanging(robot, shape.centroid, shape.axis, shape.length_m,
                                                          shape.width_m, dev.arm.state().q, APPROACH_STANDOFF_M)
                    r.planned, r.reasons = plan.ok, tuple(x.split(" (")[0].split(":")[0] for x in plan.reasons)
                    r.as_hanging = refused is not None
                    track = look.track_near(shape.centroid)
                    cloud = np.vstack([c.centres for c in track.seen]) if track else np.zeros((0, 3))
                    r.ply = f"clouds/stop{stop}_scan{k}.ply"
                    write_ply(out / r.ply, cloud)
                    res.figure_inputs.append((look.frames[-1], look.detections[-1], cloud, shape, near))
                res.scans.append(r)
        finally:
            dev.close()
        on_stop(stop)
    return res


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
        "planned": sum(s.planned for s in seen),
        "planned_as_hanging": sum(s.as_hanging for s in seen),
        "rejected": dict(rejected),
        "scans": [vars(s) for s in res.scans],
    }
