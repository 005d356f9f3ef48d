"""`clasp perceive` figures: a scan's image with its boxes, the cluster cloud with the axis
estimated and true, and histograms of the centroid and axis errors."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..perception.geometry import project  # noqa: E402

CLASS_COLOURS = ("#7cb342", "#1565c0")  # immature, mature


def scan_figure(path: Path, frame, detections, shape, truth) -> None:
    """The eye-in-hand image with the detector's boxes, and the estimated (red) and true
    (white) cluster axes drawn through their centroids."""
    fig, ax = plt.subplots(figsize=(9, 5.4))
    ax.imshow(frame.rgb)
    for d in detections:
        x0, y0, x1, y1 = d.box
        ax.add_patch(plt.Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, lw=1, color=CLASS_COLOURS[d.cls]))
    T_cam_base = np.linalg.inv(frame.T_base_cam)
    for c, s, colour in ((shape.centroid, shape.axis, "red"), (truth.centroid, truth.axis, "white")):
        ends = np.array([c - 0.04 * s, c + 0.04 * s])
        cam = ends @ T_cam_base[:3, :3].T + T_cam_base[:3, 3]
        if np.all(cam[:, 2] > 0):
            uv = project(cam, frame.intrinsics)
            ax.plot(uv[:, 0], uv[:, 1], color=colour, lw=2)
    ax.set_title(
        "eye-in-hand scan: boxes (blue mature, green immature); axis estimated (red) and true (white)", fontsize=9
    )
    ax.axis("off")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def cloud_figure(path: Path, cloud, shape, truth) -> None:
    fig = plt.figure(figsize=(6, 5.5))
    ax = fig.add_subplot(projection="3d")
    mm = 1000.0
    if len(cloud):
        ax.scatter(*(cloud * mm).T, s=30, color="#1565c0", label="berry centres")
    for c, s, colour, name in (
        (shape.centroid, shape.axis, "red", "estimated"),
        (truth.centroid, truth.axis, "black", "true"),
    ):
        ends = np.array([c - 0.5 * shape.length_m * s, c + 0.5 * shape.length_m * s]) * mm
        ax.plot(*ends.T, color=colour, lw=2, label=f"{name} axis")
        ax.scatter(*(c * mm), color=colour, marker="x", s=60)
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_zlabel("z (mm)")
    ax.legend(fontsize=8)
    ax.set_title("cluster cloud (base frame)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def error_histograms(path: Path, centroid_mm: list[float], axis_deg: list[float]) -> None:
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 3.8))
    a.hist(centroid_mm, bins=15, color="#5c6bc0")
    a.axvline(5, color="k", ls="--", lw=1, label="target median 5 mm")
    a.set_xlabel("centroid error (mm)")
    a.legend(fontsize=8)
    b.hist(axis_deg, bins=15, color="#26a69a")
    b.axvline(10, color="k", ls="--", lw=1, label="target median 10 deg")
    b.set_xlabel("axis error (deg, unoriented)")
    b.legend(fontsize=8)
    for ax in (a, b):
        ax.set_ylabel("clusters")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
