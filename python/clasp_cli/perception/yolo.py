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
    _bound_attention()
    for handler in LOGGER.handlers:  # its logs and progress bars to stderr: stdout is for --json
        if getattr(handler, "stream", None) is sys.stdout:
            handler.setStream(sys.stderr)
    return ul


# YOLO26's attention block (PSA, at stride 32) computes its (N x N) attention matrix whole: at
# imgsz 3840 that is 14,400 positions, 0.8 GB a head before its softmax copy, and `detect eval`
# at the global input size was killed at 24 GiB. Above ATTENTION_CHUNK positions the same
# softmax(q k^T) v is computed for ATTENTION_CHUNK queries at a time. PyTorch's fused
# scaled_dot_product_attention (Ultralytics' CoreML path) cannot serve: with keys of 32 and
# values of 64 channels it falls back to its math kernel on the CPU, and held more (4.1 GB
# against 3.7 GB, two heads at 14,400 positions; tests/test_detector.py measures it).
ATTENTION_CHUNK = 2048
_upstream_attention = None


def _bound_attention() -> None:
    global _upstream_attention
    from ultralytics.nn.modules.block import Attention

    if _upstream_attention is None:
        _upstream_attention = Attention.forward
        Attention.forward = _attention_in_chunks


def _attention_in_chunks(self, x):
    """Ultralytics' Attention.forward, query chunk by query chunk above ATTENTION_CHUNK
    positions (below, its own forward: training at 640 is untouched)."""
    import torch

    B, C, H, W = x.shape
    N = H * W
    if N <= ATTENTION_CHUNK:
        return _upstream_attention(self, x)
    q, k, v = (
        self.qkv(x)
        .view(B, self.num_heads, self.key_dim * 2 + self.head_dim, N)
        .split([self.key_dim, self.key_dim, self.head_dim], dim=2)
    )
    out = torch.empty_like(v)
    for s in range(0, N, ATTENTION_CHUNK):
        attn = ((q[..., s : s + ATTENTION_CHUNK] * self.scale).transpose(-2, -1) @ k).softmax(dim=-1)
        out[..., s : s + ATTENTION_CHUNK] = v @ attn.transpose(-2, -1)
    return self.proj(out.view(B, C, H, W) + self.pe(v.reshape(B, C, H, W)))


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


def val_batch(imgsz: int) -> int:
    """Validation's batch, so that a batch holds about as many pixels as Ultralytics' default
    of 16 at 640: one image at a time from imgsz 2560 up."""
    return max(1, min(16, int(16 * (640 / imgsz) ** 2)))


def ready_model(model: str, imgsz: int, device: str = "cpu"):
    """load_model, then one prediction on a blank frame, before any frame is rendered. The first
    prediction imports the rest of torch, triton among it, whose LLVM crashes the process when
    Mesa's (MuJoCo's offscreen GL) is already loaded; imported first, both live. It also keeps
    the one-off set-up time out of the first real frame's latency."""
    import numpy as np

    yolo = load_model(model)
    yolo.predict(np.zeros((imgsz, imgsz, 3), np.uint8), imgsz=imgsz, device=device, verbose=False)
    return yolo


# The threads the harvest's detector may use, where the process shares its cores with others
# (clasp eval's Ray workers set it to 1). PyTorch keeps to OMP_NUM_THREADS (and bounds itself
# then), but ONNX Runtime sizes its own pool to every core whatever the environment says: two
# workers on two cores then contend for both, and two workers ran 1.61x a serial loop where the
# target is 1.8x (bench/eval.py). OnnxYolo takes it.
THREADS_ENV = "CLASP_DETECTOR_THREADS"


def detector_threads() -> int | None:
    value = os.environ.get(THREADS_ENV, "")
    if not value:
        return None
    if not value.isdigit() or int(value) < 1:
        raise InputError(f"{THREADS_ENV}={value!r}: a number of threads, 1 or more")
    return int(value)
