"""`clasp detect import|augment|train|eval`: the detector's dataset from field images, its
training and its evaluation (docs/perception.md)."""

from __future__ import annotations

import contextlib
import sys
from pathlib import Path

import click

from .options import backend_option, json_option, open_backend, robot_option, run_outputs, seed_option, site_option
from .output import counted_progress, emit_json, stderr, stdout
from .sim import parse_split


@click.group("detect")
def detect_group():
    """The berry detector: data, training, evaluation (docs/perception.md)."""


@detect_group.command("import")
@click.argument("src", type=click.Path(exists=True))
@click.option("--out", type=click.Path(file_okay=False), required=True, help="The dataset folder to write.")
@click.option("--split", default=None, help="Make splits anew: train,val,test fractions (e.g. 0.70,0.20,0.10).")
@click.option("--seed", type=int, default=0, show_default=True, help="Seed of the new splits.")
@click.option("--strict", is_flag=True, help="Fail on any unusable image or label line instead of leaving it out.")
@click.option("--force", is_flag=True, help="Replace --out if it exists.")
@json_option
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
    summary = {
        "images": dict(rep.images),
        "instances": dict(rep.instances),
        "merged": dict(rep.merged),
        "problems": rep.problems,
        "out": str(out),
    }
    if as_json:
        emit_json(summary)
        return
    merged = ", ".join(f"{n} {k} merged into immature" for k, n in rep.merged.items())
    stdout.print(
        f"images: {', '.join(f'{s} {rep.images[s]}' for s in ('train', 'val', 'test'))}; instances: "
        f"immature {rep.instances['immature']}, mature {rep.instances['mature']}"
        + (f" ({merged})" if merged else "")
        + f"; {len(rep.problems)} problems"
    )


