"""Joint-aware reprojection bundle adjustment for hand-eye calibration.

Unknowns: the mount X, the board pose Y (see closed_forms.py for the chain) and, per view, a
small correction dq_i to the recorded joints. Residuals, all in units of their standard
deviation:
    corners:  (project(K, dist, X^-1 G(q_i + dq_i)^-1 Y P_k) - u_ik) / sigma_px
    prior:    dq_i / sigma_q                      (the encoders' noise)
under a Huber loss, so that a few bad corners do not pull the answer. The images then
correct what the encoders got wrong, as far as the prior lets them; with the corrections held
at zero it is the plain reprojection refinement that trusts the robot poses.

scipy's least_squares (trust region, exact dense steps) is used instead of the native Ceres
core: the problem is small (12 + 6N unknowns), the forward kinematics it needs are already
bound to Python, and the Jacobian's structure makes it cheap (see _jacobian).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy.optimize import least_squares

from .. import transforms as tf

HUBER_SIGMAS = 3.0  # the robust pass's loss turns linear beyond this many sigmas
OUTLIER_SIGMAS = 5.0  # corners this far off after the robust pass are dropped
MAX_EVALUATIONS = 200
FD_STEP = 1e-7  # rad and m: the unknowns are small corrections
# scipy's trust region with exact steps, run to convergence: the calibration solves' settings
TRUST_REGION = {"x_scale": "jac", "method": "trf", "tr_solver": "exact", "xtol": 1e-12, "ftol": 1e-12}


@dataclass(frozen=True)
class View:
    q: np.ndarray  # (6,) recorded joints, rad / m
    ids: np.ndarray  # (n,) corner indices
    corners_px: np.ndarray  # (n, 2)


@dataclass
class BundleResult:
    X: np.ndarray
    Y: np.ndarray
    dq: np.ndarray  # (N, 6) joint corrections
    reprojection_rms_px: float
    cov_X: np.ndarray  # (6, 6) of X's right perturbation [rotation vector, translation]
    cost: float
    evaluations: int
    corners_dropped: int


class Bundle:
    def __init__(
        self,
        robot,
        camera: str,
        views: list[View],
        corners_board: np.ndarray,
        K: np.ndarray,
        dist: np.ndarray,
        sigma_q: np.ndarray,
        sigma_px: float = 0.5,
    ):
        self.robot, self.camera, self.views = robot, camera, views
        self.P = np.asarray(corners_board, float)
        self.K, self.dist = np.asarray(K, float), np.asarray(dist, float).reshape(-1)
        self.sigma_q = np.asarray(sigma_q, float)
        self.sigma_px = sigma_px

    def _G(self, q: np.ndarray) -> np.ndarray:
        T = self.robot.fk(q)
        return T if self.camera == "eye-in-hand" else tf.inv(T)

    def project(self, X: np.ndarray, Y: np.ndarray, view: View, dq: np.ndarray | None = None) -> np.ndarray:
        """Where the view's corners land for mount X, board Y and joints q + dq."""
        C = tf.inv(X) @ tf.inv(self._G(view.q if dq is None else view.q + dq)) @ Y
        rvec, _ = cv2.Rodrigues(C[:3, :3])
        uv, _ = cv2.projectPoints(self.P[view.ids], rvec, C[:3, 3], self.K, self.dist)
        return uv.reshape(-1, 2)

    def rms_px(self, X: np.ndarray, Y: np.ndarray, dq: np.ndarray | None = None) -> float:
        d = [self.project(X, Y, v, None if dq is None else dq[i]) - v.corners_px for i, v in enumerate(self.views)]
        return float(np.sqrt(np.mean(np.concatenate(d) ** 2)))

    def _unpack(self, x, X0, Y0, with_dq):
        X, Y = X0 @ tf.from_vec(x[:6]), Y0 @ tf.from_vec(x[6:12])
        dq = x[12:].reshape(-1, 6) if with_dq else np.zeros((len(self.views), 6))
        return X, Y, dq

    def _residuals(self, x, views, X0, Y0, with_dq):
        X, Y, dq = self._unpack(x, X0, Y0, with_dq)
        parts = [((self.project(X, Y, v, dq[i]) - v.corners_px) / self.sigma_px).ravel() for i, v in enumerate(views)]
        if with_dq:
            parts.append((dq / self.sigma_q).ravel())
        return np.concatenate(parts)

    def jacobian(self, x, views, X0, Y0, with_dq):
        """Forward differences, dense, using the structure: a view's corners depend on X, Y and
        its own dq only, so one evaluation moves joint j of every view at once; the prior's
        rows are 1 / sigma_q on the diagonal."""
        f0 = self._residuals(x, views, X0, Y0, with_dq)
        J = np.zeros((len(f0), len(x)))
        for k in range(12):
            xk = x.copy()
            xk[k] += FD_STEP
            J[:, k] = (self._residuals(xk, views, X0, Y0, with_dq) - f0) / FD_STEP
        if with_dq:
            rows = np.cumsum([0] + [2 * len(v.ids) for v in views])
            n_views = len(views)
            for j in range(6):
                xj = x.copy()
                xj[12 + j :: 6] += FD_STEP
                d = (self._residuals(xj, views, X0, Y0, with_dq) - f0) / FD_STEP
                for i in range(n_views):
                    J[rows[i] : rows[i + 1], 12 + 6 * i + j] = d[rows[i] : rows[i + 1]]
            prior = rows[-1] + np.arange(6 * n_views)
            J[prior, 12 + np.arange(6 * n_views)] = 1.0 / np.tile(self.sigma_q, n_views)
        return J

    def _least_squares(self, x0, views, X0, Y0, joint_correction, loss):
        return least_squares(
            self._residuals,
            x0,
            jac=self.jacobian,
            args=(views, X0, Y0, joint_correction),
            loss=loss,
            f_scale=HUBER_SIGMAS,
            max_nfev=MAX_EVALUATIONS,
            **TRUST_REGION,
        )

    def _inliers(self, x, X0, Y0, joint_correction) -> list[View]:
        """The views with only the corners within OUTLIER_SIGMAS of where the robust fit puts them."""
        X, Y, dq = self._unpack(x, X0, Y0, joint_correction)
        kept = []
        for i, v in enumerate(self.views):
            ok = np.abs(self.project(X, Y, v, dq[i]) - v.corners_px).max(axis=1) < OUTLIER_SIGMAS * self.sigma_px
            kept.append(View(v.q, v.ids[ok], v.corners_px[ok]))
        return kept

    def solve(self, X0: np.ndarray, Y0: np.ndarray, joint_correction: bool = True) -> BundleResult:
        """A robust pass (Huber) from the start given, the corners it finds far off dropped,
        then the least-squares pass on the rest: under a robust loss the fit stops short of
        the least-squares optimum of the corners that remain (twice the error in trials)."""
        n = 12 + (6 * len(self.views) if joint_correction else 0)
        robust = self._least_squares(np.zeros(n), self.views, X0, Y0, joint_correction, "huber")
        inliers = self._inliers(robust.x, X0, Y0, joint_correction)
        res = self._least_squares(robust.x, inliers, X0, Y0, joint_correction, "linear")
        dropped = sum(len(v.ids) for v in self.views) - sum(len(v.ids) for v in inliers)
        X, Y, dq = self._unpack(res.x, X0, Y0, joint_correction)
        # The residuals are in units of their sigmas, so (J^T J)^-1 is the covariance as it
        # stands; rescaling by the residuals' spread would let the many corner residuals, which
        # fit to a fraction of their sigma, shrink it far below the truth.
        cov = np.linalg.pinv(res.jac.T @ res.jac)
        return BundleResult(
            X, Y, dq, self.rms_px(X, Y, dq), cov[:6, :6], float(res.cost), int(robust.nfev + res.nfev), dropped
        )


def point_error_mm(X: np.ndarray, cov_X: np.ndarray, p_cam: np.ndarray) -> float:
    """1-sigma position error (RMS over the three axes, mm) of a camera-frame point mapped
    through X, from X's covariance (right perturbation: [rotation vector, translation])."""
    p = np.asarray(p_cam, float)
    skew = np.array([[0, -p[2], p[1]], [p[2], 0, -p[0]], [-p[1], p[0], 0]])
    J = X[:3, :3] @ np.hstack([-skew, np.eye(3)])
    return float(np.sqrt(np.trace(J @ cov_X @ J.T)) * 1000)


def rotation_sigma_deg(cov_X: np.ndarray) -> float:
    return float(np.degrees(np.sqrt(np.trace(cov_X[:3, :3]))))


def translation_sigma_mm(cov_X: np.ndarray) -> float:
    return float(np.sqrt(np.trace(cov_X[3:, 3:])) * 1000)
