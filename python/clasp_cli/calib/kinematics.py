"""Kinematic calibration: the arm's DH table, the camera mounts and the board poses solved
together from hand-eye capture folders (eye-in-hand, eye-to-hand, or both).

Unknowns: the corrections to the table's parameters that the poses determine (calib/dh_params.py),
per folder the mount X and the board Y (calib/closed_forms.py's chain), per view a small
correction dq to the recorded joints. Residuals, in units of their standard deviation:
    corners:  (project(K, dist, X^-1 G(q + dq)^-1 Y P_k) - u_k) / sigma_px
    prior:    dq / sigma_q                      (the encoders' noise)
With no parameter free this is the hand-eye bundle adjustment (calib/bundle.py) of each
folder on its own: the nominal table's answer, which the calibration is compared with.

Which parameters the poses determine: the parameter columns of the Jacobian, each scaled by
the error its parameter may plausibly carry (dh_params.PRIOR) and with what the mounts,
boards and joint corrections can explain projected out, go through a QR decomposition with
column pivoting (the usual way of finding a robot's identifiable base parameters: Khalil and
Dombre, Modeling, Identification and Control of Robots, ch. 11). A column whose pivot leaves
it at less than IDENTIFIABLE_GAIN times its prior of information is held at the file's value
and named. Some are held by any capture: a board on a stand sees nothing of the first joint's
zero and height (a turn and a lift of the whole arm, which the board's pose takes up), a
camera on the gripper nothing of the last row (its mount takes it up).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
from scipy.optimize import least_squares

from .. import transforms as tf
from ..errors import ClaspError
from ..robot.model import RobotModel
from .bundle import TRUST_REGION, View
from .dh_params import Chain, Param, changed_model

# a parameter is determined when the poses tell it at least this many times better than its prior
IDENTIFIABLE_GAIN = 3.0
# below this, nothing these cameras see can tell it (a redundancy, not a want of poses)
UNOBSERVABLE = 0.01
FD_STEP = 1e-7  # rad, m and gain: the unknowns are small corrections
MAX_EVALUATIONS = 100


def project(K: np.ndarray, dist: np.ndarray, p_cam: np.ndarray) -> np.ndarray:
    """OpenCV's pinhole with radial, tangential and rational distortion (4, 5 or 8 terms), for
    many points at once: cv2.projectPoints without a call per view."""
    k = np.zeros(8)
    k[: len(dist)] = dist
    x, y = p_cam[:, 0] / p_cam[:, 2], p_cam[:, 1] / p_cam[:, 2]
    r2 = x * x + y * y
    radial = (1 + r2 * (k[0] + r2 * (k[1] + r2 * k[4]))) / (1 + r2 * (k[5] + r2 * (k[6] + r2 * k[7])))
    xd = x * radial + 2 * k[2] * x * y + k[3] * (r2 + 2 * x * x)
    yd = y * radial + k[2] * (r2 + 2 * y * y) + 2 * k[3] * x * y
    return np.column_stack([K[0, 0] * xd + K[0, 1] * yd + K[0, 2], K[1, 1] * yd + K[1, 2]])


def rigid_inv(T: np.ndarray) -> np.ndarray:
    """Inverse of rigid transforms, (..., 4, 4)."""
    R = np.swapaxes(T[..., :3, :3], -1, -2)
    out = np.zeros_like(T)
    out[..., :3, :3] = R
    out[..., :3, 3] = -np.einsum("...ij,...j->...i", R, T[..., :3, 3])
    out[..., 3, 3] = 1.0
    return out


@dataclass
class Folder:
    """One capture folder as the joint solve sees it: the views fitted, the views held out
    (each with its PnP board pose), the board, the camera, and the start for its X and Y."""

    name: str
    camera: str  # eye-in-hand | eye-to-hand
    views: list[View]
    held_out: list[tuple[View, np.ndarray]]
    corners_board: np.ndarray
    K: np.ndarray
    dist: np.ndarray
    sigma_px: float
    X0: np.ndarray
    Y0: np.ndarray
    working_distance_m: float = 0.0  # camera to what it looks at while harvesting (the mount's figure)

    def __post_init__(self):
        self.q = np.array([v.q for v in self.views])
        self.view_of = np.concatenate([np.full(len(v.ids), i) for i, v in enumerate(self.views)])
        self.P = self.corners_board[np.concatenate([v.ids for v in self.views])]
        self.observed = np.concatenate([v.corners_px for v in self.views])
        self.rows = np.cumsum([0] + [2 * len(v.ids) for v in self.views])  # each view's first residual

    def camera_to_board(self, T_base_tool: np.ndarray, X: np.ndarray, Y: np.ndarray) -> np.ndarray:
        """C = T_cam_board per view for these tool poses."""
        G = rigid_inv(T_base_tool) if self.camera == "eye-in-hand" else T_base_tool
        return rigid_inv(X) @ G @ Y

    def corner_residuals(self, chain: Chain, X: np.ndarray, Y: np.ndarray, dq: np.ndarray) -> np.ndarray:
        C = self.camera_to_board(chain.fk(self.q + dq), X, Y)[self.view_of]
        p = np.einsum("mij,mj->mi", C[:, :3, :3], self.P) + C[:, :3, 3]
        return ((project(self.K, self.dist, p) - self.observed) / self.sigma_px).ravel()

    def observed_tool(self, chain: Chain, X: np.ndarray) -> np.ndarray:
        """T_base_tool of each held-out view as the board shows it through mount X. The board's
        placement belongs to the capture's set-up, not to the calibration (the harvest never
        sees it): it is fitted to the held-out views themselves, as the average of the board
        poses each view implies, so the figure measures the table and the mount, and a
        validation capture may move the board."""
        q = np.array([v.q for v, _ in self.held_out])
        C = np.array([c for _, c in self.held_out])
        T = chain.fk(q)
        if self.camera == "eye-in-hand":  # Y = T_base_board = T X C; then T_base_tool = Y C^-1 X^-1
            Y = tf.average(T @ X @ C)
            return Y @ rigid_inv(C) @ tf.inv(X)
        Y = tf.average(rigid_inv(T) @ X @ C)  # eye-to-hand: Y = T_tool_board = T^-1 X C
        return X @ C @ tf.inv(Y)


@dataclass
class Solution:
    delta: np.ndarray  # per free parameter, SI
    sigma: np.ndarray  # 1 sigma per free parameter, SI
    X: list[np.ndarray]  # per folder
    Y: list[np.ndarray]
    dq: list[np.ndarray]
    reprojection_rms_px: float
    evaluations: int
    cov_X: list[np.ndarray]  # per folder, (6, 6) of X's right perturbation [rotation vector, translation]


class JointSolve:
    """The corners of every folder against the table's free parameters, each folder's mount,
    board and joint corrections; the encoders' prior on the corrections."""

    def __init__(self, model: RobotModel, params: list[Param], folders: list[Folder], sigma_q: np.ndarray):
        self.model, self.params, self.folders = model, params, folders
        self.sigma_q = np.asarray(sigma_q, float)
        self.n_p = len(params)
        # where each folder's unknowns start: [X (6), Y (6), dq (6 per view)]
        sizes = [12 + 6 * len(f.views) for f in folders]
        self.start = self.n_p + np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(int)
        self.n = self.n_p + sum(sizes)

    def _folder_unknowns(self, x, k: int):
        f, s = self.folders[k], self.start[k]
        X, Y = f.X0 @ tf.from_vec(x[s : s + 6]), f.Y0 @ tf.from_vec(x[s + 6 : s + 12])
        return X, Y, x[s + 12 : s + 12 + 6 * len(f.views)].reshape(-1, 6)

    def _chain(self, x) -> Chain:
        return Chain.changed(self.model, self.params, x[: self.n_p])

    def _folder_residuals(self, chain: Chain, x, k: int) -> np.ndarray:
        X, Y, dq = self._folder_unknowns(x, k)
        return np.concatenate([self.folders[k].corner_residuals(chain, X, Y, dq), (dq / self.sigma_q).ravel()])

    def residuals(self, x) -> np.ndarray:
        chain = self._chain(x)
        return np.concatenate([self._folder_residuals(chain, x, k) for k in range(len(self.folders))])

    def jacobian(self, x) -> np.ndarray:
        """Forward differences, using the structure: a folder's residuals depend on the table,
        its own mount and board, and each view's on its own dq only (one evaluation moves
        joint j of every view of a folder at once); the prior's rows are 1 / sigma_q."""
        chain0 = self._chain(x)
        parts = [self._folder_residuals(chain0, x, k) for k in range(len(self.folders))]
        offsets = np.concatenate([[0], np.cumsum([len(p) for p in parts])]).astype(int)
        f0 = np.concatenate(parts)
        J = np.zeros((len(f0), self.n))
        for c in range(self.n_p):
            xc = x.copy()
            xc[c] += FD_STEP
            J[:, c] = (self.residuals(xc) - f0) / FD_STEP
        for k, f in enumerate(self.folders):
            rows, s = slice(offsets[k], offsets[k + 1]), self.start[k]
            for c in range(s, s + 12):
                xc = x.copy()
                xc[c] += FD_STEP
                J[rows, c] = (self._folder_residuals(chain0, xc, k) - parts[k]) / FD_STEP
            n_views = len(f.views)
            for j in range(6):
                xj = x.copy()
                xj[s + 12 + j : s + 12 + 6 * n_views : 6] += FD_STEP
                d = (self._folder_residuals(chain0, xj, k) - parts[k]) / FD_STEP
                for i in range(n_views):
                    J[offsets[k] + f.rows[i] : offsets[k] + f.rows[i + 1], s + 12 + 6 * i + j] = d[
                        f.rows[i] : f.rows[i + 1]
                    ]
            prior = offsets[k] + f.rows[-1] + np.arange(6 * n_views)
            J[prior, s + 12 + np.arange(6 * n_views)] = 1.0 / np.tile(self.sigma_q, n_views)
        return J

    def solve(self) -> Solution:
        res = least_squares(
            self.residuals,
            np.zeros(self.n),
            jac=self.jacobian,
            max_nfev=MAX_EVALUATIONS,
            **TRUST_REGION,
        )
        # residuals in units of their sigmas: (J^T J)^-1 is the covariance as it stands
        cov = np.linalg.pinv(res.jac.T @ res.jac)
        unknowns = [self._folder_unknowns(res.x, k) for k in range(len(self.folders))]
        chain = self._chain(res.x)
        corners = np.concatenate(
            [f.corner_residuals(chain, X, Y, dq) * f.sigma_px for f, (X, Y, dq) in zip(self.folders, unknowns)]
        )
        return Solution(
            res.x[: self.n_p],
            np.sqrt(np.diag(cov)[: self.n_p]),
            [u[0] for u in unknowns],
            [u[1] for u in unknowns],
            [u[2] for u in unknowns],
            float(np.sqrt(np.mean(corners**2))),
            int(res.nfev),
            [cov[s : s + 6, s : s + 6] for s in self.start],
        )


