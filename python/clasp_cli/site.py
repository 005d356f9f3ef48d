"""Site files (calib/sites/<site>.yaml): what is specific to a place and a machine, loaded
into typed sections in SI, each parsed by the layer that owns it (the gripper controller's
table by control.gripper, the grip setpoint by force.setpoint, the hand-eye results by
devices.handeye_file) and validated before anything moves."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from .config import Spread, fail, mapping, number, read_yaml_mapping, text, unknown_keys, vector
from .control.gripper import GripperParams
from .devices.handeye_file import load_result
from .force.setpoint import GripWidth, SweepSetpoints, read_sweep_setpoints
from .paths import project_root
from .transforms import look_at, rpy_matrix


@dataclass(frozen=True)
class Cultivar:
    name: str
    type: str
    share: float
    berry_diameter_m: Spread
    berries_min: int
    berries_max: int
    mature_fraction: Spread


@dataclass(frozen=True)
class CanopyMechanics:
    """How the bush pushes back (sim/canopy_physics.py states where each value comes from)."""

    cane_modulus_pa: float  # Young's modulus of green cane wood
    wood_density_kg_m3: float
    cane_segments: int  # capsules a cane is built of, each on a spring joint
    damping_ratio: float  # of each cane joint's own sway mode
    arm_contact_threshold_n: float  # a contact on the arm above this is a collision event


@dataclass(frozen=True)
class Canopy:
    front_x_m: float
    depth_m: float
    width_m: float
    cluster_z_m: tuple[float, float]
    clusters_min: int
    clusters_max: int
    cluster_tilt_rad: Spread
    canes_min: int
    canes_max: int
    cane_radius_m: float
    leaf_density_per_m3: float
    leaf_length_m: Spread
    leaf_width_ratio: float
    mechanics: CanopyMechanics


@dataclass(frozen=True)
class Light:
    hours: tuple[float, float]
    solar_noon: float
    max_sun_elevation_rad: float


@dataclass(frozen=True)
class CameraMount:
    model: str
    T: np.ndarray  # (4, 4): T_base_cam (global) or T_tool_cam (eye-in-hand), OpenCV optical frame: as built
    # the hand-eye calibration's answer (same frames), which perception uses where given
    T_calibrated: np.ndarray | None = None
    handeye: Path | None = None

    @property
    def T_believed(self) -> np.ndarray:
        """The mount perception works with: the calibration's where there is one."""
        return self.T if self.T_calibrated is None else self.T_calibrated


@dataclass(frozen=True)
class DetectorSettings:
    weights: Path  # exported .onnx (ONNX Runtime) or .pt (PyTorch)
    conf: dict[str, float]  # per camera ("global", "eye_in_hand"): the confidence a box needs
    imgsz: dict[str, int]  # per camera: the frame's long side at the model's input
    # per camera, where given: sliced inference in slices of this side (perception/sliced.py)
    slice_px: dict[str, int] = field(default_factory=dict)


@dataclass(frozen=True)
class Site:
    name: str
    kind: str
    platform_height_m: float
    cultivars: tuple[Cultivar, ...]
    semi_mature_share: float
    detach_mature_n: Spread
    detach_immature_n: Spread
    canopy: Canopy
    light: Light
    global_camera: CameraMount
    eye_in_hand_camera: CameraMount
    gripper: GripperParams  # SPEC 5.4's table: the defaults, less what the site file changes
    sweep: SweepSetpoints | None  # a `clasp force sweep` summary: grip setpoints by cluster width
    grip_width: GripWidth | None  # where absent, the setpoint follows the estimated width alone
    detector: DetectorSettings | None  # the learned detector (`--detector yolo`)
    source: Path
    # the seed of the simulated arm's kinematic error (sim/kinematic_error.py); None: the
    # simulator's arm is the robot file exactly
    kinematic_error: int | None = None


def _spread(path, where, parent, key, scale=1.0, low=0.0) -> Spread:
    m = mapping(path, where, parent, key)
    unknown_keys(path, f"{where}.{key}", m, ("mean", "sd"))
    return Spread(
        number(path, f"{where}.{key}", m, "mean", low=low) * scale,
        number(path, f"{where}.{key}", m, "sd", low=0) * scale,
    )


