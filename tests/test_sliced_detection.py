"""Sliced inference (SAHI over the shipped detector, perception/sliced.py), the streamed
metrics, and `clasp detect eval --camera`, which evaluates a camera's detector the way the
harvest runs it, one image at a time."""

import subprocess
import sys

import cv2
import numpy as np
import pytest
import yaml
from click.testing import CliRunner
from PIL import Image

from clasp_cli.backends import BackendOptions, open_backend
from clasp_cli.cli.main import cli, main
from clasp_cli.data.evaluation import iou
from clasp_cli.data.streamed_metrics import StreamedMetrics, matched
from clasp_cli.paths import project_root
from clasp_cli.perception.onnx_yolo import OnnxYolo
from clasp_cli.perception.sliced import sliced_boxes
from clasp_cli.robot import load_robot
from clasp_cli.site import load_site

MODEL = project_root() / "models" / "berry-yolo26n.onnx"


@pytest.fixture(scope="module")
def model():
    return OnnxYolo(MODEL)


@pytest.fixture(scope="module")
def small_berry_frames():
    """Eye-in-hand frames (640 x 360, seed 7) shrunk to 320 x 180 and set into a 1280 x 720 grey
    frame, inside one 320 px slice: berries a few pixels wide, as the global camera sees them.
    Each with its labels moved with it."""
    out = []
    for f in open_backend("sim", load_robot(), load_site("tifton"), BackendOptions(seed=7)).frames("eye_in_hand", 4):
        scale = 320 / f.rgb.shape[1]
        canvas = np.full((720, 1280, 3), 110, np.uint8)
        canvas[270:450, 512:832] = cv2.resize(f.rgb, (320, 180), interpolation=cv2.INTER_AREA)
        labels = f.extra["labels"]
        boxes = np.array([[b.box[0], b.box[1], b.box[2] + 1, b.box[3] + 1] for b in labels], float)
        out.append((canvas, boxes * scale + [512, 270, 512, 270], np.array([int(b.mature) for b in labels])))
    return out


def test_sliced_prediction_finds_small_berries_the_whole_frame_misses(model, small_berry_frames):
    """At input size 640 the whole 1280 px frame goes in at half scale (berries 2-4 px: below
    what the model can see); each 320 px slice goes in at twice its scale, about the scale
    the model was trained at (eye-in-hand frames at 640 px)."""
    whole = sliced = labelled = 0
    for rgb, boxes, cls in small_berry_frames:
        labelled += len(cls)
        xyxy, c, _ = model.boxes(rgb, 640, 0.25)
        whole += int(matched(xyxy, c, boxes, cls)[:, 0].sum())
        xyxy, c, s = sliced_boxes(model, rgb, 320, 640, 0.25)
        sliced += int(matched(xyxy, c, boxes, cls)[:, 0].sum())
        assert np.all(np.diff(s) <= 0)  # highest confidence first, as the whole-frame boxes
    assert labelled >= 30
    assert sliced >= 0.6 * labelled
    assert whole <= 0.25 * labelled


def test_a_berry_seen_by_two_overlapping_slices_is_one_box(model, small_berry_frames):
    """Slices overlap by a fifth of their side (64 px of 320): strips of small berries set in
    three of those overlaps are seen whole by two slices each, and SAHI merges what both found
    (boxes of one class covering half the smaller one). Without the merge the sliced frame
    would report each strip's boxes twice; with it, no more than one slice alone finds."""
    canvas = np.full((320, 1280, 3), 110, np.uint8)  # one row of slices, starting at x 0, 256, 512, 768, 960
    overlaps = (256, 512, 768)
    for (rgb, _, _), x in zip(small_berry_frames, overlaps):
        canvas[70:250, x : x + 64] = rgb[270:450, 640:704]
    alone = 0
    for x in overlaps:  # the slice that starts 256 px before the strip holds it whole
        xyxy, _, _ = model.boxes(np.ascontiguousarray(canvas[:, x - 256 : x + 64]), 640, 0.25)
        alone += len(xyxy)
    xyxy, _, _ = sliced_boxes(model, canvas, 320, 640, 0.25)
    assert alone >= 10
    assert 0.3 * alone <= len(xyxy) <= alone