@detect_group.command("augment")
@click.argument("folder", type=click.Path(file_okay=False, exists=True))
@click.option("--copies", type=int, default=1, show_default=True, help="Variants per train image (1 doubles the set).")
@click.option("--seed", type=int, default=0, show_default=True)
@json_option
def augment_command(folder, copies, seed, as_json):
    """The published offline augmentation on the train split (exposure, gain, salt-and-pepper noise).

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


@detect_group.command("tile")
@click.argument("folders", nargs=-1, required=True, type=click.Path(file_okay=False, exists=True))
@click.option("--out", type=click.Path(file_okay=False), required=True, help="The tiled dataset folder to write.")
@click.option("--size", type=int, default=320, show_default=True, help="Tile side in pixels.")
@click.option("--overlap", type=int, default=64, show_default=True, help="Least overlap of neighbouring tiles (px).")
@click.option(
    "--min-kept",
    type=float,
    default=0.5,
    show_default=True,
    help="A box cut by a tile edge is kept when this share of its area is inside.",
)
@click.option(
    "--scale",
    default="1",
    show_default=True,
    help="Resize each folder's frames by this first, one factor or one per folder (comma-separated); "
    "the model then runs on them at imgsz = scale x frame width.",
)
@click.option(
    "--keep-empty",
    type=float,
    default=1.0,
    show_default=True,
    help="Share of the tiles without a box to keep (drawn by --seed).",
)
@click.option("--seed", type=int, default=0, show_default=True)
@json_option
def tile_command(folders, out, size, overlap, min_kept, scale, keep_empty, seed, as_json):
    """Train and val images of one or more datasets cut into square tiles at the scale the model
    will see them (one dataset's test split is kept whole; several are evaluated on their own).

    Trains small objects at a small imgsz: train with --imgsz SIZE, evaluate whole frames at
    scale x their width. Writes OUT/images/..., OUT/labels/..., OUT/data.yaml, OUT/tile_report.json.
    Example: clasp detect tile datasets/sim-eye datasets/sim-global --scale 1,2 --out datasets/sim-tiles
    """
    from ..data.tiles import tile_dataset
    from ..errors import InputError

    try:
        scales = [float(v) for v in scale.split(",")]
    except ValueError:
        raise InputError(f"--scale: numbers separated by commas, got {scale!r}") from None
    if len(scales) == 1:
        scales *= len(folders)
    if len(scales) != len(folders):
        raise InputError(f"--scale gives {len(scales)} factors for {len(folders)} folders")
    rep = tile_dataset(
        [(Path(f), s) for f, s in zip(folders, scales)], Path(out), size, overlap, min_kept, keep_empty, seed
    )
    for p in rep.problems:
        stderr.print(f"[yellow]skipped:[/] {p}")
    stderr.print(f"wrote {out}/data.yaml")
    if as_json:
        emit_json({**rep.__dict__, "out": str(out)})
        return
    stdout.print(
        "; ".join(
            f"{s}: {rep.images[s]} images" + (f" -> {rep.tiles[s]} tiles" if s in rep.tiles else " (whole)")
            for s in rep.images
        )
        + f"; {len(rep.problems)} problems"
    )


@detect_group.command("train", context_settings={"ignore_unknown_options": False})
@click.option("--data", type=click.Path(dir_okay=False), required=True, help="The dataset's data.yaml.")
@click.option("--model", default="yolo26n.yaml", show_default=True, help="A model definition (.yaml) or weights (.pt).")
@click.option("--imgsz", type=int, default=1280, show_default=True)
@click.option("--epochs", type=int, default=300, show_default=True)
@click.option("--device", default="cpu", show_default=True, help="cpu, or a GPU index such as 0.")
@click.option("--name", default="train", show_default=True, help="Run name under runs/detect/.")
@click.option("--set", "overrides", multiple=True, metavar="KEY=VALUE", help="Any Ultralytics train argument.")
def train_command(data, model, imgsz, epochs, device, name, overrides):
    """Train YOLO26n with the published recipe (docs/perception.md) (AdamW, cosine lr 1e-3 to 1e-5, patience 50, ...).

    Writes runs/detect/<name>/ (weights/best.pt, results.csv, args.yaml); progress on the terminal.
    Example: clasp detect train --data datasets/field/data.yaml --device 0 --set batch=16
    """
    from ..data.training import parse_overrides, train

    with contextlib.redirect_stdout(sys.stderr):  # progress on the terminal, as every command's
        folder = train(
            Path(data), model, name, device, {"imgsz": imgsz, "epochs": epochs, **parse_overrides(overrides)}
        )
    stderr.print(f"wrote {folder} (weights/best.pt)")


def model_run_options(command=None, model_required: bool = True):
    """What eval and predict share: the model, how it runs, where results go."""
    if command is None:
        return lambda c: model_run_options(c, model_required)
    for option in reversed(
        (
            click.option("--model", required=model_required, help="Weights (.pt) or an exported .onnx."),
            click.option("--imgsz", type=int, default=1280, show_default=True),
            click.option("--device", default="cpu", show_default=True),
            run_outputs,
        )
    ):
        command = option(command)
    return click.pass_context(command)


@detect_group.command("eval")
@click.option("--data", type=click.Path(dir_okay=False, exists=True), required=True)
@click.option("--split", default="test", show_default=True, type=click.Choice(["train", "val", "test"]))
@click.option(
    "--camera",
    type=click.Choice(["global", "eye_in_hand"]),
    default=None,
    help="Evaluate this camera's detector as the harvest runs it (the --site's weights, input size, "
    "confidence floor and slicing), streamed one image at a time; instead of --model and --imgsz.",
)
@site_option(help="The site whose detector --camera evaluates (calib/sites/<name>.yaml) or a site file.")
@model_run_options(model_required=False)
def eval_command(ctx, model, data, split, camera, site, imgsz, device, out, name, as_json):
    """The published table on a split: per class and all, P/R/F1 at max F1, mAP50, mAP50-95.

    Writes runs/detect-eval/<name>/eval.json, pr.png (without --camera), confusion.png.
    Examples: clasp detect eval --model models/berry-yolo26n.pt --data datasets/sim/data.yaml
              clasp detect eval --site tifton --camera global --data datasets/sim-global/data.yaml
    """
    from rich.table import Table

    from ..report.detect_figures import confusion_figure, pr_figure
    from .runs import new_run_dir, write_json

    if (camera is None) == (model is None):
        raise click.UsageError("give --model (with --imgsz) or --camera (the site's detector), one of them")
    if camera is not None:
        from ..data.camera_evaluation import evaluate_camera
        from ..site import load_site

        the_site = load_site(site)
        folder = new_run_dir("detect-eval", out, name or f"{the_site.name}-{camera}", ctx.params)
        with counted_progress(f"{camera} detector", "images", transient=True) as bar:
            task = bar.add_task("images", total=None)
            ev = evaluate_camera(
                the_site, camera, Path(data), split, lambda k, n: bar.update(task, completed=k, total=n)
            )
        title = f"{the_site.name} {camera} detector as the harvest runs it, on {split} (conf >= {ev['conf']})"
    else:
        from ..data.evaluation import evaluate

        folder = new_run_dir("detect-eval", out, name or Path(model).stem, ctx.params)
        with contextlib.redirect_stdout(sys.stderr):  # Ultralytics' progress bars: stdout is for --json
            ev = evaluate(model, Path(data), split, imgsz, device, folder / "ultralytics")
        title = f"{model} on {split} ({imgsz} px)"
    write_json(folder / "eval.json", ev)
    written = ["eval.json", "confusion.png"]
    if "pr_curves" in ev:
        pr_figure(folder / "pr.png", ev)
        written.insert(1, "pr.png")
    confusion_figure(folder / "confusion.png", ev)
    stderr.print(f"wrote {folder}/{', '.join(written)}")
    if as_json:
        emit_json({k: v for k, v in ev.items() if k != "pr_curves"} | {"out": str(folder)})
        return
    t = Table(title=title)
    for c in ("class", "images", "instances", "P", "R", "F1", "mAP50", "mAP50-95"):
        t.add_column(c, justify="right")
    for cls, row in ev["classes"].items():
        t.add_row(
            cls,
            str(row["images"]),
            str(row["instances"]),
            *(f"{row[k]:.3f}" for k in ("p", "r", "f1", "map50", "map50_95")),
        )
    stdout.print(t)
    if camera is not None:
        stdout.print(f"mature berries found at the floor: {ev['mature_recall_at_floor']:.3f}")


@detect_group.command("predict")
@click.argument("src", type=click.Path(exists=True), required=False)
@click.option(
    "--camera", type=click.Choice(["global", "eye_in_hand"]), default=None, help="Frames from a camera instead of SRC."
)
@backend_option(["sim", "hw"], help="The camera's: simulated (eye-in-hand posed before each cluster) or the robot's.")
@click.option("--frames", type=click.IntRange(1), default=4, show_default=True, help="Camera frames to grab.")
@site_option()
@seed_option
@click.option("--conf", type=float, default=0.25, show_default=True)
@robot_option
@model_run_options
def predict_command(
    ctx, src, camera, backend, frames, site, seed, conf, robot_file, model, imgsz, device, out, name, as_json
):
    """Boxes and per-class counts for an image, a folder of images or a camera's frames;
    annotated copies saved.

    Writes runs/detect-predict/<name>/ (annotated images, predictions.json; frames/ with the
    camera's raw frames).
    Examples: clasp detect predict datasets/field/images/test --model runs/detect/field/weights/best.pt
              clasp detect predict --camera eye_in_hand --frames 4 --model models/berry-yolo26n.onnx --imgsz 640
    """
    from PIL import Image

    from ..data.dataset_import import IMAGE_SUFFIXES
    from ..data.evaluation import predict
    from ..errors import InputError
    from .runs import new_run_dir, write_json

    if (src is None) == (camera is None):
        raise InputError("give SRC (an image or a folder) or --camera, not both or neither")
    folder = new_run_dir("detect-predict", out, name or camera or Path(src).stem, ctx.params)
    if camera:
        from ..robot import load_robot
        from ..site import load_site

        robot = load_robot(robot_file)
        grabbed = open_backend(backend, robot, load_site(site), seed=seed).frames(camera, frames)
        (folder / "frames").mkdir()

        def saved_frames():
            for k, frame in enumerate(grabbed):
                path = folder / "frames" / f"{camera}_{k:03d}.png"
                Image.fromarray(frame.rgb).save(path)
                yield path

        sources = saved_frames()
    else:
        path = Path(src)
        sources = sorted(p for p in path.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES) if path.is_dir() else [path]
        if not sources:
            raise InputError(f"{src}: no images")
    with contextlib.redirect_stdout(sys.stderr):
        rows = predict(model, sources, imgsz, conf, device, folder)
    write_json(folder / "predictions.json", rows)
    stderr.print(f"wrote {folder}/predictions.json and {len(rows)} annotated images")
    if as_json:
        emit_json({"images": rows, "out": str(folder)})
        return
    for r in rows:
        stdout.print(f"{Path(r['image']).name}: immature {r['counts']['immature']}, mature {r['counts']['mature']}")


@detect_group.command("export")
@click.option("--model", required=True, help="Weights (.pt).")
@click.option("--format", "fmt", type=click.Choice(["onnx"]), default="onnx", show_default=True)
@click.option("--imgsz", type=int, default=1280, show_default=True, help="The input size (the least one, --dynamic).")
@click.option("--dynamic", is_flag=True, help="Any input size (one file for cameras that run at different sizes).")
def export_command(model, fmt, imgsz, dynamic):
    """The model for ONNX Runtime (eval and predict take the .onnx as --model).

    Writes <model>.onnx beside the weights. Example: clasp detect export --model runs/detect/field/weights/best.pt
    """
    from ..data.evaluation import export_onnx

    with contextlib.redirect_stdout(sys.stderr):
        path = export_onnx(model, imgsz, dynamic)
    stderr.print(f"wrote {path}")
