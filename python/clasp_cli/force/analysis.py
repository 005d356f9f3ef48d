"""SPEC 6's analysis of gripper force trials, and detachment statistics.

Trial CSV layout (one row per 100 Hz sample; a header line naming these columns):
    time_s, fx_n, fy_n, fz_n, tx_nm, ty_nm, tz_nm, offset_ma, diameter_mm, repetition
Fz is along the harvesting direction. Detachment CSV: maturity (mature|immature), force_n.
"""

from __future__ import annotations

import csv
import math
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from ..config import Spread
from ..errors import InputError

TRIAL_COLUMNS = ("time_s", "fx_n", "fy_n", "fz_n", "tx_nm", "ty_nm", "tz_nm", "offset_ma", "diameter_mm", "repetition")
MOVING_AVERAGE_S = 0.05


# SPEC 6, field clipper measurements (the default bands)
MATURE = Spread(0.66, 0.32)
IMMATURE = Spread(2.47, 0.66)


@contextmanager
def text_lines(path: Path):
    """A CSV file's lines; a file that is not UTF-8 text is one InputError naming it."""
    try:
        with path.open(newline="", encoding="utf-8") as fh:
            yield fh
    except UnicodeDecodeError as exc:
        raise InputError(f"{path}: not UTF-8 text (byte {exc.start}: {exc.reason})") from None


def trial_force(t: np.ndarray, fz: np.ndarray) -> float:
    """Peak of the 50 ms moving average of Fz, halved: the equivalent single-side force."""
    t, fz = np.asarray(t, float), np.asarray(fz, float)
    if t.size < 2:
        raise InputError("a trial needs at least two samples")
    if not t[-1] > t[0]:
        raise InputError(f"a trial's time_s must increase (it runs from {t[0]:g} to {t[-1]:g} s)")
    rate = (t.size - 1) / (t[-1] - t[0])
    n = max(1, int(round(MOVING_AVERAGE_S * rate)))
    avg = np.convolve(fz, np.ones(n) / n, mode="valid")
    return float(avg.max() / 2)


def fit_curve(offsets_ma: np.ndarray, forces_n: np.ndarray) -> dict:
    """Slope of the rising part and the saturation force of force versus offset.

    A two-piece fit, linear then flat, with the knee chosen to minimise the squared error over
    the setpoint means; the slope is the linear piece's, the saturation the flat piece's mean.
    """
    o, f = np.asarray(offsets_ma, float), np.asarray(forces_n, float)
    levels = np.unique(o)
    means = np.array([f[o == v].mean() for v in levels])
    best = None
    for k in range(2, len(levels) + 1):
        rise_o, rise_f = levels[:k], means[:k]
        slope, icpt = np.polyfit(rise_o, rise_f, 1)
        flat = means[k:]
        sat = float(flat.mean()) if flat.size else float(slope * levels[-1] + icpt)
        pred = np.where(levels <= levels[k - 1], slope * levels + icpt, np.minimum(sat, slope * levels + icpt))
        err = float(np.sum((pred - means) ** 2))
        if best is None or err < best[0] - 1e-12:
            best = (err, float(slope), sat, float(levels[k - 1]))
    _, slope, sat, knee = best
    return {
        "slope_n_per_ma": slope,
        "saturation_n": max(sat, float(means.max()) if knee == levels[-1] else sat),
        "knee_ma": knee,
        "offsets_ma": levels.tolist(),
        "mean_n": means.tolist(),
    }


def repeatability(offsets_ma, forces_n) -> dict:
    """Coefficient of variation across repetitions at each setpoint: mean and worst."""
    o, f = np.asarray(offsets_ma, float), np.asarray(forces_n, float)
    cvs = []
    for v in np.unique(o):
        x = f[o == v]
        if x.size >= 2 and x.mean() > 0:
            cvs.append(float(x.std(ddof=1) / x.mean()))
    return {"cv_mean": float(np.mean(cvs)) if cvs else 0.0, "cv_max": float(np.max(cvs)) if cvs else 0.0}


def selective_window(mature: Spread = MATURE, immature: Spread = IMMATURE) -> dict:
    """The gap between the mature band's top (mean + sd) and the immature band's bottom."""
    lo, hi = mature.mean + mature.sd, immature.mean - immature.sd
    # the force with the widest margin to both, counted in each band's standard deviations
    best = (mature.mean * immature.sd + immature.mean * mature.sd) / (mature.sd + immature.sd)
    return {
        "window_n": hi - lo,
        "window_low_n": lo,
        "window_high_n": hi,
        "target_force_n": best,
        "margin_sd": (best - mature.mean) / mature.sd,
    }


def recommended_offset(curve: dict, target_force_n: float) -> float | None:
    """The current offset whose force is the target, on the fitted rising part; None if the
    saturation force stays below it."""
    if curve["saturation_n"] < target_force_n or curve["slope_n_per_ma"] <= 0:
        return None
    levels, means = np.array(curve["offsets_ma"]), np.array(curve["mean_n"])
    rising = levels <= curve["knee_ma"]
    slope, icpt = np.polyfit(levels[rising], means[rising], 1)
    return float((target_force_n - icpt) / slope)


