"""SPEC 6's protocol: grip a sphere on the force sensor at each current offset, roll the bands,
record Fz at 100 Hz for the trial; on whichever force rig a backend opens."""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import Callable

import numpy as np

from ..devices.ports import ForceRig
from .analysis import TRIAL_COLUMNS, trial_force

CLOSE_S, ROLL_S = 0.6, 1.5  # grip, then roll (the simulated trial is shorter than the 25-45 s real ones)
FT_RATE_HZ = 100


GRAVITY = (0.0, 0.0, -9.81)


def sweep(
    rig: ForceRig,
    diameters_mm,
    offsets_ma,
    reps: int,
    seed: int,
    out: Path,
    progress: Callable[[int, int], None] | None = None,
) -> list[dict]:
    """Every trial, also written to out/trials.csv in the documented layout; the rig is asked
    to place each diameter's sphere before its trials."""
    trials = []
    total = len(diameters_mm) * len(offsets_ma) * reps
    out.mkdir(parents=True, exist_ok=True)
    k = 0
    for d in diameters_mm:
        rig.place(d / 1000)
        for off in offsets_ma:
            for rep in range(reps):
                tr = rig.trial(d / 1000, off / 1000, seed * 100_003 + k, GRAVITY)
                trials.append({"offset_ma": off, "diameter_mm": d, "repetition": rep, **tr})
                k += 1
                if progress:
                    progress(k, total)
    write_trials(out / "trials.csv", trials)
    return trials


def write_trials(path: Path, trials: list[dict]) -> None:
    """Trials in the documented CSV layout (`clasp force analyze` reads it back)."""
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(TRIAL_COLUMNS)
        for tr in trials:
            for ti, f in zip(tr["t"], tr["fz"]):
                w.writerow(
                    [
                        f"{ti:.4f}",
                        "0",
                        "0",
                        f"{f:.5f}",
                        "0",
                        "0",
                        "0",
                        f"{tr['offset_ma']:g}",
                        f"{tr['diameter_mm']:g}",
                        tr["repetition"],
                    ]
                )


def pose_gravity(pitch_deg: float, roll_deg: float) -> tuple:
    """Gravity in the bench (gripper fixed) for a wrist pitched and rolled from the neutral."""
    p, r = math.radians(pitch_deg), math.radians(roll_deg)
    g = np.array([0.0, 0.0, -9.81])
    Ry = np.array([[math.cos(p), 0, math.sin(p)], [0, 1, 0], [-math.sin(p), 0, math.cos(p)]])
    Rx = np.array([[1, 0, 0], [0, math.cos(r), -math.sin(r)], [0, math.sin(r), math.cos(r)]])
    return tuple((Ry @ Rx).T @ g)


POSE_PITCH_DEG = (-60, -40, -20, 0, 20)  # the wrist pitch range (robot file: -60..20 deg)
POSE_ROLL_DEG = (-30, -15, 0, 15, 30)  # the wrist roll range (-30..30 deg)


def pose_grid(rig: ForceRig, d_m: float, offset_a: float, seed: int) -> dict:
    """SPEC 6's pose robustness: the force at one setpoint across the wrist pitch x roll grid
    (on a rig that can turn gravity about the gripper)."""
    force = np.zeros((len(POSE_PITCH_DEG), len(POSE_ROLL_DEG)))
    for i, p in enumerate(POSE_PITCH_DEG):
        for j, r in enumerate(POSE_ROLL_DEG):
            tr = rig.trial(d_m, offset_a, seed * 7919 + i * 31 + j, pose_gravity(p, r))
            force[i, j] = trial_force(tr["t"], tr["fz"])
    return {
        "pitch_deg": list(POSE_PITCH_DEG),
        "roll_deg": list(POSE_ROLL_DEG),
        "force_n": force.tolist(),
        "diameter_mm": d_m * 1000,
        "offset_ma": offset_a * 1000,
        "variation_n": float(force.max() - force.min()),
        "variation_frac": float((force.max() - force.min()) / force.mean()),
    }
