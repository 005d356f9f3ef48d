"""The detector's evaluation figures: precision-recall curves at IoU 0.5 per class and averaged,
and the confusion matrix normalised per ground-truth column."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..data.dataset_import import CLASSES  # noqa: E402


def pr_figure(path: Path, ev: dict) -> None:
    fig, ax = plt.subplots(figsize=(6, 5), constrained_layout=True)
    recall, precision = np.asarray(ev["pr_curves"]["recall"]), np.asarray(ev["pr_curves"]["precision"])
    for k, prec in enumerate(precision):
        name = CLASSES[k] if len(precision) == len(CLASSES) else f"class {k}"
        ax.plot(
            recall,
            prec,
            lw=1.2,
            label=f"{name}: AP50 {ev['classes'][name]['map50']:.3f}" if name in ev["classes"] else name,
        )
    if len(precision):
        ax.plot(recall, precision.mean(axis=0), "k", lw=2.2, label=f"all: mAP50 {ev['classes']['all']['map50']:.3f}")
    ax.set(
        xlabel="recall",
        ylabel="precision",
        xlim=(0, 1),
        ylim=(0, 1.02),
        title=f"precision-recall at IoU 0.5 ({ev['split']}, {ev['imgsz']} px)",
    )
    ax.legend(loc="lower left")
    ax.grid(alpha=0.3)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def confusion_figure(path: Path, ev: dict) -> None:
    m = np.asarray(ev["confusion_per_true"])
    labels = [*CLASSES, "background"]
    fig, ax = plt.subplots(figsize=(5.5, 4.8), constrained_layout=True)
    im = ax.imshow(m, cmap="Blues", vmin=0, vmax=1)
    for i in range(m.shape[0]):
        for j in range(m.shape[1]):
            if j < len(CLASSES):
                ax.text(j, i, f"{m[i, j]:.2f}", ha="center", va="center", color="w" if m[i, j] > 0.5 else "k")
    ax.set_xticks(range(len(labels)), labels)
    ax.set_yticks(range(len(labels)), labels)
    ax.set(xlabel="true", ylabel="predicted", title=f"confusion per true class (conf {ev['confusion_conf']})")
    fig.colorbar(im, ax=ax, fraction=0.046)
    fig.savefig(path, dpi=110)
    plt.close(fig)
