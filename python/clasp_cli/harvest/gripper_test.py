"""`clasp gripper test` on the simulator: one cluster between the fingers (hand alignment),
the SPEC 5.4 controller at 50 Hz until it ends, every tick logged."""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
from typing import Callable, Iterable

import numpy as np

from ..control.gripper import GripperController, GripperParams, State
from ..errors import InputError
from ..robot import Robot
from ..sim.field import Field, generate_field
from ..sim.gripper_physics import GripperBench, hand_aligned
from .gripper_cycle import run_cycle
from .gripper_ports import gripper_on
from ..site import Site

# selectivity on hand-aligned clusters at the sweep's setpoints (issue 7's bar for the simulator)
SELECTIVITY_TARGETS = {"mature_detached_frac": 0.90, "immature_detached_frac": 0.05}
# what one cluster of a selectivity survey keeps of its gripper test
SURVEY_COLUMNS = ("seed", "cluster", "width_mm", "current_offset_ma", "termination", "duration_s", "mature_detached",
                  "mature_total", "immature_detached", "immature_total", "berries_per_min")


@dataclass
class GripperTestResult:
    summary: dict
    controller: GripperController


def controller_params(robot: Robot, site: Site, offset_ma: float | None = None) -> GripperParams:
    values = dict(site.gripper_controller)
    if offset_ma is not None:
        values["current_offset_ma"] = offset_ma
    return GripperParams.from_mapping(values, robot.model.gripper.finger_stroke_m,
                                      where=f"{site.source}: gripper_controller")


def offset_for_width(sweep_summary: dict, width_m: float) -> float:
    """The grip setpoint for a cluster of this width: a force sweep's recommended offsets,
    interpolated over its diameters (SPEC 6: the setpoint is chosen from the cluster size)."""
    pairs = sorted((float(d), v) for d, v in sweep_summary.get("recommended_offset_ma", {}).items() if v is not None)
    if not pairs:
        raise InputError("the force sweep recommends no offset for any diameter")
    d, off = np.array(pairs).T
    if len(d) < 2:
        return float(off[0])
    # Beyond the widest swept diameter (clusters are often wider than the 35 mm sphere) extend
    # the power law that force ~ offset * d^k implies: log(offset) linear in log(d). Below the
    # narrowest, keep its offset: a width estimated from the near side only is low more often
    # than high, and a larger offset there would squeeze immature berries off.
    w = width_m * 1000
    if w <= d[-1]:
        return float(np.interp(w, d, off))
    k, c = np.polyfit(np.log(d), np.log(off), 1)
    return float(np.exp(c) * w ** k)


def _timing(ctl: GripperController, end_now: float) -> tuple[float | None, float]:
    """Time from closing to contact, and the harvest's duration (from its onset to the end)."""
    first = {}
    for tr in ctl.transitions:
        first.setdefault(tr.target, tr.t)
    close_t = first.get(State.CLOSE, 0.0)
    harvest_t = first.get(State.HARVEST)
    end_t = ctl.transitions[-1].t if ctl.state in (State.DONE, State.FAULT) else end_now
    return ((first[State.CONFIRM] - close_t) if State.CONFIRM in first else None,
            (end_t - harvest_t) if harvest_t is not None else 0.0)


def gripper_test_hw(robot: Robot, site: Site, port: str, offset_ma: float | None, max_s: float,
                    count: Callable[[], dict]) -> GripperTestResult:
    """The gripper test on the real gripper: a person holds a cluster between the fingers. No
    eye-in-hand detector is wired here, so the harvest ends by current (or the time limit);
    `count()` asks what went into the net."""
    values = {**site.gripper_controller, "vision_period_s": 1e9}
    if offset_ma is not None:
        values["current_offset_ma"] = offset_ma
    params = GripperParams.from_mapping(values, robot.model.gripper.finger_stroke_m, where=f"{site.source}: gripper_controller")
    ctl = GripperController(params)
    with gripper_on("hw", robot.model, None, port) as (gripper, clock):
        run_cycle(gripper, clock, ctl, lambda: 0, max_s)
        end_now = clock.now()
    time_to_contact, duration = _timing(ctl, end_now)
    counted = count()
    mature = counted.get("mature_detached", 0)
    summary = {"termination": ctl.termination, "time_to_contact_s": time_to_contact, "duration_s": duration, **counted,
               "berries_per_min": mature / (duration / 60) if duration > 0 else 0.0,
               "mu_ma": (ctl.mu * 1000).tolist(), "current_offset_ma": params.current_offset_a * 1000,
               "transitions": [{"t": tr.t, "from": tr.source.value, "to": tr.target.value, "cause": tr.cause}
                               for tr in ctl.transitions]}
    return GripperTestResult(summary, ctl)


