"""Detector inference latency per frame on this CPU, PyTorch against ONNX Runtime (the peer) in
the same run, at the input sizes the harvest uses (the site's `detector.imgsz`): the eye-in-hand
D435 frame at the eye-in-hand size, the ZED 2's 1280 x 720 at the global size. The ONNX model is
the shipped dynamic export, so one file serves both sizes; latency does not depend on the
weights, so an untrained YOLO26n stands in when --model is not given.

Then the global stage as the harvest runs it, on ONNX Runtime against the whole frame (the
peer): the part of the frame where the arm can scan and harvest (planning.reach), at the
frame's scale, on the simulated site's first stop (seed 1). On a rendered frame: ONNX
Runtime took 4-5x longer over it than over noise of the same size (not denormals: its
denormal-as-zero option changed nothing).

    .venv/bin/python bench/detect.py [--model models/berry-yolo26n.pt] [--site tifton] [--frames 20]
"""

from __future__ import annotations

import argparse
import contextlib
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from clasp_cli.perception.global_stage import reach_window
from clasp_cli.perception.yolo import load_model, ready_model
from clasp_cli.site import load_site

FRAMES = {"global": ("ZED 2 HD720", (720, 1280)), "eye_in_hand": ("D435 colour", (720, 1280))}


def median_ms(model, frame, imgsz: int, frames: int) -> float:
    model.predict(frame, imgsz=imgsz, device="cpu", verbose=False)  # warm-up at this size
    times = []
    for _ in range(frames):
        t = time.perf_counter()
        model.predict(frame, imgsz=imgsz, device="cpu", verbose=False)
        times.append(time.perf_counter() - t)
    return 1000 * float(np.median(times))


def global_frame_and_window(site_name: str) -> tuple[np.ndarray, tuple[int, int, int, int]]:
    """The site's first simulated global frame (BGR) and its reach window."""
    from clasp_cli.backends import BackendOptions, open_backend
    from clasp_cli.planning.reach import HarvestReach
    from clasp_cli.robot import load_robot

    robot = load_robot()
    dev = open_backend("sim", robot, load_site(site_name), BackendOptions(seed=1, labels=False)).open_stop(0)
    try:
        frame = dev.global_camera.grab()
    finally:
        dev.close()
    return np.ascontiguousarray(frame.rgb[..., ::-1]), reach_window(frame, HarvestReach(robot).contains)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--model", default=None, help="a .pt (default: an untrained yolo26n.yaml)")
    ap.add_argument("--site", default="tifton")
    ap.add_argument("--frames", type=int, default=20)
    args = ap.parse_args()
    sizes = load_site(args.site).detector.imgsz
    with tempfile.TemporaryDirectory() as tmp, contextlib.redirect_stdout(sys.stderr):
        pt = args.model
        if pt is None:
            pt = str(Path(tmp) / "yolo26n-untrained.pt")
            load_model("yolo26n.yaml").save(pt)
        torch_model = ready_model(pt, min(sizes.values()))
        # the shipped .onnx beside the .pt; for the stand-in, its own export made the same way
        onnx = (
            load_model(pt).export(format="onnx", imgsz=min(sizes.values()), dynamic=True, simplify=True)
            if args.model is None
            else None
        )
        onnx_model = ready_model(onnx or str(Path(pt).with_suffix(".onnx")), min(sizes.values()))
        rng = np.random.default_rng(0)
        rows = []
        for cam, imgsz in sizes.items():
            name, shape = FRAMES[cam]
            frame = rng.integers(0, 255, (*shape, 3), dtype=np.uint8)
            rows.append(
                (
                    f"{cam} ({name} {shape[1]}x{shape[0]} at imgsz {imgsz})",
                    median_ms(torch_model, frame, imgsz, args.frames),
                    median_ms(onnx_model, frame, imgsz, args.frames),
                )
            )
        bgr, (x0, y0, x1, y1) = global_frame_and_window(args.site)
        w, h = x1 - x0 + 1, y1 - y0 + 1
        window_imgsz = int(np.ceil(sizes["global"] * max(w, h) / max(bgr.shape[:2]) / 32)) * 32
        t_window = median_ms(onnx_model, np.ascontiguousarray(bgr[y0 : y1 + 1, x0 : x1 + 1]), window_imgsz, args.frames)
        t_whole = median_ms(onnx_model, bgr, sizes["global"], args.frames)
    print(f"YOLO26n ({args.model or 'untrained'}), median of {args.frames} frames, 2-core CPU")
    for name, t_torch, t_onnx in rows:
        faster = "ONNX Runtime" if t_onnx < t_torch else "PyTorch"
        print(
            f"{name}: PyTorch {t_torch:.0f} ms, ONNX Runtime {t_onnx:.0f} ms "
            f"({faster} x{max(t_torch, t_onnx) / min(t_torch, t_onnx):.2f} faster)"
        )
    print(
        f"global, a rendered frame's reach window ({w}x{h} at imgsz {window_imgsz}): ONNX Runtime {t_window:.0f} ms "
        f"against {t_whole:.0f} ms for the whole frame (x{t_whole / t_window:.1f} faster)"
    )


if __name__ == "__main__":
    main()
