"""The dexterity figure of SPEC 3: (a) the reachable (R, Z) envelope coloured by rho with the
marked positions, (b) S(P) at those positions on Lambert equal-area discs of RP^2."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import ListedColormap  # noqa: E402
from matplotlib.patches import Circle  # noqa: E402

from ..robot.dexterity import DexterityMap  # noqa: E402

DISC_PIXELS = 181
MARK_LABELS = "ABCDEFGH"


def disc_raster(pixels: int = DISC_PIXELS) -> tuple[np.ndarray, np.ndarray]:
    """Pixel centres of the unit disc's bounding square, and which lie inside the disc."""
    c = (np.arange(pixels) + 0.5) / pixels * 2 - 1
    X, Y = np.meshgrid(c, c)
    return np.column_stack([X.ravel(), Y.ravel()]), (X**2 + Y**2 <= 1).ravel()


def draw_map(ax, m: DexterityMap, marks, title: str, vmax: float | None = None):
    R, Z = m.R_m * 1000, m.Z_m * 1000
    g = m.settings.grid_m * 1000
    rho = np.ma.masked_invalid(m.rho)
    image = ax.pcolormesh(
        np.r_[R - g / 2, R[-1] + g / 2],
        np.r_[Z - g / 2, Z[-1] + g / 2],
        rho,
        cmap="viridis",
        vmin=0.0,
        vmax=vmax if vmax else max(0.05, float(np.nanmax(m.rho))),
        shading="flat",
    )
    ax.plot(m.pivot_m[0] * 1000, m.pivot_m[2] * 1000, "k+", ms=10)
    ax.annotate(
        "elevation pivot",
        (m.pivot_m[0] * 1000, m.pivot_m[2] * 1000),
        xytext=(8, -12),
        textcoords="offset points",
        fontsize=8,
    )
    for label, (r, z) in zip(MARK_LABELS, marks):
        ax.plot(r * 1000, z * 1000, "o", mfc="none", mec="red", ms=9, mew=1.5)
        ax.annotate(
            label, (r * 1000, z * 1000), xytext=(6, 6), textcoords="offset points", color="red", fontweight="bold"
        )
    if m.reachable.any():  # crop to the reachable region
        RR, ZZ = np.meshgrid(R, Z)
        ax.set_xlim(0, RR[m.reachable].max() + 2 * g)
        ax.set_ylim(min(ZZ[m.reachable].min(), m.pivot_m[2] * 1000) - 2 * g, ZZ[m.reachable].max() + 2 * g)
    ax.set_aspect("equal")
    ax.set_xlabel("R = sqrt(X² + Y²) [mm]")
    ax.set_ylabel("Z [mm]")
    ax.set_title(title)
    return image


def draw_disc(
    ax, achievable_raster: np.ndarray, inside: np.ndarray, label: str, rho: float, pos_mm, landmarks: dict | None = None
) -> None:
    """landmarks: name -> (x, y) on the disc of reference directions (the vertical, the radial)."""
    n = int(round(np.sqrt(inside.size)))
    img = np.full(inside.size, np.nan)
    img[inside] = achievable_raster.astype(float)
    ax.imshow(
        img.reshape(n, n),
        origin="lower",
        extent=(-1, 1, -1, 1),
        cmap=ListedColormap(["#dddddd", "#2e9e44"]),
        vmin=0,
        vmax=1,
        interpolation="nearest",
    )
    ax.add_patch(Circle((0, 0), 1.0, fill=False, lw=1.0, color="k"))
    ax.plot(0, 0, "k+", ms=6)
    for name, (x, y) in (landmarks or {}).items():
        ax.plot(x, y, "k.", ms=5)
        ax.annotate(name, (x, y), xytext=(3, 3), textcoords="offset points", fontsize=7)
    shaded = float(achievable_raster.mean())
    ax.set_title(
        f"{label}: R={pos_mm[0]:.0f}, Z={pos_mm[1]:.0f} mm\nrho={rho:.3f} (shaded share {shaded:.3f})", fontsize=9
    )
    ax.set_xlim(-1.05, 1.05)
    ax.set_ylim(-1.05, 1.05)
    ax.set_aspect("equal")
    ax.axis("off")


def dexterity_figure(path: Path, maps: list[tuple[str, DexterityMap]], marks, discs) -> None:
    """maps: (title, map) pairs side by side; discs: per mark (achievable raster, inside mask, rho,
    landmarks), drawn for the first map."""
    n_maps = len(maps)
    fig = plt.figure(figsize=(5.2 * n_maps + 3.6, 6.4), constrained_layout=True)
    grid = fig.add_gridspec(3, n_maps + 1, width_ratios=[3] * n_maps + [1.6])
    vmax = max(float(np.nanmax(m.rho)) if np.isfinite(m.rho).any() else 0.05 for _, m in maps)
    image = None
    for k, (title, m) in enumerate(maps):
        ax = fig.add_subplot(grid[:, k])
        tag = "(a)" if n_maps == 1 else f"(a{k + 1})"
        image = draw_map(ax, m, marks, f"{tag} {title}", vmax=vmax)
    fig.colorbar(image, ax=fig.axes, location="left", shrink=0.7, label="orientation dexterity rho")
    for i, ((raster, inside, rho, landmarks), (r, z)) in enumerate(zip(discs, marks)):
        draw_disc(
            fig.add_subplot(grid[i, n_maps]), raster, inside, MARK_LABELS[i], rho, (r * 1000, z * 1000), landmarks
        )
    fig.suptitle(
        "(b) S(P): achievable cluster axes, Lambert equal-area about the neutral gripper axis "
        "(centre: along it, rim: perpendicular)",
        fontsize=9,
        x=0.99,
        ha="right",
    )
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=130)
    plt.close(fig)


def disc_figure(path: Path, raster: np.ndarray, inside: np.ndarray, rho: float, pos_mm, landmarks=None) -> None:
    fig, ax = plt.subplots(figsize=(4, 4.3), constrained_layout=True)
    draw_disc(ax, raster, inside, "P", rho, pos_mm, landmarks)
    fig.savefig(path, dpi=130)
    plt.close(fig)
