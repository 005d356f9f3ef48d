"""Rendered camera frames: RGB, metric depth with the camera's noise and holes, and the
segmentation that gives each berry's visible pixels, hence labels with occlusion."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import mujoco
import numpy as np

from ..devices.camera_model import CameraModel
from ..devices.ports import CameraFrame, Intrinsics
from .field import Field
from .world import SimWorld

MIN_VISIBLE_FRACTION = 0.2  # a berry less visible than this is not labelled (SPEC 4)
CLUSTER_VISIBLE_FRACTION = 0.3  # a cluster counts as seen when this share of its berries is labelled


class RenderContext:
    """An offscreen GL context and MuJoCo's render context in it, made for one model and kept
    for the next model of the same make-up: a harvest opens a new model at every stop (its own
    leaves), and on Mesa a render context cost 0.17 s to make where re-uploading the stop's
    meshes costs 0.03 s (14 of them made a session, 2.5 s). What a render context holds of its
    model is its meshes, height fields and textures: a model with as many meshes and height
    fields, the same textures and the same visual quality gets them uploaded into a kept one."""

    def __init__(self, model: mujoco.MjModel, width: int, height: int):
        self.size, self.make_up = (width, height), make_up(model)
        self.gl = mujoco.GLContext(width, height)
        self.gl.make_current()
        # the smallest font: no frame carries text, and the 150% one took 130 of a context's 200 ms
        self.context = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_50)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self.context)
        self.context.readDepthMap = mujoco.mjtDepthMap.mjDEPTH_ZEROFAR  # the buffer _metric converts

    def take_up(self, model: mujoco.MjModel) -> None:
        self.gl.make_current()
        for mesh in range(model.nmesh):
            mujoco.mjr_uploadMesh(model, self.context, mesh)
        for hfield in range(model.nhfield):
            mujoco.mjr_uploadHField(model, self.context, hfield)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self.context)

    def free(self) -> None:
        self.gl.make_current()
        self.context.free()
        self.gl.free()


def make_up(model: mujoco.MjModel) -> tuple:
    """What a render context bakes in of a model besides its meshes and height fields."""
    q, g = model.vis.quality, model.vis.global_
    textures = hashlib.blake2b(model.tex_data.tobytes(), digest_size=16)
    for a in (model.tex_type, model.tex_width, model.tex_height, model.tex_nchannel):
        textures.update(a.tobytes())
    return (
        model.nmesh,
        model.nhfield,
        model.nskin,
        model.nflex,
        textures.digest(),
        (q.shadowsize, q.offsamples, q.numslices, q.numstacks, q.numquads, g.offwidth, g.offheight),
    )


KEPT_CONTEXTS = 4  # closed renderers' contexts kept for the next stop's (a harvest has two cameras)
_kept: list[RenderContext] = []


def render_context(model: mujoco.MjModel, width: int, height: int) -> RenderContext:
    """A kept render context that serves this model, its meshes uploaded, or a new one."""
    wanted = ((width, height), make_up(model))
    for k, ctx in enumerate(_kept):
        if (ctx.size, ctx.make_up) == wanted:
            del _kept[k]
            ctx.take_up(model)
            return ctx
    return RenderContext(model, width, height)


def keep(ctx: RenderContext) -> None:
    _kept.insert(0, ctx)
    while len(_kept) > KEPT_CONTEXTS:
        _kept.pop().free()


@dataclass(frozen=True)
class BerryLabel:
    berry: int
    cluster: int
    mature: bool
    box: tuple[int, int, int, int]  # x0, y0, x1, y1 (pixels, inclusive)
    visible_px: int
    visible_fraction: float


class CameraRenderer:
    """One camera of the world at the camera model's resolution (or scaled by `scale`).

    Built on MuJoCo's public rendering calls rather than mujoco.Renderer, which updates and
    renders the scene again for each buffer it returns: here one scene update serves the
    frame, a lit pass gives the colour, and one segmentation pass gives both the depth and the
    berry ids (read together from its framebuffer). Depth must come from a segmentation pass,
    as mujoco.Renderer takes it: the lit pass's depth buffer differs (the far background reads
    near). With no GPU the passes are drawn by Mesa on the CPU, and the bush's geoms make
    each one cost."""

    def __init__(self, world: SimWorld, name: str, model: CameraModel, scale: float = 1.0):
        self.world, self.name, self.model = world, name, model
        self.width = int(round(model.intrinsics.width * scale))
        self.height = int(round(model.intrinsics.height * scale))
        self.scale = scale
        self._render = render_context(world.model, self.width, self.height)
        self._gl, self._context = self._render.gl, self._render.context
        # room for every geom of the scene: a full buffer silently drops some
        self._scene = mujoco.MjvScene(world.model, maxgeom=world.model.ngeom + world.canopy_model.ngeom + 500)
        self._perturb = mujoco.MjvPerturb()
        self._canopy_alpha = world.canopy_model.geom_rgba[:, 3].copy()
        self._canopy_from = 0  # the scene's first canopy geom, after the robot's
        self._canopy_drawn = np.zeros(0, np.int64)  # canopy geom ids in scene order from there
        self._rect = mujoco.MjrRect(0, 0, self.width, self.height)
        self._option = mujoco.MjvOption()
        self._camera = mujoco.MjvCamera()
        self._camera.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._camera.fixedcamid = world.model.camera(name).id
        extent = world.model.stat.extent
        self._near = np.float32(world.model.vis.map.znear * extent)
        self._far = np.float32(world.model.vis.map.zfar * extent)

    def close(self) -> None:
        """The render context goes back to be kept for the next model (see RenderContext)."""
        if self._render is not None:
            keep(self._render)
            self._render = self._gl = self._context = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def intrinsics(self) -> Intrinsics:
        # OpenGL's image centre lies between pixels: at (W - 1) / 2 in OpenCV's convention, where
        # pixel k's centre is at k (board corners rendered here land within 0.02 px of it).
        k = self.model.intrinsics
        return Intrinsics(
            self.width, self.height, k.fx * self.scale, k.fy * self.scale, (self.width - 1) / 2, (self.height - 1) / 2
        )

    def _update(self) -> None:
        """The robot's model as it stands (its stepped copy of the bush is in a group MuJoCo's
        default options do not draw), then the drawn canopy's geoms, posed as the stepped
        ones stand, that the camera can see: MuJoCo leaves out a geom of zero alpha, and one
        whose bounding sphere lies outside the view would draw no pixel."""
        self._gl.make_current()
        world = self.world
        world.pose_canopy()
        mujoco.mjv_updateScene(
            world.model, world.data, self._option, None, self._camera, mujoco.mjtCatBit.mjCAT_ALL, self._scene
        )
        self._canopy_from = self._scene.ngeom
        canopy, rgba = world.canopy_model, world.canopy_model.geom_rgba
        seen = self._in_view(world.canopy_data.geom_xpos, canopy.geom_rbound) & (self._canopy_alpha > 0)
        rgba[~seen, 3] = 0
        try:
            mujoco.mjv_addGeoms(
                canopy, world.canopy_data, self._option, self._perturb, mujoco.mjtCatBit.mjCAT_ALL, self._scene
            )
        finally:
            rgba[:, 3] = self._canopy_alpha
        self._canopy_drawn = np.flatnonzero(seen)
        if self._scene.ngeom - self._canopy_from != self._canopy_drawn.size:
            raise RuntimeError("the scene's buffer dropped canopy geoms")

    def _in_view(self, centres: np.ndarray, radii: np.ndarray) -> np.ndarray:
        """Which spheres reach into the camera's view (its four side planes and the space in
        front of it), with a millimetre to spare."""
        cam = self._camera.fixedcamid
        R = self.world.data.cam_xmat[cam].reshape(3, 3)
        p = (centres - self.world.data.cam_xpos[cam]) @ R  # MuJoCo's camera frame: looks along -z, y up
        half_v = np.radians(self.world.model.cam_fovy[cam]) / 2
        half_h = np.arctan(np.tan(half_v) * self.width / self.height)
        r = radii + 1e-3
        x, y, z = np.abs(p[:, 0]), np.abs(p[:, 1]), p[:, 2]
        return (z < r) & (x * np.cos(half_h) + z * np.sin(half_h) < r) & (y * np.cos(half_v) + z * np.sin(half_v) < r)

    def _pass(self, segment: bool, depth: bool) -> tuple[np.ndarray, np.ndarray | None]:
        """One pass over the scene as last updated: colour (or segment ids), and depth if asked."""
        flags = self._scene.flags
        flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = segment
        flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = segment
        rgb = np.empty((self.height, self.width, 3), np.uint8)
        z = np.empty((self.height, self.width), np.float32) if depth else None
        mujoco.mjr_render(self._rect, self._scene, self._context)
        mujoco.mjr_readPixels(rgb, z, self._rect, self._context)
        return np.flipud(rgb), None if z is None else self._metric(np.flipud(z))

    def _metric(self, z: np.ndarray) -> np.ndarray:
        """Metric depth from the reversed-Z buffer, as mujoco.Renderer converts it."""
        near, far = self._near, self._far
        c = np.float32(-0.5) * (-(far + near) / (far - near)) - np.float32(0.5)
        d = np.float32(-0.5) * (-(np.float32(2) * far * near) / (far - near))
        return (d / (z.astype(np.float64) + c)).astype(np.float32)

    def _berry_map(self, ids: np.ndarray) -> np.ndarray:
        """Per pixel, the id of the berry seen there, or -1, from a segmentation pass's colours."""
        seg = ids.astype(np.int64)
        seg = seg[..., 0] + (seg[..., 1] << 8) + (seg[..., 2] << 16)  # the scene geom's index + 1; 0: background
        # berries are canopy geoms, drawn in the order of _canopy_drawn from _canopy_from on
        berry_of_segid = np.full(self._scene.ngeom + 1, -1, np.int64)
        berry_of_segid[self._canopy_from + 1 :] = self.world.berry_of_geom[self._canopy_drawn]
        return berry_of_segid[np.clip(seg, 0, self._scene.ngeom)]

    def berry_map(self) -> np.ndarray:
        self._update()
        return self._berry_map(self._pass(segment=True, depth=False)[0])

    def noisy_depth(self, depth: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        d = self.model.depth
        z = depth.astype(np.float64)
        noisy = z + rng.normal(size=z.shape) * d.sigma_m(z)
        # holes: at depth edges (with some probability) and outside the working range
        edge = np.zeros(z.shape, bool)
        edge[:, 1:] |= np.abs(np.diff(z, axis=1)) > d.edge_jump_m
        edge[1:, :] |= np.abs(np.diff(z, axis=0)) > d.edge_jump_m
        holes = (edge & (rng.random(z.shape) < d.edge_hole_probability)) | (z < d.min_m) | (z > d.max_m)
        noisy[holes] = np.nan
        return noisy.astype(np.float32)

    def labels(self) -> list[BerryLabel]:
        """The berry labels alone (one segmentation render)."""
        frame = CameraFrame(
            self.world.time,
            np.zeros((0, 0, 3), np.uint8),
            np.zeros((0, 0), np.float32),
            self.intrinsics(),
            self.world.camera_pose(self.name),
            extra={"berry_map": self.berry_map()},
        )
        return berry_labels(self.world, frame)

    def grab(self, rng: np.random.Generator, with_depth: bool = True, with_labels: bool = True) -> CameraFrame:
        """A frame; with its berry map and labels unless `with_labels` is off: the learned
        detector and the harvest need neither, only the oracle and scoring."""
        self._update()
        rgb, _ = self._pass(segment=False, depth=False)
        ids, depth = self._pass(segment=True, depth=True) if with_depth or with_labels else (None, None)
        depth = self.noisy_depth(depth, rng) if with_depth else np.full(rgb.shape[:2], np.nan, np.float32)
        T = self.world.camera_pose(self.name)
        frame = CameraFrame(self.world.time, rgb, depth, self.intrinsics(), T)
        if with_labels:
            frame.extra["berry_map"] = self._berry_map(ids)
            frame.extra["labels"] = berry_labels(self.world, frame)
        return frame


def project(T_base_cam: np.ndarray, intr, p_base: np.ndarray) -> np.ndarray:
    """Pixel (u, v) and depth z of base-frame points, (N, 3) -> (N, 3)."""
    p = (np.asarray(p_base, float) - T_base_cam[:3, 3]) @ T_base_cam[:3, :3]
    z = p[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        u = intr.fx * p[:, 0] / z + intr.cx
        v = intr.fy * p[:, 1] / z + intr.cy
    return np.column_stack([u, v, z])


def expected_pixels(u, v, r_px, width, height) -> int:
    """Pixels of the projected disc that fall inside the image (OpenCV's convention: pixel
    k's centre at k)."""
    x0, x1 = max(0, int(np.floor(u - r_px))), min(width - 1, int(np.ceil(u + r_px)))
    y0, y1 = max(0, int(np.floor(v - r_px))), min(height - 1, int(np.ceil(v + r_px)))
    if x1 < x0 or y1 < y0:
        return 0
    xs, ys = np.meshgrid(np.arange(x0, x1 + 1), np.arange(y0, y1 + 1))
    return int(np.count_nonzero((xs - u) ** 2 + (ys - v) ** 2 <= r_px**2))


def berry_labels(world: SimWorld, frame: CameraFrame) -> list[BerryLabel]:
    berry_map = frame.extra["berry_map"]
    intr = frame.intrinsics
    ids, counts = np.unique(berry_map[berry_map >= 0], return_counts=True)
    if ids.size == 0:
        return []
    berries = world.field.berries
    uvz = project(frame.T_base_cam, intr, np.array([berries[i].p for i in ids]))
    labels = []
    for bid, n, (u, v, z) in zip(ids, counts, uvz):
        b = berries[bid]
        if z <= 0:
            continue
        expected = expected_pixels(u, v, intr.fy * (b.diameter_m / 2) / z, intr.width, intr.height)
        fraction = n / max(expected, 1)
        if fraction < MIN_VISIBLE_FRACTION:
            continue
        ys, xs = np.nonzero(berry_map == bid)
        labels.append(
            BerryLabel(
                int(bid),
                b.cluster,
                b.mature,
                (int(xs.min()), int(ys.min()), int(xs.max()), int(ys.max())),
                int(n),
                float(min(fraction, 1.0)),
            )
        )
    return labels


def cluster_visibility(field: Field, labels: list[BerryLabel]) -> dict[int, bool]:
    seen: dict[int, int] = {}
    for lab in labels:
        seen[lab.cluster] = seen.get(lab.cluster, 0) + 1
    return {c.id: seen.get(c.id, 0) >= CLUSTER_VISIBLE_FRACTION * len(c.berries) for c in field.clusters}
