"""An evaluation's figures: each seed's success rate by variant (a strip plot with the pooled
rate and its interval), the paired differences per seed, why presented clusters were not
grasped, stacked by variant, and the arm's collisions and the berries it knocked off."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..sessions.report import per_seed_success  # noqa: E402


def evaluation_figures(folder: Path, rows: list[dict], report: dict) -> list[str]:
    """success.png, paired.png (with two variants or more), reasons.png and, where the rows
    know what the arm met in the bush, canopy.png; their names."""
    written = []
    for site, site_report in report.items():
        mine = [r for r in rows if r["site"] == site]
        names = list(site_report["variants"])
        by_variant = {v: per_seed_success([r for r in mine if r["variant"] == v]) for v in names}
        written.append(_success_strip(folder / f"success-{site}.png", site, site_report, by_variant))
        if len(names) > 1:
            written.append(_paired_differences(folder / f"paired-{site}.png", site, site_report, by_variant))
        written.append(_reasons(folder / f"reasons-{site}.png", site, site_report))
        if any(v["arm_contacts"] is not None for v in site_report["variants"].values()):
            written.append(_canopy(folder / f"canopy-{site}.png", site, site_report))
    return written


def _canopy(path: Path, site: str, site_report: dict) -> str:
    """Per variant: the arm's collision events per served cluster, and the berries it knocked
    off as a share of those on the presented clusters, with the session-bootstrap interval."""
    names = [n for n, v in site_report["variants"].items() if v["arm_contacts"] is not None]
    figs = [site_report["variants"][n] for n in names]
    fig, (a, b) = plt.subplots(1, 2, figsize=(3.0 + 2.0 * len(names), 3.6))
    a.bar(names, [f["arm_contacts_per_cluster"] for f in figs], color="#8d6e63")
    a.set_ylabel("collision events per served cluster")
    lost = [100 * (f["collateral_lost_frac"] or 0.0) for f in figs]
    errors = [
        [max(0.0, x - 100 * f["collateral_ci95"][0]) if f["collateral_ci95"] else 0.0 for x, f in zip(lost, figs)],
        [max(0.0, 100 * f["collateral_ci95"][1] - x) if f["collateral_ci95"] else 0.0 for x, f in zip(lost, figs)],
    ]
    b.bar(names, lost, yerr=errors, capsize=4, color="#c62828")
    b.set_ylabel("berries knocked off by the arm (% of presented)")
    fig.suptitle(f"{site}: what the arm met in the bush", fontsize=10)
    return _saved(fig, path)


def _success_strip(path: Path, site: str, site_report: dict, by_variant: dict) -> str:
    fig, ax = plt.subplots(figsize=(2.6 + 1.6 * len(by_variant), 4))
    rng = np.random.default_rng(0)  # horizontal jitter only
    for i, (name, seeds) in enumerate(by_variant.items()):
        rates = [g / p for g, p in seeds.values() if p]
        ax.scatter(i + rng.uniform(-0.18, 0.18, len(rates)), np.multiply(rates, 100), s=12, alpha=0.5, color="#1e88e5")
        fig_ = site_report["variants"][name]
        if fig_["success_rate"] is not None:
            low, high = fig_["success_ci95"]
            ax.errorbar(
                i + 0.3,
                100 * fig_["success_rate"],
                yerr=[[100 * (fig_["success_rate"] - low)], [100 * (high - fig_["success_rate"])]],
                fmt="o",
                color="black",
                capsize=4,
            )
    ax.set_xticks(range(len(by_variant)), list(by_variant))
    ax.set_ylabel("clusters grasped of presented, per seed (%)")
    ax.set_ylim(-2, 102)
    ax.set_title(f"{site}: success per seed (dots);\npooled, with its Wilson 95% interval (bar)", fontsize=9)
    return _saved(fig, path)


def _paired_differences(path: Path, site: str, site_report: dict, by_variant: dict) -> str:
    pairs = site_report["paired"]
    fig, ax = plt.subplots(figsize=(2.6 + 1.8 * len(pairs), 4))
    rng = np.random.default_rng(0)
    for i, c in enumerate(pairs):
        a, b = by_variant[c["a"]], by_variant[c["b"]]
        d = [100 * (b[s][0] / b[s][1] - a[s][0] / a[s][1]) for s in sorted(set(a) & set(b)) if a[s][1] and b[s][1]]
        ax.scatter(i + rng.uniform(-0.18, 0.18, len(d)), d, s=12, alpha=0.5, color="#8e24aa")
        low, high = c["success_diff_ci95"]
        point = c["success_diff_points"]
        ax.errorbar(i + 0.3, point, yerr=[[point - low], [high - point]], fmt="o", color="black", capsize=4)
    ax.axhline(0, color="grey", lw=0.8)
    ax.set_xticks(range(len(pairs)), [f"{c['b']}\nless {c['a']}" for c in pairs])
    ax.set_ylabel("success difference per seed (points)")
    ax.set_title(f"{site}: differences per seed (dots);\npooled, paired-bootstrap 95% interval (bar)", fontsize=9)
    return _saved(fig, path)


def _reasons(path: Path, site: str, site_report: dict) -> str:
    variants = site_report["variants"]
    reasons = sorted({k for v in variants.values() for k in v["not_grasped"]})
    fig, ax = plt.subplots(figsize=(7, 1.9 + 0.5 * len(variants)))
    left = np.zeros(len(variants))
    colours = plt.get_cmap("tab10")
    for j, reason in enumerate(reasons):
        share = np.array(
            [100 * v["not_grasped"].get(reason, 0) / max(v["clusters_presented"], 1) for v in variants.values()]
        )
        ax.barh(range(len(variants)), share, left=left, color=colours(j % 10), label=reason)
        left += share
    ax.set_yticks(range(len(variants)), list(variants))
    ax.set_xlabel("presented clusters not grasped (%)")
    ax.set_title(f"{site}: why clusters were not grasped", fontsize=9)
    if reasons:  # below the bars, not over them
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.45), ncol=min(3, len(reasons)))
    return _saved(fig, path)


def _saved(fig, path: Path) -> str:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path.name
