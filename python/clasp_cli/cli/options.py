"""Options that several commands take, declared once: where results go, the robot and site
files, the backend and its device ports, the seed, the local scan's side looks."""

from __future__ import annotations

import click

from ..backends import NAMES as BACKEND_NAMES
from ..perception.detector_choice import DETECTORS


def options(*decorators):
    """One decorator applying several options, in the order listed (as --help shows them)."""

    def apply(f):
        for d in reversed(decorators):
            f = d(f)
        return f

    return apply


json_option = click.option(
    "--json", "as_json", is_flag=True, help="Print exactly one JSON object on stdout (progress and logs go to stderr)."
)
out_option = click.option(
    "--out",
    type=click.Path(file_okay=False),
    default=None,
    help="Write results to this folder instead of runs/<command>/<name>/.",
)
name_option = click.option(
    "--name", default=None, help="The run folder's name under runs/<command>/ (numbered when taken)."
)
robot_option = click.option(
    "--robot",
    "robot_file",
    type=click.Path(dir_okay=False),
    default=None,
    help="Robot file (default: calib/robot.yaml).",
)
seed_option = click.option("--seed", type=int, default=0, show_default=True, help="The simulated field's seed.")
run_outputs = options(out_option, name_option, json_option)


def site_option(default: str = "tifton", help: str = "Site name (calib/sites/<name>.yaml) or a site file."):
    return click.option("--site", default=default, show_default=True, help=help)


def backend_option(choices=BACKEND_NAMES, default: str = "sim", help: str | None = None):
    return click.option(
        "--backend",
        type=click.Choice(list(choices)),
        default=default,
        show_default=True,
        help=help or "sim: the simulator; emulated: the real drivers against emulated devices; hw: the robot.",
    )


def _kinematic_error(ctx, param, value):
    from ..backends.base import FROM_SITE
    from ..site import kinematic_error_seed

    if value is None:
        return FROM_SITE
    try:
        return kinematic_error_seed(value)
    except ValueError as exc:
        raise click.BadParameter(str(exc)) from None


kinematic_error_option = click.option(
    "--kinematic-error",
    default=None,
    callback=_kinematic_error,
    metavar="SEED|none",
    help="The simulated arm's error from the robot file (sim/kinematic_error.py): a seed, or none for the "
    "file exactly (default: the site's kinematic_error).",
)

dynamixel_port_option = click.option(
    "--port", default=None, help="The Dynamixel adapter's serial port (hw), e.g. /dev/ttyUSB0."
)
stepper_port_option = click.option(
    "--steppers", default=None, help="The stepper controller's serial port (hw), e.g. /dev/ttyACM0."
)
netft_option = click.option("--netft", default=None, help="Host name or address of the Net F/T box (hw).")

detector_option = click.option(
    "--detector",
    type=click.Choice(list(DETECTORS)),
    default="yolo",
    show_default=True,
    help="yolo: the site's learned detector (models/); oracle: the simulator's labels at the published "
    "detector's miss rates (docs/perception.md).",
)
side_looks_option = click.option(
    "--side-looks/--no-side-looks",
    default=True,
    show_default=True,
    help="Look at each cluster again from 25 deg either side and fuse the views into its estimate "
    "(--no-side-looks: the scan pose's look alone; quicker, coarser).",
)


def side_look_yaws(enabled: bool) -> tuple[float, ...]:
    from ..harvest.scanning import SIDE_LOOK_YAW_DEG

    return SIDE_LOOK_YAW_DEG if enabled else ()


def open_backend(name: str, robot, site, **options):
    """The backend `--backend` names, given the options a command parsed (BackendOptions' fields)."""
    from ..backends import BackendOptions
    from ..backends import open_backend as open_named

    return open_named(name, robot, site, BackendOptions(**options))