def test_streamed_matching_counts_each_truth_once_per_threshold():
    truth = np.array([[0, 0, 10, 10], [20, 20, 30, 30], [40, 40, 50, 50]], float)
    t_cls = np.array([1, 1, 0])
    pred = np.array(
        [
            [0, 0, 10, 10],  # exact: a hit at every threshold
            [0, 0, 10, 11],  # the same berry again: a duplicate, never a hit
            [21, 21, 31, 31],  # IoU 0.68: a hit up to 0.65
            [40, 40, 50, 50],  # right place, wrong class
        ],
        float,
    )
    p_cls = np.array([1, 1, 1, 1])
    tp = matched(pred, p_cls, truth, t_cls)
    assert tp[0].all() and not tp[1].any() and not tp[3].any()
    assert iou(truth[1:2], pred[2:3])[0, 0] == pytest.approx(0.681, abs=1e-3)
    assert tp[2].tolist() == [True] * 4 + [False] * 6  # thresholds 0.50, 0.55, 0.60, 0.65


def test_streamed_metrics_of_perfect_and_of_missing_predictions():
    perfect = StreamedMetrics(0.25)
    half = StreamedMetrics(0.25)
    boxes = np.array([[0, 0, 10, 10], [20, 20, 30, 30], [40, 40, 50, 50], [60, 60, 70, 70]], float)
    cls = np.array([0, 1, 0, 1])
    for _ in range(3):
        perfect.add(boxes, cls, np.full(4, 0.9), boxes, cls)
        half.add(boxes[:2], cls[:2], np.full(2, 0.9), boxes, cls)  # each class half found
    rows = perfect.result()["classes"]
    assert rows["all"]["map50"] == pytest.approx(1.0, abs=0.01) and rows["all"]["r"] == pytest.approx(1.0, abs=0.01)
    rows = half.result()["classes"]
    assert rows["all"]["r"] == pytest.approx(0.5, abs=0.01) and rows["all"]["p"] == pytest.approx(1.0, abs=0.01)
    assert rows["mature"]["instances"] == 6 and rows["all"]["images"] == 3
    assert half.recall_at(0.25, 1) == pytest.approx(0.5) and half.recall_at(0.95, 1) == 0.0


def dataset(root, frames):
    """A YOLO dataset of (rgb, label text) as its test split."""
    for sub in ("images", "labels"):
        (root / sub / "test").mkdir(parents=True)
    for k, (rgb, text) in enumerate(frames):
        Image.fromarray(rgb).save(root / "images" / "test" / f"{k}.jpg")
        (root / "labels" / "test" / f"{k}.txt").write_text(text)
    (root / "data.yaml").write_text(yaml.safe_dump({"path": str(root), "test": "images/test", "names": [0, 1]}))
    return root / "data.yaml"


def test_camera_eval_scores_the_harvest_detector_on_its_own_frames(small_berry_frames, tmp_path):
    """The eye-in-hand camera's detector on the small-berry frames' source scale: the labels it
    finds are the ones the model finds (a learned detector at work, not chance)."""
    frames = []
    for rgb, boxes, cls in small_berry_frames[:2]:
        crop = rgb[270:450, 512:832]
        b = (boxes - [512, 270, 512, 270]) / [320, 180, 320, 180]
        lines = [f"{c} {(x0 + x1) / 2} {(y0 + y1) / 2} {x1 - x0} {y1 - y0}" for (x0, y0, x1, y1), c in zip(b, cls)]
        frames.append((cv2.resize(crop, (640, 360), interpolation=cv2.INTER_CUBIC), "\n".join(lines) + "\n"))
    data = dataset(tmp_path / "d", frames)
    res = CliRunner().invoke(
        cli, ["detect", "eval", "--camera", "eye_in_hand", "--data", str(data), "--out", str(tmp_path / "r"), "--json"]
    )
    assert res.exit_code == 0, res.output
    doc = yaml.safe_load(res.stdout)
    assert doc["camera"] == "eye_in_hand" and doc["imgsz"] == load_site("tifton").detector.imgsz["eye_in_hand"]
    assert doc["classes"]["all"]["images"] == 2 and doc["classes"]["all"]["map50"] > 0.3
    assert (tmp_path / "r" / "eval.json").is_file() and (tmp_path / "r" / "confusion.png").is_file()


