"""`clasp detect train`: SPEC 4's recipe as the defaults, every Ultralytics argument
overridable, results under runs/detect/<name>/."""

from __future__ import annotations

from pathlib import Path

import yaml

from ..errors import InputError
from ..paths import project_root
from ..perception.yolo import load_model

# SPEC 4 (AdamW, cosine 1e-3 -> 1e-5, up to 300 epochs, patience 50, hue 0.015, saturation and
# brightness 0.5, mosaic and mixup off for the last 15 epochs), imgsz 1280 for small berries
RECIPE = {
    "epochs": 300,
    "imgsz": 1280,
    "optimizer": "AdamW",
    "lr0": 1e-3,
    "lrf": 0.01,
    "cos_lr": True,
    "patience": 50,
    "hsv_h": 0.015,
    "hsv_s": 0.5,
    "hsv_v": 0.5,
    "close_mosaic": 15,
}


def parse_overrides(pairs: tuple[str, ...]) -> dict:
    """`key=value` pairs, values read as YAML scalars (no eval)."""
    out = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or not key:
            raise InputError(f"--set takes key=value, got {pair!r}")
        out[key.strip()] = yaml.safe_load(value)
    return out


def train(data: Path, model: str, name: str, device: str, overrides: dict) -> Path:
    """Train; returns the run folder (weights/best.pt, results.csv, args.yaml, plots)."""
    if not Path(data).is_file():
        raise InputError(f"{data}: no such data.yaml (`clasp detect import` or `clasp sim dataset` writes one)")
    yolo = load_model(model)
    args = {
        **RECIPE,
        "data": str(data),
        "device": device,
        "project": str(project_root() / "runs" / "detect"),
        "name": name,
        "pretrained": model.endswith(".pt"),
        "amp": device != "cpu",
        **overrides,
    }
    try:
        yolo.train(**args)
    except SyntaxError as exc:  # Ultralytics' way of rejecting an unknown argument (with the nearest valid one)
        raise InputError(" ".join(str(exc).split())[:400]) from None
    return Path(yolo.trainer.save_dir)
