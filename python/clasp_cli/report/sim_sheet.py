"""Contact sheets of what the simulated cameras see, with the labelled boxes drawn."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Rectangle  # noqa: E402

from ..devices.ports import CameraFrame  # noqa: E402

BOX_COLOURS = {True: "#ffcc00", False: "#00e5ff"}  # mature, immature


def draw_boxes(ax, frame: CameraFrame) -> None:
    for lab in frame.extra["labels"]:
        x0, y0, x1, y1 = lab.box
        ax.add_patch(
            Rectangle(
                (x0 - 0.5, y0 - 0.5), x1 - x0 + 1, y1 - y0 + 1, fill=False, lw=0.8, edgecolor=BOX_COLOURS[lab.mature]
            )
        )


def camera_preview(path: Path, frame: CameraFrame, title: str) -> None:
    h, w = frame.rgb.shape[:2]
    fig = plt.figure(figsize=(w / 100, h / 100), dpi=100)
    ax = fig.add_axes([0, 0, 1, 1])
    ax.imshow(frame.rgb)
    draw_boxes(ax, frame)
    ax.text(8, 20, title, color="white", fontsize=10, bbox={"facecolor": "black", "alpha": 0.5, "lw": 0})
    ax.axis("off")
    fig.savefig(path, dpi=100)
    plt.close(fig)


def contact_sheet(path: Path, frames: dict[str, CameraFrame], title: str) -> None:
    """Per camera: RGB with boxes (yellow mature, cyan immature), depth, and segmentation."""
    fig, axes = plt.subplots(len(frames), 3, figsize=(15, 3.2 * len(frames)), squeeze=False, constrained_layout=True)
    for row, (name, f) in zip(axes, frames.items()):
        n_m = sum(lab.mature for lab in f.extra["labels"])
        row[0].imshow(f.rgb)
        draw_boxes(row[0], f)
        row[0].set_title(f"{name}: {len(f.extra['labels'])} labelled berries ({n_m} mature)", fontsize=9)
        im = row[1].imshow(f.depth_m, cmap="turbo")
        fig.colorbar(im, ax=row[1], shrink=0.8, label="depth [m] (white: missing)")
        row[1].set_title(f"{name}: metric depth with noise and holes", fontsize=9)
        seg = f.extra["berry_map"]
        row[2].imshow(np.where(seg >= 0, (seg * 37) % 255, np.nan), cmap="tab20", interpolation="nearest")
        row[2].set_title(f"{name}: berry segmentation", fontsize=9)
        for ax in row:
            ax.axis("off")
    fig.suptitle(title)
    fig.savefig(path, dpi=110)
    plt.close(fig)
