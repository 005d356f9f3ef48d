"""The `clasp` group: wires the subcommands and turns every ClaspError into one line."""

from __future__ import annotations

import sys

import click

from .. import __version__
from ..errors import ClaspError
from ..heap import bound_heap_arenas
from .calib import calib_group
from .calib_kinematics import kinematics_command
from .detect import detect_group
from .devices import devices_group
from .dexterity import dexterity_group
from .eval import eval_group
from .force import force_group
from .gripper import gripper_group
from .harvest import harvest_group
from .kinematics import fk_command, ik_command
from .perceive import perceive_command
from .robot import robot_group
from .sim import sim_group


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="clasp")
def cli() -> None:
    """CLASP: the toolkit of a cluster-level selective blueberry-picking robot."""


cli.add_command(fk_command)
cli.add_command(ik_command)
cli.add_command(robot_group)
cli.add_command(dexterity_group)
cli.add_command(devices_group)
cli.add_command(sim_group)
cli.add_command(force_group)
cli.add_command(gripper_group)
cli.add_command(harvest_group)
cli.add_command(perceive_command)
calib_group.add_command(kinematics_command)
cli.add_command(calib_group)
cli.add_command(detect_group)
cli.add_command(eval_group)


def main(argv: list[str] | None = None) -> None:
    bound_heap_arenas()
    try:
        # without standalone mode click returns a command's ctx.exit(code) instead of exiting
        code = cli.main(args=argv, standalone_mode=False)
        if isinstance(code, int) and code:
            sys.exit(code)
    except ClaspError as exc:
        click.echo(f"error: {exc}", err=True)
        sys.exit(2)
    except click.exceptions.Abort:
        click.echo("aborted", err=True)
        sys.exit(130)
    except click.ClickException as exc:
        exc.show()
        sys.exit(exc.exit_code)
    except click.exceptions.Exit as exc:
        sys.exit(exc.exit_code)