# The most of each count a bush section in front of the robot can hold (a denser one is a typo
# that would hang the field's generation): clusters and canes per stop, berries per cluster.
MAX_COUNT = {"clusters_per_stop": 200, "canes_per_stop": 100, "berries_per_cluster": 200}


def _range(path, where, parent, key) -> tuple[int, int]:
    m = mapping(path, where, parent, key)
    unknown_keys(path, f"{where}.{key}", m, ("min", "max"))
    most = MAX_COUNT[key]
    lo = int(number(path, f"{where}.{key}", m, "min", low=0, high=most))
    hi = int(number(path, f"{where}.{key}", m, "max", low=0, high=most))
    if lo > hi:
        raise fail(path, f"{where}.{key}", f"'min' ({lo}) is greater than 'max' ({hi})")
    return lo, hi


def _cultivars(path, doc) -> tuple[Cultivar, ...]:
    rows = doc.get("cultivars")
    if not isinstance(rows, list) or not rows:
        raise fail(path, "cultivars", "must be a non-empty list")
    out = []
    for i, row in enumerate(rows):
        where = f"cultivars[{i}]"
        if not isinstance(row, dict):
            raise fail(path, where, "must be a mapping")
        unknown_keys(
            path, where, row, ("name", "type", "share", "berry_diameter_mm", "berries_per_cluster", "mature_fraction")
        )
        lo, hi = _range(path, where, row, "berries_per_cluster")
        if lo < 1:
            raise fail(path, f"{where}.berries_per_cluster", "a cluster needs at least one berry")
        out.append(
            Cultivar(
                text(path, where, row, "name"),
                text(path, where, row, "type"),
                number(path, where, row, "share", low=0, high=1),
                _spread(path, where, row, "berry_diameter_mm", 1e-3, low=1),
                lo,
                hi,
                _spread(path, where, row, "mature_fraction", low=0),
            )
        )
    total = sum(c.share for c in out)
    if abs(total - 1.0) > 0.02:
        raise fail(path, "cultivars", f"shares must add up to 1, they add up to {total:g}")
    return tuple(out)


def _canopy(path, doc) -> Canopy:
    c = mapping(path, "top level", doc, "canopy")
    keys = (
        "front_x_m",
        "depth_m",
        "width_m",
        "cluster_z_m",
        "clusters_per_stop",
        "cluster_tilt_deg",
        "canes_per_stop",
        "cane_radius_mm",
        "leaf_density_per_m3",
        "leaf_length_mm",
        "leaf_width_ratio",
        "mechanics",
    )
    unknown_keys(path, "canopy", c, keys)
    z = vector(path, "canopy", c, "cluster_z_m", 2)
    if z[0] > z[1]:
        raise fail(path, "canopy", "cluster_z_m must be [low, high]")
    clusters, canes = _range(path, "canopy", c, "clusters_per_stop"), _range(path, "canopy", c, "canes_per_stop")
    return Canopy(
        number(path, "canopy", c, "front_x_m", low=0.1),
        number(path, "canopy", c, "depth_m", low=0.01),
        number(path, "canopy", c, "width_m", low=0.05),
        (z[0], z[1]),
        clusters[0],
        clusters[1],
        _spread(path, "canopy", c, "cluster_tilt_deg", math.radians(1)),
        canes[0],
        canes[1],
        number(path, "canopy", c, "cane_radius_mm", low=1) / 1000,
        number(path, "canopy", c, "leaf_density_per_m3", low=0),
        _spread(path, "canopy", c, "leaf_length_mm", 1e-3, low=5),
        number(path, "canopy", c, "leaf_width_ratio", low=0.05, high=1),
        _mechanics(path, c),
    )


