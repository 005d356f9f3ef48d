"""The serial-port options of every command that can talk to the robot (--backend hw)."""

from __future__ import annotations

import click

dynamixel_port_option = click.option(
    "--port", default=None, help="The Dynamixel adapter's serial port (hw), e.g. /dev/ttyUSB0.")
stepper_port_option = click.option(
    "--steppers", default=None, help="The stepper controller's serial port (hw), e.g. /dev/ttyACM0.")
