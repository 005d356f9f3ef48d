"""The shipped detector (models/, SPEC 4) on simulated frames it was not trained on (seed 7; it
was trained on seed 1): it finds the berries the simulator's segmentation labels, on ONNX
Runtime and PyTorch alike, and the site wires it into perception per camera."""

import dataclasses
import json

import numpy as np
import pytest
from click.testing import CliRunner

from clasp_cli.backends import BackendOptions, open_backend
from clasp_cli.cli.main import cli
from clasp_cli.data.evaluation import iou
from clasp_cli.errors import InputError
from clasp_cli.paths import project_root
from clasp_cli.perception.detector_choice import camera_detectors
from clasp_cli.perception.onnx_yolo import OnnxYolo
from clasp_cli.perception.yolo import THREADS_ENV, ready_model
from clasp_cli.perception.yolo_detector import YoloDetector
from clasp_cli.robot import load_robot
from clasp_cli.site import load_site

MODELS = project_root() / "models"


@pytest.fixture(scope="module")
def eye_frames():
    return list(open_backend("sim", load_robot(), load_site("tifton"), BackendOptions(seed=7)).frames("eye_in_hand", 4))


def _matched(detections, labels, min_iou=0.5):
    """Labels (pixel-inclusive boxes) found by a detection of the same class, and detections
    that found one."""
    if not detections or not labels:
        return 0, 0
    t = np.array([lab.box for lab in labels], float) + [0, 0, 1, 1]
    p = np.array([d.box for d in detections], float) + [0, 0, 1, 1]
    same = np.array([[d.cls == int(lab.mature) for d in detections] for lab in labels])
    hit = (iou(t, p) >= min_iou) & same
    return int(hit.any(axis=1).sum()), int(hit.any(axis=0).sum())


@pytest.mark.parametrize("weights", ["berry-yolo26n.onnx", "berry-yolo26n.pt"])
def test_the_shipped_model_finds_the_labelled_berries(eye_frames, weights):
    det = YoloDetector(MODELS / weights, imgsz=load_site("tifton").detector.imgsz["eye_in_hand"])
    found = labelled = true_dets = n_dets = 0
    for frame in eye_frames:
        dets = det.detect(frame)
        h, w = frame.rgb.shape[:2]
        assert all(0 <= d.box[0] <= d.box[2] < w and 0 <= d.box[1] <= d.box[3] < h for d in dets)
        f, t = _matched(dets, frame.extra["labels"])
        found, labelled, true_dets, n_dets = (
            found + f,
            labelled + len(frame.extra["labels"]),
            true_dets + t,
            n_dets + len(dets),
        )
    assert labelled >= 10
    # A learned detector at work, not near chance: a colour-order slip (mature is blue, immature
    # green), a box off by its size or a wrong input size each drive class-aware matches towards
    # zero. Four frames vary, so the bar sits well below the test split's P 0.70 and R 0.67.
    assert found / labelled >= 0.4 and true_dets / max(n_dets, 1) >= 0.4


def test_the_site_gives_each_camera_its_input_size():
    site = load_site("tifton")
    dets = camera_detectors("yolo", site, seed=0)
    assert dets.global_camera.imgsz == site.detector.imgsz["global"] > dets.eye_in_hand.imgsz
    assert dets.eye_in_hand.weights == site.detector.weights
    assert dets.global_camera.weights == dets.eye_in_hand.weights  # one model, two input sizes
    # the reach windows change shape at every stop: ONNX Runtime's arena would keep the largest
    arenas = [
        d.model.session.get_session_options().enable_cpu_mem_arena for d in (dets.global_camera, dets.eye_in_hand)
    ]
    assert arenas == [False, True]


def test_missing_weights_are_one_clear_error(tmp_path):
    text = (project_root() / "calib/sites/tifton.yaml").read_text()
    site_file = tmp_path / "site.yaml"
    site_file.write_text(text.replace("models/berry-yolo26n.onnx", "models/nothing-here.onnx"))
    with pytest.raises(InputError, match="nothing-here.onnx: no such detector weights"):
        camera_detectors("yolo", load_site(site_file), seed=0)


def test_predict_from_the_simulated_eye_in_hand_camera(tmp_path):
    out = tmp_path / "p"
    res = CliRunner().invoke(
        cli,
        [
            "detect",
            "predict",
            "--camera",
            "eye_in_hand",
            "--frames",
            "2",
            "--seed",
            "7",
            "--model",
            str(MODELS / "berry-yolo26n.onnx"),
            "--imgsz",
            "640",
            "--out",
            str(out),
            "--json",
        ],
        catch_exceptions=False,
    )
    assert res.exit_code == 0, res.output
    rows = json.loads(res.stdout)["images"]
    assert len(rows) == 2 and sum(r["counts"]["mature"] + r["counts"]["immature"] for r in rows) > 0
    assert len(list((out / "frames").glob("*.png"))) == 2 and len(list(out.glob("*.jpg"))) == 2


