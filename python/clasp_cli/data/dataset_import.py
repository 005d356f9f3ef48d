"""`clasp detect import`: a Roboflow export (YOLOv8 segmentation or detection txt, or COCO
segmentation JSON; a folder or a zip) to the detector's dataset (SPEC 4): polygons to
axis-aligned boxes, classes mapped by name (semi-mature merged into immature), images
auto-oriented by EXIF and shrunk to fit 1280 x 720 with the aspect kept, splits kept or made
anew, data.yaml written. Every image or label line that cannot be used is reported with its
file and line; nothing is dropped silently. The output appears whole or not at all.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
import zipfile
import zlib
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml
from PIL import Image, ImageOps

from ..config import read_yaml_mapping
from ..errors import InputError
from ..perception.detections import CLASSES

MERGED = {"semi-mature": "immature"}  # SPEC 4: visually ambiguous, counted as immature
SPLITS = ("train", "val", "test")
SPLIT_ALIASES = {"train": "train", "valid": "val", "val": "val", "test": "test"}
MAX_SIZE = (1280, 720)
IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png", ".bmp", ".webp")


def class_key(name: str) -> str:
    return name.strip().lower().replace("_", "-").replace(" ", "-").replace("semimature", "semi-mature")


@dataclass
class Item:
    image: Path
    split: str | None  # as exported (None: not split there)
    boxes: list[tuple[int, float, float, float, float]]  # class, cx, cy, w, h (normalised)
    sources: list[str] = field(default_factory=list)  # each box's class as the export named it


@dataclass
class ImportReport:
    images: Counter = field(default_factory=Counter)  # per split
    instances: Counter = field(default_factory=Counter)  # per class
    merged: Counter = field(default_factory=Counter)  # source name -> count
    problems: list[str] = field(default_factory=list)  # "file[:line]: why"


def _box(cls: int, xs, ys) -> tuple[int, float, float, float, float] | None:
    x0, x1 = float(np.clip(min(xs), 0, 1)), float(np.clip(max(xs), 0, 1))
    y0, y1 = float(np.clip(min(ys), 0, 1)), float(np.clip(max(ys), 0, 1))
    if x1 <= x0 or y1 <= y0:
        return None
    return cls, (x0 + x1) / 2, (y0 + y1) / 2, x1 - x0, y1 - y0


class ClassMap:
    """Source class ids or names to the detector's (what was merged is counted where the boxes
    are written: a box of an image left out is no instance)."""

    def __init__(self, names: dict[int, str]):
        self.map = {}
        for k, name in names.items():
            key = class_key(name)
            target = MERGED.get(key, key)
            if target in CLASSES:
                self.map[k] = (CLASSES.index(target), key)

    def __call__(self, k: int) -> int | None:
        return self.map[k][0] if k in self.map else None

    def source(self, k: int) -> str:
        return self.map[k][1]


def _yolo_items(root: Path, report: ImportReport) -> list[Item]:
    doc = read_yaml_mapping(root / "data.yaml", "dataset description")
    names = doc.get("names")
    if isinstance(names, list):
        names = dict(enumerate(names))
    if not isinstance(names, dict):
        raise InputError(f"{root}/data.yaml: no 'names' (a list or mapping of class names)")
    try:
        classes = ClassMap({int(k): str(v) for k, v in names.items()})
    except (TypeError, ValueError):
        raise InputError(f"{root}/data.yaml: 'names' keys must be class ids (integers), got {list(names)!r}") from None
    for name in sorted({str(n) for n in names.values() if class_key(str(n)) not in (*CLASSES, *MERGED)}):
        report.problems.append(
            f"{root}/data.yaml: class '{name}' is neither immature, semi-mature nor mature; its instances are left out"
        )
    items = []
    for images in sorted(p for p in root.rglob("images") if p.is_dir()):
        split = SPLIT_ALIASES.get(images.parent.name) if images.parent != root else None
        labels = images.parent / "labels"
        for img in sorted(p for p in images.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES):
            label = labels / (img.stem + ".txt")
            boxes, sources = [], []
            if label.is_file():
                try:
                    lines = label.read_text(encoding="utf-8").splitlines()
                except UnicodeDecodeError:
                    report.problems.append(f"{label}: not UTF-8 text; the image's boxes are left out")
                    lines = []
                for n, line in enumerate(lines, 1):
                    parts = line.split()
                    if not parts:
                        continue
                    try:
                        k, values = int(parts[0]), [float(v) for v in parts[1:]]
                        if len(values) == 4:  # a detection export: cx cy w h
                            cx, cy, w, h = values
                            if not (w > 0 and h > 0):  # a negative one would be flipped into a box
                                raise ValueError(f"width {w:g} and height {h:g} must be above 0")
                            xs, ys = [cx - w / 2, cx + w / 2], [cy - h / 2, cy + h / 2]
                        elif len(values) >= 6 and len(values) % 2 == 0:
                            xs, ys = values[0::2], values[1::2]
                        else:
                            raise ValueError(f"{len(values)} coordinates")
                        if not all(np.isfinite(values)):
                            raise ValueError("a coordinate is not finite")
                    except ValueError as exc:
                        report.problems.append(f"{label}:{n}: cannot parse '{line.strip()[:60]}' ({exc})")
                        continue
                    cls = classes(k)
                    if cls is None:
                        if k not in names:
                            report.problems.append(f"{label}:{n}: class id {k} is not in data.yaml")
                        continue
                    box = _box(cls, xs, ys)
                    if box is None:
                        report.problems.append(f"{label}:{n}: an empty box")
                        continue
                    boxes.append(box)
                    sources.append(classes.source(k))
            items.append(Item(img, split, boxes, sources))
    return items


def _coco_items(root: Path, report: ImportReport) -> list[Item]:
    items = []
    for ann_file in sorted(root.rglob("*.json")):
        try:
            doc = json.loads(ann_file.read_text())
            images = {im["id"]: im for im in doc["images"]}
            names = {c["id"]: c["name"] for c in doc["categories"]}
            annotations = doc.get("annotations", [])
        except (json.JSONDecodeError, KeyError, TypeError) as exc:
            report.problems.append(f"{ann_file}: not a COCO annotation file ({exc})")
            continue
        classes = ClassMap(names)
        split = SPLIT_ALIASES.get(ann_file.parent.name)
        per_image: dict[int, list] = {k: [] for k in images}
        per_image_sources: dict[int, list] = {k: [] for k in images}
        for n, a in enumerate(annotations):
            where = f"{ann_file}: annotations[{n}]"
            try:
                im = images[a["image_id"]]
                w, h = float(im["width"]), float(im["height"])
                if not (w > 0 and h > 0):
                    raise ValueError(f"image {im['id']} is {w:g} x {h:g} pixels")
                seg = a.get("segmentation")
                if isinstance(seg, list) and seg and isinstance(seg[0], list) and len(seg[0]) >= 6:
                    pts = np.concatenate([np.asarray(s, float) for s in seg])
                    xs, ys = pts[0::2] / w, pts[1::2] / h
                else:
                    x, y, bw, bh = (float(v) for v in a["bbox"])
                    xs, ys = [x / w, (x + bw) / w], [y / h, (y + bh) / h]
                cls = classes(int(a["category_id"]))
            except (KeyError, TypeError, ValueError) as exc:
                report.problems.append(f"{where}: cannot use it ({exc!r})")
                continue
            if cls is None:
                if a["category_id"] not in names:
                    report.problems.append(f"{where}: category {a['category_id']} is not defined")
                continue  # Roboflow's dataset-level category, or a class we do not detect
            box = _box(cls, xs, ys)
            if box is None:
                report.problems.append(f"{where}: an empty box")
                continue
            per_image[im["id"]].append(box)
            per_image_sources[im["id"]].append(classes.source(int(a["category_id"])))
        for k, im in images.items():
            image = _inside(root, ann_file.parent, im.get("file_name"))
            if image is None:
                report.problems.append(
                    f"{ann_file}: image {k}: file_name {im.get('file_name')!r} lies outside the export; left out"
                )
                continue
            items.append(Item(image, split, per_image[k], per_image_sources[k]))
    return items


def _inside(root: Path, folder: Path, name) -> Path | None:
    """`name` (a COCO file_name) as a path within the export, or None: an absolute or `../` one
    would pull any image on the machine into the dataset."""
    if not isinstance(name, str) or not name or Path(name).is_absolute():
        return None
    path = (folder / name).resolve()
    return path if path.is_relative_to(root.resolve()) else None


def _load_image(path: Path) -> Image.Image:
    """Auto-oriented by EXIF, RGB, shrunk to fit MAX_SIZE (never enlarged)."""
    with Image.open(path) as im:
        im.load()
        im = ImageOps.exif_transpose(im).convert("RGB")
    scale = min(MAX_SIZE[0] / im.width, MAX_SIZE[1] / im.height, 1.0)
    if scale < 1.0:
        im = im.resize((max(1, round(im.width * scale)), max(1, round(im.height * scale))), Image.LANCZOS)
    return im


def _assign_splits(items: list[Item], split: tuple[float, float, float] | None, seed: int) -> list[str]:
    if split is None:
        if any(it.split is None for it in items):
            raise InputError("the export has images outside train/valid/test folders: give --split to make splits")
        return [it.split for it in items]
    if len(split) != 3 or any(s < 0 for s in split) or abs(sum(split) - 1) > 1e-6:
        raise InputError(f"--split needs three fractions summing to 1 (train,val,test), got {split}")
    order = np.random.default_rng(seed).permutation(len(items))
    bounds = np.round(np.cumsum(split) * len(items)).astype(int)
    out = [""] * len(items)
    for rank, k in enumerate(order):
        out[k] = SPLITS[min(2, int(np.searchsorted(bounds, rank, side="right")))]
    return out


def import_dataset(
    src: Path,
    out: Path,
    split: tuple[float, float, float] | None = None,
    seed: int = 0,
    strict: bool = False,
    force: bool = False,
) -> ImportReport:
    src, out = Path(src), Path(out)
    if out.exists() and not force:
        raise InputError(f"{out} exists (--force replaces it)")
    report = ImportReport()
    with tempfile.TemporaryDirectory(prefix="clasp-import-") as unzip:
        root = src
        if src.is_file() and zipfile.is_zipfile(src):
            try:
                with zipfile.ZipFile(src) as z:
                    z.extractall(unzip)
            except (zipfile.BadZipFile, zlib.error, EOFError) as exc:  # a bad CRC, a truncated member
                raise InputError(f"{src}: a damaged zip file ({exc})") from None
            root = Path(unzip)
        elif not src.is_dir():
            raise InputError(f"{src}: neither a folder nor a zip file")
        yolo = next(iter(sorted(root.rglob("data.yaml"))), None)
        if yolo is not None:
            items = _yolo_items(yolo.parent, report)
        elif any(root.rglob("*.json")):
            items = _coco_items(root, report)
        else:
            raise InputError(f"{src}: no Roboflow export found (a YOLOv8 data.yaml or COCO *.json)")
        if not items:
            raise InputError(f"{src}: the export holds no images")
        splits = _assign_splits(items, split, seed)
        out.parent.mkdir(parents=True, exist_ok=True)
        staging = Path(tempfile.mkdtemp(prefix=f".{out.name}-", dir=out.parent))
        try:
            for s in SPLITS:
                (staging / "images" / s).mkdir(parents=True)
                (staging / "labels" / s).mkdir(parents=True)
            names: Counter = Counter()
            for it, s in zip(items, splits):
                try:
                    im = _load_image(it.image)
                except Exception as exc:  # a decoder's any failure (Ultralytics' HEIF hook turns some into ImportError)
                    report.problems.append(f"{it.image}: not a readable image ({type(exc).__name__}); left out")
                    continue
                stem = it.image.stem if names[it.image.stem] == 0 else f"{it.image.stem}_{names[it.image.stem]}"
                names[it.image.stem] += 1
                im.save(staging / "images" / s / f"{stem}.jpg", quality=95)
                (staging / "labels" / s / f"{stem}.txt").write_text(
                    "".join(f"{c} {cx:.6f} {cy:.6f} {w:.6f} {h:.6f}\n" for c, cx, cy, w, h in it.boxes)
                )
                report.images[s] += 1
                for (c, *_), source in zip(it.boxes, it.sources):  # what the dataset holds, as written
                    report.instances[CLASSES[c]] += 1
                    if source in MERGED:
                        report.merged[source] += 1
            if strict and report.problems:
                raise InputError(f"{len(report.problems)} problems (--strict): " + "; ".join(report.problems[:5]))
            (staging / "data.yaml").write_text(
                yaml.safe_dump(
                    {
                        "path": str(out.resolve()),
                        "train": "images/train",
                        "val": "images/val",
                        "test": "images/test",
                        "names": dict(enumerate(CLASSES)),
                    },
                    sort_keys=False,
                )
            )
            (staging / "import_report.json").write_text(
                json.dumps(
                    {
                        "source": str(src),
                        "images": dict(report.images),
                        "instances": dict(report.instances),
                        "merged": dict(report.merged),
                        "problems": report.problems,
                    },
                    indent=2,
                )
                + "\n"
            )
            if out.exists():
                shutil.rmtree(out)
            os.replace(staging, out)
        except BaseException:
            shutil.rmtree(staging, ignore_errors=True)
            raise
    return report
