"""`clasp detect import|augment`: the detector's dataset from field images (SPEC 4)."""

from __future__ import annotations

from pathlib import Path

import click

from .output import emit_json, stderr, stdout
from .sim import parse_split


@click.group("detect")
def detect_group():
    """The berry detector's data (SPEC 4)."""


@detect_group.command("import")
@click.argument("src", type=click.Path(exists=True))
@click.option("--out", type=click.Path(file_okay=False), required=True, help="The dataset folder to write.")
@click.option("--split", default=None, help="Make splits anew: train,val,test fractions (e.g. 0.70,0.20,0.10).")
@click.option("--seed", type=int, default=0, show_default=True, help="Seed of the new splits.")
@click.option("--strict", is_flag=True, help="Fail on any unusable image or label line instead of leaving it out.")
@click.option("--force", is_flag=True, help="Replace --out if it exists.")
@click.option("--json", "as_json", is_flag=True)
def import_command(src, out, split, seed, strict, force, as_json):
    """A Roboflow export (YOLOv8 txt or COCO JSON; folder or zip) to a detection dataset.

    Writes OUT/images/{train,val,test}, OUT/labels/..., OUT/data.yaml and OUT/import_report.json.
    Example: clasp detect import blueberries.v3i.yolov8.zip --out datasets/field --split 0.70,0.20,0.10
    """
    from ..data.dataset_import import import_dataset
    rep = import_dataset(Path(src), Path(out), parse_split(split) if split else None, seed, strict, force)
    for p in rep.problems:
        stderr.print(f"[yellow]left out:[/] {p}")
    stderr.print(f"wrote {out}/data.yaml")
    summary = {"images": dict(rep.images), "instances": dict(rep.instances), "merged": dict(rep.merged),
               "problems": rep.problems, "out": str(out)}
    if as_json:
        emit_json(summary)
        return
    merged = ", ".join(f"{n} {k} merged into immature" for k, n in rep.merged.items())
    stdout.print(f"images: {', '.join(f'{s} {rep.images[s]}' for s in ('train', 'val', 'test'))}; instances: "
                 f"immature {rep.instances['immature']}, mature {rep.instances['mature']}"
                 + (f" ({merged})" if merged else "") + f"; {len(rep.problems)} problems")


@detect_group.command("augment")
@click.argument("folder", type=click.Path(file_okay=False, exists=True))
@click.option("--copies", type=int, default=1, show_default=True, help="Variants per train image (1 doubles the set).")
@click.option("--seed", type=int, default=0, show_default=True)
@click.option("--json", "as_json", is_flag=True)
def augment_command(folder, copies, seed, as_json):
    """SPEC 4's offline augmentation on the train split (exposure, gain, salt-and-pepper noise).

    Writes FOLDER/images/train/*_augK.jpg with their labels.
    Example: clasp detect augment datasets/field
    """
    from ..data.augment import augment_dataset
    rep = augment_dataset(Path(folder), copies, seed)
    for p in rep.problems:
        stderr.print(f"[yellow]skipped:[/] {p}")
    if as_json:
        emit_json({"originals": rep.originals, "written": rep.written, "problems": rep.problems})
        return
    stdout.print(f"{rep.written} augmented images from {rep.originals} train images")
