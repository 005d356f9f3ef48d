"""The grip setpoint for a cluster (SPEC 6: the setpoint is chosen from the cluster size): the
harvest goal current above unloaded that a force sweep recommends at the cluster's width, the
width itself weighed against a survey of the row where it is only an estimate."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..config import Spread
from ..errors import ConfigError


@dataclass(frozen=True)
class SweepSetpoints:
    """A `clasp force sweep` summary's recommended offsets by sphere diameter, kept in the
    file's units (the interpolation is the same in any)."""

    diameters_mm: tuple[float, ...]
    offsets_ma: tuple[float, ...]
    source: Path

    def offset_a(self, width_m: float) -> float:
        """Interpolated over the swept diameters. Beyond the widest (clusters are often wider
        than the 35 mm sphere) the power law that force ~ offset * d^k implies is extended:
        log(offset) linear in log(d). Below the narrowest its offset is kept: a width
        estimated from the near side only is low more often than high, and a larger offset
        there would squeeze immature berries off."""
        d, off = np.array(self.diameters_mm), np.array(self.offsets_ma)
        w = width_m * 1000
        if len(d) < 2 or w <= d[-1]:
            return float(np.interp(w, d, off)) * 1e-3
        k, c = np.polyfit(np.log(d), np.log(off), 1)
        return float(np.exp(c) * w**k) * 1e-3


def read_sweep_setpoints(path: Path) -> SweepSetpoints:
    """The recommended offsets of a sweep summary, validated: one line naming the file and
    what is wrong with it otherwise."""
    try:
        doc = json.loads(Path(path).read_bytes())
    except FileNotFoundError:
        raise ConfigError(f"{path}: force sweep summary not found (`clasp force sweep` writes one)") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ConfigError(f"{path}: not a JSON force sweep summary ({str(exc).splitlines()[0]})") from None
    rec = doc.get("recommended_offset_ma") if isinstance(doc, dict) else None
    if not isinstance(rec, dict):
        raise ConfigError(f"{path}: a force sweep summary needs a 'recommended_offset_ma' mapping (diameter mm -> mA)")
    pairs = []
    for d, v in rec.items():
        if v is None:  # the sweep found no offset in the window at this diameter
            continue
        try:
            d_mm = float(d)
        except ValueError:
            raise ConfigError(f"{path}: recommended_offset_ma: '{d}' is not a diameter in mm") from None
        if (
            isinstance(v, bool)
            or not isinstance(v, (int, float))
            or not (math.isfinite(v) and 0 < v < 1000)
            or not (math.isfinite(d_mm) and 1 <= d_mm <= 200)
        ):
            raise ConfigError(
                f"{path}: recommended_offset_ma: {d!r}: {v!r} is not an offset in (0, 1000) mA "
                "at a diameter in [1, 200] mm"
            )
        pairs.append((d_mm, float(v)))
    if not pairs:
        raise ConfigError(f"{path}: the force sweep recommends no offset for any diameter")
    pairs.sort()
    return SweepSetpoints(tuple(p[0] for p in pairs), tuple(p[1] for p in pairs), Path(path))


@dataclass(frozen=True)
class GripWidth:
    """The width a grip setpoint is read at. One look's width estimate scatters more than the
    row's clusters differ, and an estimate a few berries short picks a setpoint strong enough
    for immature berries. The estimate, less perception's known bias (it tends to miss the
    outermost berries), is therefore weighed against a survey of the row by their precisions,
    as a Gaussian posterior mean."""

    survey_m: Spread
    estimate_sd_m: float
    estimate_bias_m: float = 0.0  # mean (estimate - true width): negative where perception reads narrow

    def for_estimate(self, estimate_m: float) -> float:
        w_survey, w_estimate = 1 / self.survey_m.sd**2, 1 / self.estimate_sd_m**2
        unbiased_m = estimate_m - self.estimate_bias_m
        return (w_survey * self.survey_m.mean + w_estimate * unbiased_m) / (w_survey + w_estimate)
