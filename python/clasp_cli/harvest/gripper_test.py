"""`clasp gripper test` and the selectivity survey: one cluster between the fingers (hand
alignment on the simulator, a person's hands on the robot), the SPEC 5.4 controller at its
rate until it ends, every tick logged."""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, replace
from typing import Callable, Iterable

import numpy as np

from ..control.gripper import GripperController, State
from ..devices.ports import GripperLoad, GripperRigs
from ..force.setpoint import SweepSetpoints
from ..robot import Robot
from ..site import Site
from .grip import grip_params
from .gripper_cycle import run_cycle

# selectivity on hand-aligned clusters at the sweep's setpoints: the bar the simulated gripper was calibrated to
SELECTIVITY_TARGETS = {"mature_detached_frac": 0.90, "immature_detached_frac": 0.05}
# what one cluster of a selectivity survey keeps of its gripper test
SURVEY_COLUMNS = (
    "seed",
    "cluster",
    "width_mm",
    "current_offset_ma",
    "termination",
    "duration_s",
    "mature_detached",
    "mature_total",
    "immature_detached",
    "immature_total",
    "berries_per_min",
)


@dataclass
class GripperTestResult:
    summary: dict
    controller: GripperController


def _timing(ctl: GripperController, end_now: float) -> tuple[float | None, float]:
    """Time from closing to contact, and the harvest's duration (from its onset to the end)."""
    first = {}
    for tr in ctl.transitions:
        first.setdefault(tr.target, tr.t)
    close_t = first.get(State.CLOSE, 0.0)
    harvest_t = first.get(State.HARVEST)
    end_t = ctl.transitions[-1].t if ctl.state in (State.DONE, State.FAULT) else end_now
    return (
        (first[State.CONFIRM] - close_t) if State.CONFIRM in first else None,
        (end_t - harvest_t) if harvest_t is not None else 0.0,
    )


def gripper_test(
    robot: Robot,
    site: Site,
    rigs: GripperRigs,
    load: GripperLoad,
    max_s: float = 60.0,
    sweep: SweepSetpoints | None = None,
    offset_a: float | None = None,
    count: Callable[[], dict] | None = None,
) -> GripperTestResult:
    """One grip of what `load` puts between the fingers, at `offset_a` or else the offset
    `sweep` recommends for the held cluster's width (else the site's). Where the rig cannot
    count what came off (the robot), `count()` asks; where it has no eye-in-hand count, the
    harvest ends by current (or the time limit)."""
    with rigs.open_gripper(load) as rig:
        params = grip_params(robot, site, rig.width_m, sweep)
        if offset_a is not None:
            params = replace(params, current_offset_a=offset_a)
        if rig.vision_count is None:
            params = replace(params, vision_period_s=math.inf)
        ctl = GripperController(params)
        run_cycle(rig.gripper, rig.clock, ctl, rig.vision_count or (lambda: 0), max_s)
        end_now = rig.clock.now()
    time_to_contact, duration = _timing(ctl, end_now)
    counted = rig.detached() if rig.detached is not None else count()
    mature = counted.get("mature_detached", 0)
    summary = {
        "termination": ctl.ended_by,
        "time_to_contact_s": time_to_contact,
        "duration_s": duration,
        **counted,
        "berries_per_min": mature / (duration / 60) if duration > 0 else 0.0,
        "mu_ma": (ctl.mu * 1000).tolist(),
        "current_offset_ma": params.current_offset_a * 1000,
    }
    if rig.held is not None:
        summary["cluster"] = rig.held
    summary["transitions"] = [
        {"t": tr.t, "from": tr.source.value, "to": tr.target.value, "cause": tr.cause} for tr in ctl.transitions
    ]
    return GripperTestResult(summary, ctl)


def selectivity_survey(
    robot: Robot,
    site: Site,
    rigs: GripperRigs,
    seeds: Iterable[int],
    sweep: SweepSetpoints,
    progress: Callable[[int, int], None] | None = None,
) -> dict:
    """Every cluster of each seed's first stop gripped by hand alignment at the sweep's setpoint
    for its width: the shares of mature and immature berries detached (SPEC 6's selectivity)
    and the throughput, pooled (mature berries over the summed harvest time, as the field
    trial's 32 berries/min counts them) and per cluster."""
    jobs = [(seed, k) for seed in seeds for k in range(rigs.field_clusters(seed))]
    rows = []
    for done, (seed, k) in enumerate(jobs, 1):
        s = gripper_test(robot, site, rigs, GripperLoad(seed, cluster=k), sweep=sweep).summary
        rows.append(
            {
                "seed": seed,
                "cluster": k,
                "width_mm": s["cluster"]["width_mm"],
                **{key: s[key] for key in SURVEY_COLUMNS[3:]},
            }
        )
        if progress:
            progress(done, len(jobs))
    total = {
        key: sum(r[key] for r in rows)
        for key in ("mature_detached", "mature_total", "immature_detached", "immature_total", "duration_s")
    }
    return {
        "clusters": len(rows),
        **{key: int(v) for key, v in total.items() if key != "duration_s"},
        "mature_detached_frac": total["mature_detached"] / total["mature_total"] if total["mature_total"] else 0.0,
        "immature_detached_frac": total["immature_detached"] / total["immature_total"]
        if total["immature_total"]
        else 0.0,
        "berries_per_min": total["mature_detached"] / (total["duration_s"] / 60) if total["duration_s"] > 0 else 0.0,
        "berries_per_min_median": float(np.median([r["berries_per_min"] for r in rows])) if rows else 0.0,
        "terminations": dict(Counter(r["termination"] for r in rows)),
        "rows": rows,
    }
