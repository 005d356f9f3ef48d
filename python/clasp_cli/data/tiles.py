"""`clasp detect tile`: a dataset's train and val images cut into overlapping square tiles at
the scale the model will see them, the test split left whole.

Why: Ultralytics resizes each image's long side to imgsz, so training small berries at 1280 px
costs a 1280 x 1280 canvas a sample. Tiles of `size` px keep the berries' pixel size while each
sample costs (size / 1280)^2 of that; the model, being convolutional, then runs on whole frames
at imgsz = scale x their width (`clasp detect eval --imgsz`). `scale` resizes the frames first
(bilinear, as the predictor's letterbox does), so that a camera whose berries are a few pixels
wide can be trained and run enlarged. A box cut by a tile edge is kept, clipped, when at least
`min_kept` of its area lies inside; a berry cut more than that is left unlabelled there, as an
annotator would leave a sliver. A wide view's tiles are mostly sky, ground and leaves without
berries; `keep_empty` keeps that share of the empty ones (drawn by `seed`), enough negatives
without spending the epoch on them.
"""

from __future__ import annotations

import json
import math
import os
import shutil
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml
from PIL import Image

from ..errors import InputError
from .dataset_import import IMAGE_SUFFIXES
from .labels import format_boxes, read_boxes

TILED_SPLITS = ("train", "val")


def tile_origins(length: int, size: int, overlap: int) -> list[int]:
    """Evenly spaced tile starts covering [0, length) with tiles of `size` overlapping by at
    least `overlap`; one tile (of the whole length) when it is no longer than `size`."""
    if length <= size:
        return [0]
    n = math.ceil((length - overlap) / (size - overlap))
    return [round(i * (length - size) / (n - 1)) for i in range(n)]


def crop_boxes(
    boxes: np.ndarray, classes: np.ndarray, x0: int, y0: int, w: int, h: int, min_kept: float
) -> tuple[np.ndarray, np.ndarray]:
    """The boxes inside the window (x0, y0, w, h), clipped and shifted into it."""
    clipped = np.column_stack(
        [
            np.clip(boxes[:, 0] - x0, 0, w),
            np.clip(boxes[:, 1] - y0, 0, h),
            np.clip(boxes[:, 2] - x0, 0, w),
            np.clip(boxes[:, 3] - y0, 0, h),
        ]
    )

    def area(b):
        return np.clip(b[:, 2] - b[:, 0], 0, None) * np.clip(b[:, 3] - b[:, 1], 0, None)

    full = area(boxes)
    keep = (full > 0) & (area(clipped) >= min_kept * np.where(full > 0, full, 1))
    return clipped[keep], classes[keep]


@dataclass
class TileReport:
    images: Counter = field(default_factory=Counter)  # per split
    tiles: Counter = field(default_factory=Counter)
    instances: Counter = field(default_factory=Counter)
    problems: list[str] = field(default_factory=list)


def _split_folders(src: Path) -> tuple[dict, dict[str, tuple[Path, Path]]]:
    """A dataset folder's data.yaml, and its (images, labels) folders per split."""
    if not (src / "data.yaml").is_file():
        raise InputError(f"{src}: no data.yaml (a `clasp detect import` or `clasp sim dataset` folder)")
    doc = yaml.safe_load((src / "data.yaml").read_text())
    root = Path(doc.get("path") or src)
    out = {}
    for split in ("train", "val", "test"):
        images = root / doc[split] if isinstance(doc.get(split), str) else None
        if images is not None and images.is_dir():
            out[split] = (images, images.parents[1] / "labels" / images.name)
    return doc, out


