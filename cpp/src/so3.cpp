#include "clasp/so3.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

namespace clasp {

namespace {
Mat3 skew(const Vec3& v) {
  Mat3 S;
  S << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return S;
}
}  // namespace

Vec3 rotation_log(const Mat3& R) {
  // Eigen's AngleAxis goes through a quaternion, which stays accurate near 0 and near pi.
  const Eigen::AngleAxisd aa(Eigen::Quaterniond(R).normalized());
  double angle = aa.angle();
  Vec3 axis = aa.axis();
  if (angle > M_PI) {  // keep the angle in [0, pi]
    angle = 2.0 * M_PI - angle;
    axis = -axis;
  }
  return angle * axis;
}

Mat3 left_jacobian_inverse(const Vec3& phi) {
  const double theta = phi.norm();
  const Mat3 S = skew(phi);
  if (theta < 1e-6) return Mat3::Identity() - 0.5 * S + (1.0 / 12.0) * S * S;
  // The log is singular at pi; just below it the coefficient stays finite and the solver
  // only needs a descent direction there.
  const double th = std::min(theta, M_PI - 1e-3);
  const double coef = 1.0 / (th * th) - (1.0 + std::cos(th)) / (2.0 * th * std::sin(th));
  return Mat3::Identity() - 0.5 * S + coef * S * S;
}

bool is_rigid(const Mat3& R, const Vec3& p, double tol) {
  if (!R.allFinite() || !p.allFinite()) return false;
  if (((R.transpose() * R) - Mat3::Identity()).cwiseAbs().maxCoeff() > tol) return false;
  return std::abs(R.determinant() - 1.0) < tol;
}

}  // namespace clasp