@dataclass
class Identifiability:
    identifiable: np.ndarray  # (n_params,) bool
    information: np.ndarray  # (n_params,) each pivot's information in units of its prior (1 / sigma ratio)
    singular_values: np.ndarray  # of the scaled parameter columns, the nuisances projected out


def identifiability(model: RobotModel, params: list[Param], folders: list[Folder], sigma_q) -> Identifiability:
    """Which parameters these poses determine, judged at the file's table (see the module's text)."""
    solve = JointSolve(model, params, folders, sigma_q)
    J = solve.jacobian(np.zeros(solve.n))
    scale = np.array([p.prior for p in params])
    Jp, Jn = J[:, : solve.n_p] * scale, J[:, solve.n_p :]
    Qn, _ = np.linalg.qr(Jn)
    Jp = Jp - Qn @ (Qn.T @ Jp)
    _, R, order = scipy.linalg.qr(Jp, mode="economic", pivoting=True)
    information = np.zeros(len(params))
    information[order] = np.abs(np.diag(R))
    return Identifiability(information >= IDENTIFIABLE_GAIN, information, np.linalg.svd(Jp, compute_uv=False))


@dataclass
class KinematicCalibration:
    params: list[Param]  # every candidate of the set asked for
    identifiability: Identifiability
    estimate: np.ndarray  # SI correction per candidate; 0 where held
    sigma: np.ndarray  # SI; nan where held
    model: RobotModel  # the calibrated table
    gain: np.ndarray  # (6,) the calibrated joints' gains
    calibrated: Solution
    nominal: Solution  # the same folders with the table held: today's hand-eye answer

    @property
    def held(self) -> list[Param]:
        return [p for p, ok in zip(self.params, self.identifiability.identifiable) if not ok]

    @property
    def weak(self) -> list[Param]:
        """Held for want of excitation: more poses could determine them."""
        info = self.identifiability.information
        return [p for p, i in zip(self.params, info) if UNOBSERVABLE <= i < IDENTIFIABLE_GAIN]


