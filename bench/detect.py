"""Detector inference latency per frame on this CPU, PyTorch against ONNX Runtime (the peer) in
the same run, for the cameras' colour frames: 1280 x 720 (D435 colour and ZED 2 HD720) and
848 x 480 (the D435's depth-aligned mode). YOLO26n untrained (yolo26n.yaml): latency does not
depend on the weights.

    .venv/bin/python bench/detect.py [--imgsz 1280] [--frames 20]
"""

from __future__ import annotations

import argparse
import contextlib
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from clasp_cli.perception.yolo import ultralytics

RESOLUTIONS = {"D435 / ZED 2 colour 1280x720": (720, 1280), "D435 depth-aligned 848x480": (480, 848)}


def median_ms(model, frame, imgsz: int, frames: int) -> float:
    model.predict(frame, imgsz=imgsz, device="cpu", verbose=False)          # warm-up
    times = []
    for _ in range(frames):
        t = time.perf_counter()
        model.predict(frame, imgsz=imgsz, device="cpu", verbose=False)
        times.append(time.perf_counter() - t)
    return 1000 * float(np.median(times))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--imgsz", type=int, default=1280)
    ap.add_argument("--frames", type=int, default=20)
    args = ap.parse_args()
    ul = ultralytics()
    with tempfile.TemporaryDirectory() as tmp, contextlib.redirect_stdout(sys.stderr):
        torch_model = ul.YOLO("yolo26n.yaml", task="detect")
        pt = Path(tmp) / "yolo26n-untrained.pt"
        torch_model.save(str(pt))
        onnx_model = ul.YOLO(ul.YOLO(str(pt)).export(format="onnx", imgsz=args.imgsz, dynamic=False, simplify=True),
                             task="detect")
        rng = np.random.default_rng(0)
        rows = []
        for name, shape in RESOLUTIONS.items():
            frame = rng.integers(0, 255, (*shape, 3), dtype=np.uint8)
            rows.append((name, median_ms(torch_model, frame, args.imgsz, args.frames),
                         median_ms(onnx_model, frame, args.imgsz, args.frames)))
    print(f"YOLO26n at imgsz {args.imgsz}, median of {args.frames} frames, 2-core CPU")
    for name, t_torch, t_onnx in rows:
        print(f"{name}: PyTorch {t_torch:.0f} ms, ONNX Runtime {t_onnx:.0f} ms (ONNX Runtime x{t_torch / t_onnx:.2f} faster)")


if __name__ == "__main__":
    main()