def test_a_window_is_detected_at_the_frame_scale_and_boxed_in_frame_pixels(eye_frames):
    """A crop at the frame's scale finds, in whole-frame pixels, what the whole frame finds
    inside it (boxes near the crop's edges aside)."""
    det = YoloDetector(MODELS / "berry-yolo26n.onnx", imgsz=load_site("tifton").detector.imgsz["eye_in_hand"])
    inside = same = 0
    for frame in eye_frames:
        h, w = frame.rgb.shape[:2]
        window = (w // 4, h // 5, w - 1, h - 1)
        crop = det.detect(frame, window)
        assert all(
            window[0] <= d.box[0] <= d.box[2] <= window[2] and window[1] <= d.box[1] <= d.box[3] <= window[3]
            for d in crop
        )
        margin = 16
        full = [
            d
            for d in det.detect(frame)
            if d.box[0] >= window[0] + margin
            and d.box[1] >= window[1] + margin
            and d.box[2] <= window[2] - margin
            and d.box[3] <= window[3] - margin
        ]
        inside += len(full)
        t = np.array([d.box for d in full], float).reshape(-1, 4) + [0, 0, 1, 1]
        p = np.array([d.box for d in crop], float).reshape(-1, 4) + [0, 0, 1, 1]
        if len(full) and len(crop):
            same += int((iou(t, p) >= 0.7).any(axis=1).sum())
    assert inside >= 10 and same / inside >= 0.8


@pytest.mark.parametrize(
    "window, imgsz, conf",
    [(None, 896, 0.45), (None, 640, 0.25), ((37, 5, 350, 311), 480, 0.25), ((0, 100, 639, 200), 1024, 0.1)],
)
def test_onnx_runtime_alone_gives_the_boxes_of_ultralytics_predictor(eye_frames, window, imgsz, conf):
    """The harvest's detector runs the .onnx on ONNX Runtime without Ultralytics' predictor
    (perception/onnx_yolo.py): on the same frames, crops of odd shapes among them, it gives the
    predictor's boxes, classes and confidences, in its order."""
    onnx = MODELS / "berry-yolo26n.onnx"
    ours, theirs = OnnxYolo(onnx), ready_model(str(onnx), imgsz)
    found = 0
    for frame in eye_frames:
        x0, y0, x1, y1 = window or (0, 0, frame.rgb.shape[1] - 1, frame.rgb.shape[0] - 1)
        rgb = np.ascontiguousarray(frame.rgb[y0 : y1 + 1, x0 : x1 + 1])
        xyxy, cls, score = ours.boxes(rgb, imgsz, conf)
        ref = theirs.predict(np.ascontiguousarray(rgb[..., ::-1]), imgsz=imgsz, conf=conf, verbose=False)[0].boxes
        assert cls.tolist() == ref.cls.numpy().astype(int).tolist()
        assert np.allclose(xyxy, ref.xyxy.numpy(), atol=1e-3) and np.allclose(score, ref.conf.numpy(), atol=1e-6)
        found += len(cls)
    assert found >= 8  # boxes were compared, not empty lists


def test_a_thread_bound_detector_keeps_to_its_threads_and_finds_the_same_boxes(eye_frames):
    """clasp eval's workers bound ONNX Runtime to one thread each (CLASP_DETECTOR_THREADS): its
    own pool would span every core and two workers would fight for both."""
    onnx = MODELS / "berry-yolo26n.onnx"
    imgsz = load_site("tifton").detector.imgsz["eye_in_hand"]
    free, bound = OnnxYolo(onnx), OnnxYolo(onnx, threads=1)
    assert bound.session.get_session_options().intra_op_num_threads == 1
    assert free.session.get_session_options().intra_op_num_threads != 1
    for frame in eye_frames[:2]:
        a, b = (YoloDetector(onnx, imgsz, model=m).detect(frame) for m in (free, bound))
        assert [d.box for d in a] == [d.box for d in b] and [d.cls for d in a] == [d.cls for d in b]


@pytest.mark.parametrize("value", ["0", "two", "-1"])
def test_a_bad_detector_thread_count_is_one_line(value, monkeypatch):
    monkeypatch.setenv(THREADS_ENV, value)
    with pytest.raises(InputError, match=f"{THREADS_ENV}='{value}'"):
        YoloDetector(MODELS / "berry-yolo26n.onnx", 320)


@pytest.mark.parametrize("content", ["empty", "garbage", "truncated"])
def test_a_damaged_onnx_file_is_one_line(tmp_path, content):
    bad = tmp_path / "model.onnx"
    shipped = (MODELS / "berry-yolo26n.onnx").read_bytes()
    bad.write_bytes(
        {"empty": b"", "garbage": b"\x00\xff garbage" * 50, "truncated": shipped[: len(shipped) // 2]}[content]
    )
    with pytest.raises(InputError, match="not an ONNX model"):
        OnnxYolo(bad)


def test_a_frame_the_same_as_the_last_is_not_run_through_the_model_again(eye_frames):
    det = YoloDetector(MODELS / "berry-yolo26n.onnx", imgsz=load_site("tifton").detector.imgsz["eye_in_hand"])
    runs = []
    boxes = det.model.boxes
    det.model = type("Counted", (), {"boxes": lambda self, *a, **k: runs.append(1) or boxes(*a, **k)})()
    first = det.detect(eye_frames[0])
    assert det.detect(eye_frames[0]) == first and len(runs) == 1
    changed = eye_frames[0].rgb.copy()
    changed[0, 0] ^= 1  # one pixel
    det.detect(dataclasses.replace(eye_frames[0], rgb=changed))
    det.detect(eye_frames[0], window=(0, 0, 319, 179))
    assert len(runs) == 3
