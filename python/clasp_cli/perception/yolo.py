"""Ultralytics, offline: its settings in a private folder with every integration off, nothing
installed or downloaded at run time, and a model file that is not there named as such instead
of a failed download."""

from __future__ import annotations

import os
from pathlib import Path

from ..errors import InputError
from ..paths import project_root
from .weights import check_weights


def ultralytics():
    """The ultralytics package, set up to stay offline (call before anything else imports it)."""
    os.environ.setdefault("YOLO_OFFLINE", "1")
    os.environ.setdefault("YOLO_AUTOINSTALL", "0")
    os.environ.setdefault("YOLO_CONFIG_DIR", str(project_root() / "runs" / ".ultralytics"))
    try:
        import ultralytics as ul
    except ImportError:
        raise InputError(
            "the detector needs ultralytics and torch: pip install torch==2.14.1 torchvision==0.29.1 "
            "ultralytics==8.4.190"
        ) from None
    import sys

    from ultralytics import settings
    from ultralytics.utils import LOGGER

    settings.update({k: False for k, v in settings.items() if isinstance(v, bool)})  # sync, mlflow, comet, ...
    for handler in LOGGER.handlers:  # its logs and progress bars to stderr: stdout is for --json
        if getattr(handler, "stream", None) is sys.stdout:
            handler.setStream(sys.stderr)
    return ul


def load_model(model: str):
    """A YOLO model from a .yaml definition (built untrained, nothing fetched) or a local .pt."""
    ul = ultralytics()
    path = Path(model)
    if path.suffix == ".pt" and not path.is_file():
        raise InputError(
            f"{model}: no such weights file. COCO-pretrained weights cannot be downloaded here: place "
            f"yolo26n.pt (Ultralytics' release) at {path.resolve()}, or train from yolo26n.yaml"
        )
    if path.suffix not in (".pt", ".yaml", ".yml", ".onnx"):
        raise InputError(f"{model}: a model is a .yaml definition, a .pt or an .onnx file")
    if path.suffix == ".onnx" and not path.is_file():
        raise InputError(f"{model}: no such ONNX file (clasp detect export writes one)")
    if path.suffix == ".pt":
        check_weights(path)  # before PyTorch unpickles it
    return ul.YOLO(model, task="detect")


def ready_model(model: str, imgsz: int, device: str = "cpu"):
    """load_model, then one prediction on a blank frame, before any frame is rendered. The first
    prediction imports the rest of torch, triton among it, whose LLVM crashes the process when
    Mesa's (MuJoCo's offscreen GL) is already loaded; imported first, both live. It also keeps
    the one-off set-up time out of the first real frame's latency."""
    import numpy as np

    yolo = load_model(model)
    yolo.predict(np.zeros((imgsz, imgsz, 3), np.uint8), imgsz=imgsz, device=device, verbose=False)
    return yolo
