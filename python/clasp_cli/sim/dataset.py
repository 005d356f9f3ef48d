"""YOLO-format detection datasets rendered from simulated stops (`clasp sim dataset`).

Classes in the real dataset's order: 0 immature (semi-mature merged in, SPEC 4), 1 mature.
Images of one stop go to one split, so that no split sees another's bushes. The folder is
written under a temporary name and renamed when complete: it is whole or absent.
"""

from __future__ import annotations

import json
import math
import os
import shutil
from pathlib import Path
from typing import Callable

import mujoco
import numpy as np
from PIL import Image

from ..errors import InputError
from ..robot import Robot
from ..site import Site
from ..transforms import look_at
from .adapters import SimCamera
from .mjcf import CV_TO_MJ, quat_wxyz
from .snapshot import scan_configuration
from .world import SimWorld

CLASSES = ("immature", "mature")
SPLITS = ("train", "val", "test")
VIEWS_PER_STOP = 4  # one global view and three eye-in-hand views share each world
CAMERAS = ("global", "eye_in_hand")
MAX_STOPS_FACTOR = 10
ATTEMPTS_PER_CLUSTER = 3
GLOBAL_JITTER_M = 0.06
GLOBAL_JITTER_TARGET_M = 0.15


def yolo_lines(labels, width: int, height: int) -> list[str]:
    out = []
    for lab in labels:
        x0, y0, x1, y1 = lab.box
        w, h = (x1 - x0 + 1) / width, (y1 - y0 + 1) / height
        cx, cy = (x0 + x1 + 1) / 2 / width, (y0 + y1 + 1) / 2 / height
        out.append(f"{int(lab.mature)} {cx:.6f} {cy:.6f} {w:.6f} {h:.6f}")
    return out


def _split_of_stop(k: int, n_stops: int, fractions) -> str:
    edges = np.cumsum(fractions) * n_stops
    return SPLITS[int(np.searchsorted(edges, k, side="right"))] if k < n_stops else SPLITS[-1]


def _views(robot: Robot, world: SimWorld, rng: np.random.Generator, cameras=CAMERAS):
    """(camera, configuration or None) for the views of one stop: the global camera from a
    jittered mount, then eye-in-hand views before random clusters at random stand-offs and
    yaw/pitch offsets (up to 40 deg, as the wrist search of SPEC 5.1 does). With the eye-in-hand
    camera alone, all VIEWS_PER_STOP views are its own."""
    if "global" in cameras:
        yield "global", None
    if "eye_in_hand" not in cameras:
        return
    wanted = VIEWS_PER_STOP - ("global" in cameras)
    clusters = list(world.field.clusters)
    rng.shuffle(clusters)
    made = 0
    for c in clusters:
        for _ in range(ATTEMPTS_PER_CLUSTER):
            if made == wanted:
                return
            q = scan_configuration(
                robot,
                c.centroid,
                standoff_m=float(rng.uniform(0.08, 0.40)),
                yaw_rad=math.radians(rng.uniform(-40, 40)),
                pitch_rad=math.radians(rng.uniform(-25, 25)),
            )
            if q is not None:
                made += 1
                yield "eye_in_hand", q
                break


def _jitter_global(world: SimWorld, site: Site, rng: np.random.Generator) -> None:
    T = site.global_camera.T
    target = T[:3, 3] + T[:3, 2] * 1.4 + rng.normal(0, GLOBAL_JITTER_TARGET_M, 3)
    Tj = look_at(T[:3, 3] + rng.normal(0, GLOBAL_JITTER_M, 3), target)
    cam = world.model.camera("global").id
    world.model.cam_pos[cam] = Tj[:3, 3]
    world.model.cam_quat[cam] = quat_wxyz(Tj[:3, :3] @ CV_TO_MJ)
    mujoco.mj_forward(world.model, world.data)


def write_dataset(
    robot: Robot,
    site: Site,
    images: int,
    seed: int,
    out: Path,
    imgsz: int,
    split=(0.7, 0.2, 0.1),
    progress: Callable[[int, int], None] | None = None,
    cameras=CAMERAS,
) -> dict:
    """Render `images` labelled images from `cameras` into `out` (which must not exist yet)."""
    out = Path(out)
    cameras = tuple(cameras)
    if not cameras or set(cameras) - set(CAMERAS):
        raise InputError(f"cameras must be among {', '.join(CAMERAS)}, got {', '.join(cameras) or 'none'}")
    if out.exists():
        raise InputError(f"{out} already exists: give a new folder (a dataset is written whole or not at all)")
    if images < 1:
        raise InputError("--images must be at least 1")
    if abs(sum(split) - 1) > 1e-6 or min(split) < 0:
        raise InputError(f"split fractions must be non-negative and add up to 1, got {split}")
    tmp = out.with_name(f".{out.name}.partial-{os.getpid()}")
    if tmp.exists():
        shutil.rmtree(tmp)
    for s in SPLITS:
        (tmp / "images" / s).mkdir(parents=True)
        (tmp / "labels" / s).mkdir(parents=True)
    rng = np.random.default_rng([seed, 0xDA7A])
    # Stops are assigned to splits by their index; where scan poses fail, a stop yields fewer
    # views and more stops are drawn, up to MAX_STOPS_FACTOR times the planned number.
    n_stops = math.ceil(images / VIEWS_PER_STOP)
    counts = {s: {"images": 0, "immature": 0, "mature": 0} for s in SPLITS}
    made = 0
    try:
        k = 0
        while made < images:
            if k >= MAX_STOPS_FACTOR * n_stops:
                raise InputError(f"only {made} of {images} views could be posed at site {site.name}")
            world = SimWorld(robot, site, seed, stop=1000 + k)  # stops apart from `clasp sim field`'s
            split_name = _split_of_stop(made * n_stops // images, n_stops, split)
            for view, q in _views(robot, world, rng, cameras):
                if made >= images:
                    break
                if view == "global":
                    _jitter_global(world, site, rng)
                else:
                    world.set_configuration(q)
                model = world.global_model if view == "global" else world.eye_model
                cam = SimCamera(world, view, seed=made, scale=imgsz / model.intrinsics.width)
                try:
                    frame = cam.renderer.grab(cam.rng, with_depth=False)
                finally:
                    cam.close()
                stem = f"{site.name}_{seed}_{k:04d}_{view}_{made:05d}"
                Image.fromarray(frame.rgb).save(tmp / "images" / split_name / f"{stem}.jpg", quality=92)
                lines = yolo_lines(frame.extra["labels"], frame.intrinsics.width, frame.intrinsics.height)
                (tmp / "labels" / split_name / f"{stem}.txt").write_text("\n".join(lines) + ("\n" if lines else ""))
                c = counts[split_name]
                c["images"] += 1
                c["mature"] += sum(lab.mature for lab in frame.extra["labels"])
                c["immature"] += sum(not lab.mature for lab in frame.extra["labels"])
                made += 1
                if progress:
                    progress(made, images)
            k += 1
        (tmp / "data.yaml").write_text(
            f"# rendered by `clasp sim dataset --site {site.name} --images {images} --seed {seed} --imgsz {imgsz}"
            f" --cameras {','.join(cameras)}`\n"
            f"path: {out.resolve()}\ntrain: images/train\nval: images/val\ntest: images/test\n"
            f"names:\n  0: immature\n  1: mature\n"
        )
        summary = {
            "site": site.name,
            "seed": seed,
            "images": made,
            "imgsz": imgsz,
            "cameras": list(cameras),
            "classes": list(CLASSES),
            "splits": counts,
            "out": str(out),
        }
        (tmp / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
        tmp.rename(out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return summary