def gripper_test(robot: Robot, site: Site, seed: int, cluster: int = 0, offset_ma: float | None = None,
                 max_s: float = 60.0, sweep_summary: dict | None = None, backend: str = "sim",
                 field: Field | None = None) -> GripperTestResult:
    """`field`: the seed's first stop, where the caller already has it."""
    field = generate_field(site, seed, stop=0) if field is None else field
    if not 0 <= cluster < len(field.clusters):
        raise InputError(f"cluster {cluster} does not exist at this stop (0..{len(field.clusters) - 1})")
    c = field.clusters[cluster]
    if offset_ma is None and sweep_summary is not None:
        offset_ma = offset_for_width(sweep_summary, c.width_m)
    bench = GripperBench(robot.model, seed * 1009 + cluster, grasp=hand_aligned(c, [field.berries[i] for i in c.berries]))
    params = controller_params(robot, site, offset_ma)
    ctl = GripperController(params)
    if backend not in ("sim", "emulated"):
        raise InputError("on hardware the gripper test runs through gripper_test_hw (a real cluster, counted by hand)")
    # on emulated, the servos step the bench as wall time passes
    with gripper_on(backend, robot.model, bench) as (gripper, clock):
        run_cycle(gripper, clock, ctl, bench.vision_count, max_s)
        end_now = clock.now()
    time_to_contact, duration = _timing(ctl, end_now)
    detached = [bb for bb in bench.berries if not bb.attached]
    mature_det = sum(bb.berry.mature for bb in detached)
    summary = {
        "termination": ctl.termination,
        "time_to_contact_s": time_to_contact,
        "duration_s": duration,
        "mature_detached": mature_det,
        "mature_total": sum(bb.berry.mature for bb in bench.berries),
        "immature_detached": len(detached) - mature_det,
        "immature_total": sum(not bb.berry.mature for bb in bench.berries),
        "berries_per_min": mature_det / (duration / 60) if duration > 0 else 0.0,
        "mu_ma": (ctl.mu * 1000).tolist(),
        "current_offset_ma": params.current_offset_a * 1000,
        "cluster": {"id": c.id, "cultivar": c.cultivar, "length_mm": c.length_m * 1000, "width_mm": c.width_m * 1000},
        "transitions": [{"t": tr.t, "from": tr.source.value, "to": tr.target.value, "cause": tr.cause} for tr in ctl.transitions],
    }
    return GripperTestResult(summary, ctl)


def selectivity_survey(robot: Robot, site: Site, seeds: Iterable[int], sweep_summary: dict,
                       progress: Callable[[int, int], None] | None = None) -> dict:
    """Every cluster of each seed's first stop gripped by hand alignment at the sweep's setpoint
    for its width: the shares of mature and immature berries detached (SPEC 6's selectivity)
    and the throughput, pooled (mature berries over the summed harvest time, as the field
    trial's 32 berries/min counts them) and per cluster."""
    fields = {seed: generate_field(site, seed, stop=0) for seed in seeds}
    jobs = [(seed, k) for seed, f in fields.items() for k in range(len(f.clusters))]
    rows = []
    for done, (seed, k) in enumerate(jobs, 1):
        s = gripper_test(robot, site, seed, k, sweep_summary=sweep_summary, field=fields[seed]).summary
        rows.append({"seed": seed, "cluster": k, "width_mm": s["cluster"]["width_mm"],
                     **{key: s[key] for key in SURVEY_COLUMNS[3:]}})
        if progress:
            progress(done, len(jobs))
    total = {key: sum(r[key] for r in rows) for key in ("mature_detached", "mature_total", "immature_detached",
                                                          "immature_total", "duration_s")}
    return {
        "clusters": len(rows), **{key: int(v) for key, v in total.items() if key != "duration_s"},
        "mature_detached_frac": total["mature_detached"] / total["mature_total"] if total["mature_total"] else 0.0,
        "immature_detached_frac": total["immature_detached"] / total["immature_total"] if total["immature_total"] else 0.0,
        "berries_per_min": total["mature_detached"] / (total["duration_s"] / 60) if total["duration_s"] > 0 else 0.0,
        "berries_per_min_median": float(np.median([r["berries_per_min"] for r in rows])) if rows else 0.0,
        "terminations": dict(Counter(r["termination"] for r in rows)),
        "rows": rows,
    }
