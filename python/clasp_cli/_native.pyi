"""
CLASP native kinematics core (Eigen, Ceres)
"""
from __future__ import annotations
import collections.abc
import numpy
import numpy.typing
import typing
__all__: list[str] = ['Chain', 'DHRow', 'DexterityOptions', 'IkMode', 'IkOptions', 'IkResult', 'IkStatus', 'JointType', 'ProfileFollower', 'achievable_directions', 'dexterity_cells', 'fibonacci_hemisphere', 'fk', 'follow_setpoints', 'frame_origins', 'frames', 'ik', 'ik_batch', 'jacobian', 'pose_residual_bounded', 'reach_range', 'solve_shoulder', 'task_objective', 'task_residual', 'task_starts', 'travel_axis']
class JointType:
    """
    Members:
    
      revolute
    
      prismatic
    """
    __members__: typing.ClassVar[dict[str, JointType]]
    prismatic: typing.ClassVar[JointType]
    revolute: typing.ClassVar[JointType]
    @typing.overload
    def __eq__(self, other: JointType) -> bool:
        ...
    @typing.overload
    def __eq__(self, other: typing.Any) -> bool:
        ...
    def __getstate__(self) -> int:
        ...
    def __hash__(self) -> int:
        ...
    def __index__(self) -> int:
        ...
    def __init__(self, value: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    def __int__(self) -> int:
        ...
    @typing.overload
    def __ne__(self, other: JointType) -> bool:
        ...
    @typing.overload
    def __ne__(self, other: typing.Any) -> bool:
        ...
    def __repr__(self) -> str:
        ...
    def __setstate__(self, state: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    def __str__(self) -> str:
        ...
    @property
    def name(self) -> str:
        ...
    @property
    def value(self) -> int:
        ...
class DHRow:
    type: JointType
    def __init__(self) -> None:
        ...
    @property
    def a(self) -> float:
        """
        m
        """
    @a.setter
    def a(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def alpha(self) -> float:
        """
        rad
        """
    @alpha.setter
    def alpha(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def d(self) -> float:
        """
        m: d offset (prismatic) or fixed d
        """
    @d.setter
    def d(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def lower(self) -> float:
        ...
    @lower.setter
    def lower(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def sign(self) -> float:
        """
        +1 or -1: how the joint variable enters
        """
    @sign.setter
    def sign(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def theta(self) -> float:
        """
        rad: theta offset (revolute) or fixed theta
        """
    @theta.setter
    def theta(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def upper(self) -> float:
        ...
    @upper.setter
    def upper(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
class Chain:
    def __init__(self, rows: collections.abc.Sequence[DHRow], travel_joint: typing.SupportsInt | typing.SupportsIndex, straight_wrist_joint: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    @property
    def has_shoulder_closed_form(self) -> bool:
        ...
    @property
    def lower(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[6, 1]"]:
        ...
    @property
    def upper(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[6, 1]"]:
        ...
class IkMode:
    """
    Members:
    
      pose
    
      task
    """
    __members__: typing.ClassVar[dict[str, IkMode]]
    pose: typing.ClassVar[IkMode]
    task: typing.ClassVar[IkMode]
    @typing.overload
    def __eq__(self, other: IkMode) -> bool:
        ...
    @typing.overload
    def __eq__(self, other: typing.Any) -> bool:
        ...
    def __getstate__(self) -> int:
        ...
    def __hash__(self) -> int:
        ...
    def __index__(self) -> int:
        ...
    def __init__(self, value: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    def __int__(self) -> int:
        ...
    @typing.overload
    def __ne__(self, other: IkMode) -> bool:
        ...
    @typing.overload
    def __ne__(self, other: typing.Any) -> bool:
        ...
    def __repr__(self) -> str:
        ...
    def __setstate__(self, state: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    def __str__(self) -> str:
        ...
    @property
    def name(self) -> str:
        ...
    @property
    def value(self) -> int:
        ...
class IkStatus:
    """
    Members:
    
      success
    
      out_of_reach
    
      joint_limits
    
      orientation_unreachable
    
      not_converged
    """
    __members__: typing.ClassVar[dict[str, IkStatus]]
    joint_limits: typing.ClassVar[IkStatus]
    not_converged: typing.ClassVar[IkStatus]
    orientation_unreachable: typing.ClassVar[IkStatus]
    out_of_reach: typing.ClassVar[IkStatus]
    success: typing.ClassVar[IkStatus]
    @typing.overload
    def __eq__(self, other: IkStatus) -> bool:
        ...
    @typing.overload
    def __eq__(self, other: typing.Any) -> bool:
        ...
    def __getstate__(self) -> int:
        ...
    def __hash__(self) -> int:
        ...
    def __index__(self) -> int:
        ...
    def __init__(self, value: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    def __int__(self) -> int:
        ...
    @typing.overload
    def __ne__(self, other: IkStatus) -> bool:
        ...
    @typing.overload
    def __ne__(self, other: typing.Any) -> bool:
        ...
    def __repr__(self) -> str:
        ...
    def __setstate__(self, state: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    def __str__(self) -> str:
        ...
    @property
    def name(self) -> str:
        ...
    @property
    def value(self) -> int:
        ...
class IkOptions:
    mode: IkMode
    def __init__(self) -> None:
        ...
    @property
    def max_iterations(self) -> int:
        ...
    @max_iterations.setter
    def max_iterations(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    @property
    def orientation_tolerance(self) -> float:
        """
        rad
        """
    @orientation_tolerance.setter
    def orientation_tolerance(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def position_tolerance(self) -> float:
        """
        m
        """
    @position_tolerance.setter
    def position_tolerance(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def scale_orientation(self) -> float:
        """
        rad
        """
    @scale_orientation.setter
    def scale_orientation(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def scale_position(self) -> float:
        """
        m
        """
    @scale_position.setter
    def scale_position(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def scale_straight_wrist(self) -> float:
        """
        rad
        """
    @scale_straight_wrist.setter
    def scale_straight_wrist(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def scale_travel_axis(self) -> float:
        """
        rad
        """
    @scale_travel_axis.setter
    def scale_travel_axis(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
class IkResult:
    def __repr__(self) -> str:
        ...
    @property
    def cost(self) -> float:
        ...
    @property
    def iterations(self) -> int:
        ...
    @property
    def orientation_error_rad(self) -> float:
        ...
    @property
    def position_error_m(self) -> float:
        ...
    @property
    def q(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[6, 1]"]:
        ...
    @property
    def reason(self) -> str:
        ...
    @property
    def starts(self) -> int:
        ...
    @property
    def status(self) -> IkStatus:
        ...
    @property
    def success(self) -> bool:
        ...
class ProfileFollower:
    """
    Joints that head for their setpoints on trapezoids re-planned each tick (the controllers' own profiles); rad or m, per s and s^2.
    """
    def __init__(self, q0: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], vmax: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], amax: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], lower: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], upper: typing.Annotated[numpy.typing.ArrayLike, numpy.float64]) -> None:
        ...
    def hold(self) -> None:
        """
        Stop as fast as the acceleration allows.
        """
    def set_target(self, setpoint: typing.Annotated[numpy.typing.ArrayLike, numpy.float64]) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[6, 1]"]:
        """
        The setpoint clipped to the limits, as set.
        """
    def tick(self, dt: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def amax(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[6, 1]"]:
        ...
    @property
    def moving(self) -> bool:
        ...
    @property
    def q(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[6, 1]"]:
        ...
    @property
    def target(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[6, 1]"]:
        ...
    @property
    def v(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[6, 1]"]:
        ...
    @property
    def vmax(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[6, 1]"]:
        ...
class DexterityOptions:
    def __init__(self) -> None:
        ...
    @property
    def threads(self) -> int:
        """
        0: all hardware threads
        """
    @threads.setter
    def threads(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    @property
    def wrist_step(self) -> float:
        """
        rad: grid spacing of q4 and q5 (at most)
        """
    @wrist_step.setter
    def wrist_step(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
def achievable_directions(chain: Chain, R: typing.SupportsFloat | typing.SupportsIndex, Z: typing.SupportsFloat | typing.SupportsIndex, directions: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], options: DexterityOptions = ...) -> numpy.typing.NDArray[numpy.bool]:
    """
    Which cluster-axis directions some configuration reaching (R, 0, Z) aligns y_T with, (N,) bool.
    """
def dexterity_cells(chain: Chain, positions: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], directions: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], options: DexterityOptions = ...) -> tuple[numpy.typing.NDArray[numpy.bool], numpy.typing.NDArray[numpy.float64]]:
    """
    (reachable (K,), rho (K,)) at cross-section positions (R, Z), GIL released, threaded over positions.
    """
def fibonacci_hemisphere(n: typing.SupportsInt | typing.SupportsIndex) -> numpy.typing.NDArray[numpy.float64]:
    """
    n uniform unit vectors over the upper hemisphere (Fibonacci lattice), (n, 3).
    """
def fk(chain: Chain, q: typing.Annotated[numpy.typing.ArrayLike, numpy.float64]) -> numpy.typing.NDArray[numpy.float64]:
    """
    Base-to-tool transform, (4, 4).
    """
def follow_setpoints(follower: ProfileFollower, setpoints: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], dt: typing.SupportsFloat | typing.SupportsIndex, settle_ticks: typing.SupportsInt | typing.SupportsIndex) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 6]"]:
    """
    One setpoint a tick, then up to settle_ticks towards the last while moving: the positions after every tick, the start first, (M, 6).
    """
def frame_origins(chain: Chain, Q: typing.Annotated[numpy.typing.ArrayLike, numpy.float64]) -> numpy.typing.NDArray[numpy.float64]:
    """
    The origins of the base and of the frame after each row, for N configurations: (N, 7, 3).
    """
def frames(chain: Chain, q: typing.Annotated[numpy.typing.ArrayLike, numpy.float64]) -> numpy.typing.NDArray[numpy.float64]:
    """
    Base-to-frame transforms, (7, 4, 4): base, then after each row.
    """
def ik(chain: Chain, T: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], q0: typing.Any = None, options: IkOptions = ...) -> IkResult:
    ...
def ik_batch(chain: Chain, T: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], q0: typing.Any = None, options: IkOptions = ..., threads: typing.SupportsInt | typing.SupportsIndex = 0) -> tuple[numpy.typing.NDArray[numpy.float64], numpy.typing.NDArray[numpy.bool], numpy.typing.NDArray[numpy.float64], numpy.typing.NDArray[numpy.float64]]:
    """
    Solve many targets with the GIL released: (Q (N, 6), success (N,), position_error_m, orientation_error_rad).
    """
def jacobian(chain: Chain, q: typing.Annotated[numpy.typing.ArrayLike, numpy.float64]) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[6, 6]"]:
    """
    Geometric Jacobian (6, 6) in the base frame: rows v (m), w (rad).
    """
def pose_residual_bounded(chain: Chain, T: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], x: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], options: IkOptions = ...) -> tuple[numpy.typing.NDArray[numpy.float64], numpy.typing.NDArray[numpy.float64]]:
    """
    Pose mode's residual (6,) over the sin-bounded parameters x (q = centre + half * sin(x)), as its solver sees it, and the analytic Jacobian dr/dx (6, 6).
    """
def reach_range(chain: Chain, options: DexterityOptions = ...) -> dict:
    """
    TCP distance from the elevation pivot: neutral wrist, and over all wrist postures.
    """
def solve_shoulder(chain: Chain, p: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], q_wrist: typing.Annotated[numpy.typing.ArrayLike, numpy.float64]) -> numpy.typing.NDArray[numpy.float64]:
    """
    All (q1, q2, q3) putting the TCP at p for wrist joints q4..q6, (k, 3), limits not applied.
    """
def task_objective(chain: Chain, T: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], q: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], options: IkOptions = ...) -> float:
    """
    SPEC 2.1's objective ||r(q)||^2 at q for target T.
    """
def task_residual(chain: Chain, T: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], q: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], options: IkOptions = ...) -> tuple[numpy.typing.NDArray[numpy.float64], numpy.typing.NDArray[numpy.float64]]:
    """
    SPEC 2.1's residual r(q) (10,) and its analytic Jacobian (10, 6).
    """
def task_starts(chain: Chain, T: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], q0: typing.Any = None) -> numpy.typing.NDArray[numpy.float64]:
    """
    The starts task mode solves from, (k, 6): closed-form shoulder, fixed seeds, warm start.
    """
def travel_axis(chain: Chain, q: typing.Annotated[numpy.typing.ArrayLike, numpy.float64]) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[3, 1]"]:
    """
    u(q): unit direction of dp/d(travel joint), (3,).
    """
