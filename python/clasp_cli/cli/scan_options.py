"""The local scan's option shared by `clasp harvest` and `clasp perceive`, so that perceive
scores the scan the harvest runs."""

from __future__ import annotations

import click

side_looks_option = click.option(
    "--side-looks/--no-side-looks", default=True, show_default=True,
    help="Look at each cluster again from 25 deg either side and fuse the views into its estimate "
         "(--no-side-looks: the scan pose's look alone; quicker, coarser).")


def side_look_yaws(enabled: bool) -> tuple[float, ...]:
    from ..harvest.scanning import SIDE_LOOK_YAW_DEG
    return SIDE_LOOK_YAW_DEG if enabled else ()