def read_trials(folder: Path) -> list[dict]:
    """Every *.csv in a folder, one trial per (offset, diameter, repetition); malformed rows
    are reported with file and line."""
    trials: dict[tuple, dict] = {}
    files = sorted(Path(folder).glob("*.csv"))
    if not files:
        raise InputError(f"{folder}: no trial CSV files")
    for path in files:
        with text_lines(path) as fh:
            reader = csv.reader(fh)
            header = next(reader, None)
            if header is None or tuple(h.strip() for h in header) != TRIAL_COLUMNS:
                raise InputError(f"{path}:1: the header must be {','.join(TRIAL_COLUMNS)}")
            for line_no, row in enumerate(reader, start=2):
                if not row:
                    continue
                try:
                    values = [float(v) for v in row]
                    if len(values) != len(TRIAL_COLUMNS) or not all(math.isfinite(v) for v in values):
                        raise ValueError
                except ValueError:
                    raise InputError(
                        f"{path}:{line_no}: expected {len(TRIAL_COLUMNS)} finite numbers, got {row!r}"
                    ) from None
                key = (values[7], values[8], int(values[9]))
                trial = trials.setdefault(
                    key, {"offset_ma": key[0], "diameter_mm": key[1], "repetition": key[2], "t": [], "fz": []}
                )
                trial["t"].append(values[0])
                trial["fz"].append(values[3])
    if not trials:
        raise InputError(f"{folder}: the trial CSV files hold a header but no trials")
    return list(trials.values())


def analyse(trials: list[dict], mature: Spread = MATURE, immature: Spread = IMMATURE) -> dict:
    """Per diameter: the curve fit, repeatability, the recommended offset; overall CVs and the window."""
    window = selective_window(mature, immature)
    out = {"diameters": {}, **window}
    cv_all = []
    for d in sorted({tr["diameter_mm"] for tr in trials}):
        rows = [tr for tr in trials if tr["diameter_mm"] == d]
        o = np.array([tr["offset_ma"] for tr in rows])
        if np.unique(o).size < 2:
            raise InputError(f"the {d:g} mm trials have one current offset; the force curve needs at least two")
        f = np.array([trial_force(np.array(tr["t"]), np.array(tr["fz"])) for tr in rows])
        curve = fit_curve(o, f)
        rep = repeatability(o, f)
        cv_all.append(rep)
        out["diameters"][f"{d:g}"] = {
            **curve,
            **rep,
            "forces_n": f.tolist(),
            "trial_offsets_ma": o.tolist(),
            "recommended_offset_ma": recommended_offset(curve, window["target_force_n"]),
        }
    out["cv_mean"] = float(np.mean([c["cv_mean"] for c in cv_all])) if cv_all else 0.0
    out["cv_max"] = float(np.max([c["cv_max"] for c in cv_all])) if cv_all else 0.0
    out["slope_n_per_ma"] = {d: v["slope_n_per_ma"] for d, v in out["diameters"].items()}
    out["saturation_n"] = {d: v["saturation_n"] for d, v in out["diameters"].items()}
    out["recommended_offset_ma"] = {d: v["recommended_offset_ma"] for d, v in out["diameters"].items()}
    return out


def detachment_stats(path: Path) -> dict:
    """Mean, sd and count per maturity from a clipper CSV (maturity, force_n)."""
    forces: dict[str, list[float]] = {"mature": [], "immature": []}
    with text_lines(Path(path)) as fh:
        reader = csv.reader(fh)
        header = next(reader, None)
        if header is None or [h.strip() for h in header] != ["maturity", "force_n"]:
            raise InputError(f"{path}:1: the header must be maturity,force_n")
        for line_no, row in enumerate(reader, start=2):
            if not row:
                continue
            try:
                maturity, value = row[0].strip(), float(row[1])
                if maturity not in forces or not (value >= 0 and math.isfinite(value)) or len(row) != 2:
                    raise ValueError
            except (ValueError, IndexError):
                raise InputError(f"{path}:{line_no}: expected 'mature|immature,<force in N>', got {row!r}") from None
            forces[maturity].append(value)
    out = {}
    for k, v in forces.items():
        x = np.array(v)
        out[k] = {
            "n": int(x.size),
            "mean_n": float(x.mean()) if x.size else None,
            "sd_n": float(x.std(ddof=1)) if x.size > 1 else None,
        }
    usable = all(out[k]["n"] > 1 and out[k]["mean_n"] > 0 and out[k]["sd_n"] > 0 for k in out)
    if not usable:  # one maturity, one value, no spread or a zero mean: no band to take a window between
        out["window_note"] = "the selective window needs two or more forces of each maturity, above 0 and not all equal"
    else:
        w = selective_window(
            Spread(out["mature"]["mean_n"], out["mature"]["sd_n"]),
            Spread(out["immature"]["mean_n"], out["immature"]["sd_n"]),
        )
        out.update(w)
        out["ratio"] = out["immature"]["mean_n"] / out["mature"]["mean_n"]
    return out
