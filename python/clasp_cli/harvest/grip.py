"""The gripper controller's parameters for one grip: the one place where the grip setpoint is
chosen (SPEC 6: from the cluster's size)."""

from __future__ import annotations

from dataclasses import replace

from ..control.gripper import GripperParams
from ..force.setpoint import GripWidth, SweepSetpoints
from ..robot import Robot
from ..site import Site


def grip_params(
    robot: Robot,
    site: Site,
    width_m: float | None = None,
    sweep: SweepSetpoints | None = None,
    prior: GripWidth | None = None,
) -> GripperParams:
    """The site's controller table on this robot's fingers, in SI, with the harvest goal
    current (the grip) that `sweep` recommends at the cluster's width; a width that is only an
    estimate is first weighed against the row's survey (`prior`). Without a sweep or a width,
    the site's own current offset."""
    params = replace(site.gripper, finger_travel_m=robot.model.gripper.finger_stroke_m)
    if sweep is None or width_m is None:
        return params
    if prior is not None:
        width_m = prior.for_estimate(width_m)
    return replace(params, current_offset_a=sweep.offset_a(width_m))
