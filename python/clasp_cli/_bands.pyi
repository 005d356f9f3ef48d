"""
The gripper bench's band physics over MuJoCo's C API
"""
from __future__ import annotations
import collections.abc
import numpy
import numpy.typing
import typing
__all__: list[str] = ['Bands']
class Bands:
    def __init__(self, model: typing.Any, data: typing.Any, band_geom: typing.Annotated[collections.abc.Sequence[typing.SupportsInt | typing.SupportsIndex], "FixedSize(2)"], sphere_geom: typing.SupportsInt | typing.SupportsIndex, geom: typing.Annotated[numpy.typing.ArrayLike, numpy.int32], body: typing.Annotated[numpy.typing.ArrayLike, numpy.int32], weld: typing.Annotated[numpy.typing.ArrayLike, numpy.int32], detach_force_n: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], roll_off_s: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], closing_axis: typing.Annotated[collections.abc.Sequence[typing.SupportsFloat | typing.SupportsIndex], "FixedSize(3)"], down_band: typing.Annotated[collections.abc.Sequence[typing.SupportsFloat | typing.SupportsIndex], "FixedSize(3)"], mu: typing.SupportsFloat | typing.SupportsIndex, saturation_n: typing.SupportsFloat | typing.SupportsIndex) -> None:
        """
        The bands of a bench model: its two band geoms, the sphere's geom (-1: none) and per berry its geom, body, weld, detachment force and roll-off; the closing axis and the way to the net in the bench's world; the traction law min(mu N, saturation_n).
        """
    def step(self, n: typing.SupportsInt | typing.SupportsIndex, advance_s: typing.SupportsFloat | typing.SupportsIndex) -> tuple[numpy.typing.NDArray[numpy.float64], numpy.typing.NDArray[numpy.float64]]:
        """
        n physics steps, the bands rolling each berry they pull hard enough by advance_s (0: the bands stand): the time after each step and the bands' pull on the sphere then, (n,) each.
        """
    @property
    def attached(self) -> numpy.typing.NDArray[numpy.bool]:
        """
        Which berries still hang on their pedicels, in the order given.
        """