def _mechanics(path, canopy) -> CanopyMechanics:
    m = mapping(path, "canopy", canopy, "mechanics")
    where = "canopy.mechanics"
    keys = (
        "cane_modulus_gpa",
        "wood_density_kg_m3",
        "cane_segments",
        "damping_ratio",
        "arm_contact_threshold_n",
    )
    unknown_keys(path, where, m, keys)
    segments = number(path, where, m, "cane_segments", low=2, high=20)
    if segments != int(segments):
        raise fail(path, where, f"'cane_segments' must be a whole number, got {segments:g}")
    return CanopyMechanics(
        number(path, where, m, "cane_modulus_gpa", low=0.01, high=30) * 1e9,
        number(path, where, m, "wood_density_kg_m3", low=100, high=2000),
        int(segments),
        number(path, where, m, "damping_ratio", low=0.005, high=2),
        number(path, where, m, "arm_contact_threshold_n", low=0.01, high=1000),
    )


def _mount(path, cams, key) -> CameraMount:
    m = mapping(path, "cameras", cams, key)
    where = f"cameras.{key}"
    model = text(path, where, m, "model")
    if key == "global":
        unknown_keys(path, where, m, ("model", "xyz_m", "look_at_m", "handeye"))
        T = look_at(vector(path, where, m, "xyz_m", 3), vector(path, where, m, "look_at_m", 3))
    else:
        unknown_keys(path, where, m, ("model", "xyz_mm", "rpy_deg", "handeye"))
        T = np.eye(4)
        T[:3, :3] = rpy_matrix(*np.radians(vector(path, where, m, "rpy_deg", 3)))
        T[:3, 3] = np.array(vector(path, where, m, "xyz_mm", 3)) / 1000
    if "handeye" not in m:
        return CameraMount(model, T)
    handeye = project_root() / text(path, where, m, "handeye")
    if not handeye.is_file():
        raise fail(path, f"{where}.handeye", f"{handeye} does not exist (`clasp calib handeye solve` writes it)")
    return CameraMount(model, T, load_result(handeye, "eye-to-hand" if key == "global" else "eye-in-hand"), handeye)


def _force_sweep(path: Path, doc) -> SweepSetpoints | None:
    if "force_sweep" not in doc:
        return None
    sweep = project_root() / text(path, "top level", doc, "force_sweep")
    if not sweep.is_file():
        raise fail(path, "force_sweep", f"{sweep} does not exist (a `clasp force sweep` summary.json)")
    return read_sweep_setpoints(sweep)


def _grip_width(path: Path, doc) -> GripWidth | None:
    if "grip_width_mm" not in doc:
        return None
    g = mapping(path, "top level", doc, "grip_width_mm")
    unknown_keys(path, "grip_width_mm", g, ("survey", "estimate_sd", "estimate_bias"))
    survey = _spread(path, "grip_width_mm", g, "survey", scale=1e-3)
    estimate_sd = number(path, "grip_width_mm", g, "estimate_sd", low=0) * 1e-3
    if survey.sd <= 0 or estimate_sd <= 0:
        raise fail(path, "grip_width_mm", "survey.sd and estimate_sd must be above 0 (they weigh the two widths)")
    return GripWidth(survey, estimate_sd, number(path, "grip_width_mm", g, "estimate_bias", default=0) * 1e-3)


def _detector(path: Path, doc) -> DetectorSettings | None:
    if "detector" not in doc:
        return None
    d = mapping(path, "top level", doc, "detector")
    unknown_keys(path, "detector", d, ("weights", "conf", "imgsz", "slice_px"))
    sizes, confs = mapping(path, "detector", d, "imgsz"), mapping(path, "detector", d, "conf")
    unknown_keys(path, "detector.imgsz", sizes, ("global", "eye_in_hand"))
    unknown_keys(path, "detector.conf", confs, ("global", "eye_in_hand"))
    imgsz, conf = {}, {}
    for cam in ("global", "eye_in_hand"):
        n = number(path, "detector.imgsz", sizes, cam, low=32)
        if n % 32:
            raise fail(path, f"detector.imgsz.{cam}", f"must be a multiple of 32 (the model's stride), got {n:g}")
        imgsz[cam] = int(n)
        conf[cam] = number(path, "detector.conf", confs, cam, low=0, high=1)
    slices = mapping(path, "detector", d, "slice_px") if "slice_px" in d else {}
    unknown_keys(path, "detector.slice_px", slices, ("global", "eye_in_hand"))
    slice_px = {cam: int(number(path, "detector.slice_px", slices, cam, low=64, high=4096)) for cam in slices}
    return DetectorSettings(project_root() / text(path, "detector", d, "weights"), conf, imgsz, slice_px)


