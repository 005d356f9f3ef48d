"""The global camera's detector as the global stage could run it, compared in one run on the same
rendered frames: the whole frame at the site's global input size, the reach window at the frame's
scale (what the harvest does today), and SAHI's sliced inference (perception/sliced.py) over the
whole frame and over the window, each slice at the frame's scale. Accuracy against the
simulator's labels, counted over the berries whose box centre lies in the reach window (those
the harvest can use; boxes found outside it are left out for every method alike), and CPU time
per frame.

    .venv/bin/python bench/global_stage.py [--site tifton] [--seeds 1130:1137] [--slice 320]

Each seed gives its first stop's global frame (1280 x 720). mAP50 is over the boxes at or above
the global stage's confidence floor (the site's `detector.conf.global`): the ones the stage gets.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from clasp_cli.backends import BackendOptions, open_backend
from clasp_cli.data.streamed_metrics import StreamedMetrics
from clasp_cli.perception.detections import CLASSES
from clasp_cli.perception.detector_choice import camera_detector
from clasp_cli.perception.global_stage import reach_window
from clasp_cli.planning.reach import HarvestReach
from clasp_cli.robot import load_robot
from clasp_cli.site import load_site


def frames(site, seeds):
    """(rgb, reach window, label boxes as pixel edges, label classes) per seed's first stop."""
    robot = load_robot()
    reach = HarvestReach(robot)
    for seed in seeds:
        dev = open_backend("sim", robot, site, BackendOptions(seed=seed, labels=True)).open_stop(0)
        try:
            frame = dev.global_camera.grab()
        finally:
            dev.close()
        labels = frame.extra["labels"]
        boxes = np.array([[b.box[0], b.box[1], b.box[2] + 1, b.box[3] + 1] for b in labels], float).reshape(-1, 4)
        yield frame.rgb, reach_window(frame, reach.contains), boxes, np.array([int(b.mature) for b in labels])


def centred_in(boxes: np.ndarray, window) -> np.ndarray:
    x0, y0, x1, y1 = window
    cx, cy = (boxes[:, 0] + boxes[:, 2]) / 2, (boxes[:, 1] + boxes[:, 3]) / 2
    return (cx >= x0) & (cx <= x1 + 1) & (cy >= y0) & (cy <= y1 + 1)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--site", default="tifton")
    ap.add_argument("--seeds", default="1130:1137", help="first:last, inclusive")
    ap.add_argument("--slice", type=int, default=320, help="slice side in frame pixels")
    args = ap.parse_args()
    site = load_site(args.site)
    first, last = (int(v) for v in args.seeds.split(":"))
    settings = site.detector
    whole = camera_detector(settings, "global")
    sliced = camera_detector(
        type(settings)(settings.weights, settings.conf, settings.imgsz, {"global": args.slice}), "global", whole.model
    )
    methods = {
        f"whole frame, imgsz {settings.imgsz['global']}": (whole, False),
        "reach window, at the frame's scale (today)": (whole, True),
        f"sliced whole frame, {args.slice} px slices": (sliced, False),
        f"sliced reach window, {args.slice} px slices": (sliced, True),
    }
    floor = settings.conf["global"]
    metrics = {name: StreamedMetrics(floor) for name in methods}
    seconds = {name: [] for name in methods}  # (wall, CPU)
    labelled = 0
    for rgb, window, boxes, cls in frames(site, range(first, last + 1)):
        if window is None:
            continue
        keep = centred_in(boxes, window)
        labelled += int(keep.sum())
        for name, (detector, windowed) in methods.items():
            t, cpu = time.perf_counter(), time.process_time()
            xyxy, c, s = detector.boxes(rgb, window if windowed else None)
            seconds[name].append((time.perf_counter() - t, time.process_time() - cpu))
            mine = centred_in(xyxy, window)
            metrics[name].add(xyxy[mine], c[mine], s[mine], boxes[keep], cls[keep])
    print(
        f"{settings.weights.name}, {args.site} seeds {first}-{last}: {labelled} labelled berries in the reach "
        f"windows; boxes at conf >= {floor}; seconds per frame, median, wall and CPU (2 cores)"
    )
    mature = CLASSES.index("mature")
    for name in methods:
        row = metrics[name].result()["classes"]
        print(
            f"{name}: mAP50 {row['all']['map50']:.3f} (mature {row['mature']['map50']:.3f}), "
            f"P {row['all']['p']:.3f} R {row['all']['r']:.3f}, mature recall at the floor "
            f"{metrics[name].recall_at(floor, mature):.3f}, "
            "{:.2f} s wall, {:.2f} s CPU".format(*np.median(seconds[name], axis=0))
        )


if __name__ == "__main__":
    main()