def calibrate(model: RobotModel, params: list[Param], folders: list[Folder], sigma_q) -> KinematicCalibration:
    if not folders or not all(f.views for f in folders):
        raise ClaspError("a kinematic calibration needs at least one capture folder with usable views")
    ident = identifiability(model, params, folders, sigma_q)
    free = [p for p, ok in zip(params, ident.identifiable) if ok]
    nominal = JointSolve(model, [], folders, sigma_q).solve()
    calibrated = JointSolve(model, free, folders, sigma_q).solve()
    estimate, sigma = np.zeros(len(params)), np.full(len(params), np.nan)
    index = np.flatnonzero(ident.identifiable)
    estimate[index], sigma[index] = calibrated.delta, calibrated.sigma
    new_model, gain = changed_model(model, free, calibrated.delta)
    return KinematicCalibration(params, ident, estimate, sigma, new_model, gain, calibrated, nominal)


def held_out_tcp_errors_m(folders: list[Folder], chain: Chain, sol: Solution) -> np.ndarray:
    """Per held-out view: how far the table puts the tool from where the board shows it
    (through that solution's mount, Folder.observed_tool), m."""
    out = []
    for f, X in zip(folders, sol.X):
        if not f.held_out:
            continue
        q = np.array([v.q for v, _ in f.held_out])
        out.append(np.linalg.norm(chain.fk(q)[:, :3, 3] - f.observed_tool(chain, X)[:, :3, 3], axis=1))
    return np.concatenate(out) if out else np.zeros(0)