def load_site(name_or_path: str | Path) -> Site:
    """A site by name (calib/sites/<name>.yaml) or by path; validated."""
    p = Path(name_or_path)
    path = p if p.suffix in (".yaml", ".yml") else project_root() / "calib" / "sites" / f"{name_or_path}.yaml"
    doc = read_yaml_mapping(path, "site file")
    unknown_keys(
        path,
        "top level",
        doc,
        (
            "name",
            "kind",
            "description",
            "platform_height_m",
            "cultivars",
            "semi_mature_share",
            "detachment_force_n",
            "canopy",
            "light",
            "cameras",
            "gripper_controller",
            "force_sweep",
            "grip_width_mm",
            "detector",
            "kinematic_error",
        ),
    )
    controller = doc.get("gripper_controller") or {}
    if not isinstance(controller, dict):
        raise fail(path, "gripper_controller", "must be a mapping")
    det = mapping(path, "top level", doc, "detachment_force_n")
    unknown_keys(path, "detachment_force_n", det, ("mature", "immature"))
    light = mapping(path, "top level", doc, "light")
    unknown_keys(path, "light", light, ("hours", "solar_noon", "max_sun_elevation_deg"))
    hours = vector(path, "light", light, "hours", 2)
    if not (0 <= hours[0] <= hours[1] <= 24):
        raise fail(path, "light", "hours must be [start, end] within 0..24")
    cams = mapping(path, "top level", doc, "cameras")
    unknown_keys(path, "cameras", cams, ("global", "eye_in_hand"))
    return Site(
        name=text(path, "top level", doc, "name"),
        kind=text(path, "top level", doc, "kind", ("field", "bench")),
        platform_height_m=number(path, "top level", doc, "platform_height_m", low=0),
        cultivars=_cultivars(path, doc),
        semi_mature_share=number(path, "top level", doc, "semi_mature_share", low=0, high=1),
        detach_mature_n=_spread(path, "detachment_force_n", det, "mature"),
        detach_immature_n=_spread(path, "detachment_force_n", det, "immature"),
        canopy=_canopy(path, doc),
        light=Light(
            (hours[0], hours[1]),
            number(path, "light", light, "solar_noon", low=0, high=24),
            math.radians(number(path, "light", light, "max_sun_elevation_deg", low=0, high=90)),
        ),
        global_camera=_mount(path, cams, "global"),
        eye_in_hand_camera=_mount(path, cams, "eye_in_hand"),
        gripper=GripperParams.from_mapping(controller, path),
        sweep=_force_sweep(path, doc),
        grip_width=_grip_width(path, doc),
        detector=_detector(path, doc),
        source=path,
        kinematic_error=_kinematic_error(path, doc),
    )


def with_robot_mounts(site: Site, robot_model) -> Site:
    """The site with a calibrated robot file's own hand-eye results in place of its mounts'
    calibrations: mounts solved with one table do not fit another (`clasp calib kinematics`)."""
    files = dict(robot_model.handeye)
    cameras = {"eye-to-hand": "global_camera", "eye-in-hand": "eye_in_hand_camera"}
    changed = {
        field: replace(getattr(site, field), T_calibrated=load_result(files[camera], camera), handeye=files[camera])
        for camera, field in cameras.items()
        if camera in files
    }
    return replace(site, **changed) if changed else site


def kinematic_error_seed(value) -> int | None:
    """A kinematic-error setting (site file or --kinematic-error): a whole-number seed, or none."""
    if value is None or (isinstance(value, str) and value.strip().lower() == "none"):
        return None
    if isinstance(value, str) and value.strip().isdigit():
        return int(value)
    if isinstance(value, int) and not isinstance(value, bool) and value >= 0:
        return value
    raise ValueError(f"must be a whole-number seed (0 or more) or none, got {value!r}")


def _kinematic_error(path: Path, doc) -> int | None:
    try:
        return kinematic_error_seed(doc.get("kinematic_error"))
    except ValueError as exc:
        raise fail(path, "kinematic_error", str(exc)) from None