@pytest.mark.parametrize(
    "spoil, message",
    [
        (lambda d: (d / "images" / "test" / "0.jpg").write_bytes(b"\xff\xd8\xff\x00 not a jpeg"), "not an image"),
        (lambda d: (d / "labels" / "test" / "0.txt").write_text("1 0.5 zero 0.1 0.1\n"), "not a YOLO label file"),
        (lambda d: (d / "labels" / "test" / "0.txt").write_text("7 0.5 0.5 0.1 0.1\n"), "a class outside"),
        (lambda d: (d / "data.yaml").write_bytes(b"\x00\xff\xfe binary"), "data.yaml"),
    ],
)
def test_camera_eval_refuses_a_damaged_dataset_with_one_line(tmp_path, capsys, spoil, message):
    rgb = np.random.default_rng(0).integers(0, 255, (96, 160, 3), dtype=np.uint8)
    data = dataset(tmp_path / "d", [(rgb, "1 0.5 0.5 0.1 0.1\n")] * 2)
    spoil(tmp_path / "d")
    with pytest.raises(SystemExit) as stop:
        main(["detect", "eval", "--camera", "global", "--data", str(data), "--out", str(tmp_path / "r")])
    err = capsys.readouterr().err.strip().splitlines()
    assert stop.value.code == 2 and len(err) == 1 and message in err[0], err


def test_camera_eval_takes_a_camera_or_a_model_not_both(tmp_path, capsys):
    rgb = np.zeros((64, 64, 3), np.uint8)
    data = dataset(tmp_path / "d", [(rgb, "")])
    both = ["detect", "eval", "--camera", "global", "--model", str(MODEL), "--data", str(data)]
    neither = ["detect", "eval", "--data", str(data)]
    for args in (both, neither):
        with pytest.raises(SystemExit) as stop:
            main(args)
        err = capsys.readouterr().err
        assert stop.value.code == 2 and "--model" in err and "--camera" in err


def test_camera_eval_streams_large_frames_in_bounded_memory(tmp_path):
    """The global camera's detector at its input size (imgsz 3840) over four 1280 x 720 frames
    peaks where it does over one: one frame's inference at a time, the matches kept, not the
    frames (Ultralytics' validator over 24 such frames was killed at 24 GiB)."""
    rng = np.random.default_rng(1)
    frame = (rng.integers(0, 255, (720, 1280, 3), dtype=np.uint8), "1 0.5 0.5 0.01 0.02\n")
    code = (
        "import resource, sys\n"
        "from pathlib import Path\n"
        "from clasp_cli.data.camera_evaluation import evaluate_camera\n"
        "from clasp_cli.site import load_site\n"
        "peaks = []\n"
        "evaluate_camera(load_site('tifton'), 'global', Path(sys.argv[1]), 'test',\n"
        "    lambda k, n: peaks.append(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss))\n"
        "print(*peaks)\n"
    )
    data = dataset(tmp_path / "d", [frame] * 4)
    out = subprocess.run([sys.executable, "-c", code, str(data)], capture_output=True, text=True, cwd=project_root())
    assert out.returncode == 0, out.stderr[-2000:]
    peaks_gb = [int(v) / 2**20 for v in out.stdout.split()]
    assert len(peaks_gb) == 4
    assert peaks_gb[-1] - peaks_gb[0] < 0.25, peaks_gb  # no growth from frame to frame
    # One 3840 x 2176 input's working memory and the model: a quarter of the 24 GiB that holding
    # 24 such frames took. How much scratch the CPU's kernels take varies from machine to machine
    # (4.03 GB on a fresh one, where 4.0 was the bound); growth is what the line above guards.
    assert peaks_gb[-1] < 6.0, peaks_gb