def _tile_split(
    images: Path,
    labels: Path,
    dest: Path,
    size: int,
    overlap: int,
    min_kept: float,
    scale: float,
    keep_empty: float,
    rng: np.random.Generator,
    split: str,
    rep: TileReport,
) -> None:
    files = sorted(p for p in images.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
    rep.images[split] += len(files)
    rep.tiles[split] += 0  # the split is listed even where nothing is written
    rep.instances[split] += 0
    for p in files:
        try:
            with Image.open(p) as im:
                rgb = im.convert("RGB")
        except Exception as exc:  # any decoder failure (Ultralytics' HEIF hook turns some into ImportError)
            rep.problems.append(f"{p}: not a readable image ({type(exc).__name__}); not tiled")
            continue
        if scale != 1:
            rgb = rgb.resize((round(rgb.width * scale), round(rgb.height * scale)), Image.BILINEAR)
        W, H = rgb.size
        try:
            boxes, classes = read_boxes(labels / f"{p.stem}.txt", W, H)
        except ValueError as exc:
            rep.problems.append(f"{labels / (p.stem + '.txt')}: unreadable label file ({exc}); not tiled")
            continue
        for y0 in tile_origins(H, size, overlap):
            for x0 in tile_origins(W, size, overlap):
                w, h = min(size, W), min(size, H)
                b, c = crop_boxes(boxes, classes, x0, y0, w, h, min_kept)
                if len(c) == 0 and rng.random() >= keep_empty:
                    continue
                stem = f"{p.stem}_t{x0}_{y0}"
                rgb.crop((x0, y0, x0 + w, y0 + h)).save(dest / "images" / split / f"{stem}.jpg", quality=95)
                (dest / "labels" / split / f"{stem}.txt").write_text(format_boxes(b, c, w, h))
                rep.tiles[split] += 1
                rep.instances[split] += len(c)


def tile_dataset(
    sources,
    out: Path,
    size: int = 320,
    overlap: int = 64,
    min_kept: float = 0.5,
    keep_empty: float = 1.0,
    seed: int = 0,
) -> TileReport:
    """Write `out` (which must not exist) from datasets given as (folder, scale) pairs. With one
    source its test split is copied whole (evaluate it at imgsz = scale x its width); with
    several, which may want different input sizes, each is evaluated on its own folder."""
    sources = [(Path(src), float(scale)) for src, scale in sources]
    out = Path(out)
    if not sources:
        raise InputError("give at least one dataset folder")
    if out.exists():
        raise InputError(f"{out} already exists: give a new folder")
    if not 0 <= overlap < size:
        raise InputError(f"--overlap must be at least 0 and below --size ({size}), got {overlap}")
    if not 0 < min_kept <= 1:
        raise InputError(f"--min-kept must be in (0, 1], got {min_kept}")
    if not 0 <= keep_empty <= 1:
        raise InputError(f"--keep-empty must be within [0, 1], got {keep_empty}")
    rng = np.random.default_rng([seed, 0x711E])
    for _, scale in sources:
        if not 0.1 <= scale <= 8:
            raise InputError(f"--scale must be within [0.1, 8], got {scale:g}")
    docs, folders = zip(*(_split_folders(src) for src, _ in sources))
    names = docs[0].get("names")
    for (src, _), doc in zip(sources[1:], docs[1:]):
        if doc.get("names") != names:
            raise InputError(f"{src}: its class names differ from {sources[0][0]}'s; datasets must share them")
    tmp = out.with_name(f".{out.name}.partial-{os.getpid()}")
    shutil.rmtree(tmp, ignore_errors=True)
    rep = TileReport()
    try:
        for split in ("train", "val", "test"):
            (tmp / "images" / split).mkdir(parents=True)
            (tmp / "labels" / split).mkdir(parents=True)
        for (_, scale), f in zip(sources, folders):
            for split in TILED_SPLITS:
                if split in f:
                    _tile_split(*f[split], tmp, size, overlap, min_kept, scale, keep_empty, rng, split, rep)
        if len(sources) == 1 and "test" in folders[0]:
            images, labels = folders[0]["test"]
            for p in sorted(p for p in images.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES):
                shutil.copyfile(p, tmp / "images" / "test" / p.name)
                if (labels / f"{p.stem}.txt").is_file():
                    shutil.copyfile(labels / f"{p.stem}.txt", tmp / "labels" / "test" / f"{p.stem}.txt")
                rep.images["test"] += 1
        described = ", ".join(f"{src} x{scale:g}" for src, scale in sources)
        doc = {"path": str(out.resolve()), "train": "images/train", "val": "images/val"}
        if rep.images.get("test"):
            doc["test"] = "images/test"
        (tmp / "data.yaml").write_text(
            f"# {size} px tiles (overlap {overlap}) of the train and val splits of {described} (frames scaled by "
            f"the factor first), by `clasp detect tile`"
            + ("; test whole" if "test" in doc else "")
            + "\n"
            + yaml.safe_dump({**doc, "names": names}, sort_keys=False)
        )
        (tmp / "tile_report.json").write_text(
            json.dumps(
                {
                    "sources": [{"folder": str(src), "scale": scale} for src, scale in sources],
                    "size": size,
                    "overlap": overlap,
                    "min_kept": min_kept,
                    "keep_empty": keep_empty,
                    "seed": seed,
                    **rep.__dict__,
                },
                indent=2,
            )
            + "\n"
        )
        tmp.rename(out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return rep
