#include "clasp/profile.hpp"

#include <algorithm>
#include <cmath>
#include <vector>

namespace clasp {

ProfileFollower::ProfileFollower(const Vec6& q0, const Vec6& vmax_, const Vec6& amax_, const Vec6& lower_,
                                 const Vec6& upper_)
    : q(q0), v(Vec6::Zero()), target(q0), vmax(vmax_), amax(amax_), lower(lower_), upper(upper_) {}

Vec6 ProfileFollower::set_target(const Vec6& setpoint) {
  target = setpoint.cwiseMax(lower).cwiseMin(upper);
  return target;
}

void ProfileFollower::hold() {
  for (int j = 0; j < kDof; ++j) {
    const double stop_dist = v[j] * std::abs(v[j]) / (2 * amax[j]);
    target[j] = std::clamp(q[j] + stop_dist, lower[j], upper[j]);
  }
}

void ProfileFollower::tick(double dt) {
  for (int j = 0; j < kDof; ++j) {
    const double e = target[j] - q[j];
    const double sign = (e > 0) - (e < 0);
    // the fastest speed from which the setpoint can still be reached without overshoot
    const double v_des = sign * std::min(vmax[j], std::sqrt(2 * amax[j] * std::abs(e)));
    v[j] += std::clamp(v_des - v[j], -amax[j] * dt, amax[j] * dt);
    const double step = v[j] * dt;
    if (std::abs(step) > std::abs(e)) {
      q[j] = target[j];
      v[j] = 0.0;
    } else {
      q[j] += step;
    }
    q[j] = std::clamp(q[j], lower[j], upper[j]);
  }
}

bool ProfileFollower::moving() const {
  return (target - q).cwiseAbs().maxCoeff() > 1e-9 || (v.array() != 0.0).any();
}

Eigen::Matrix<double, Eigen::Dynamic, kDof, Eigen::RowMajor> follow_setpoints(
    ProfileFollower& follower, const Eigen::Ref<const Eigen::Matrix<double, Eigen::Dynamic, kDof, Eigen::RowMajor>>& setpoints,
    double dt, int settle_ticks) {
  std::vector<Vec6> out{follower.q};
  for (Eigen::Index i = 0; i < setpoints.rows(); ++i) {
    follower.set_target(setpoints.row(i).transpose());
    follower.tick(dt);
    out.push_back(follower.q);
  }
  for (int i = 0; i < settle_ticks && follower.moving(); ++i) {
    follower.tick(dt);
    out.push_back(follower.q);
  }
  Eigen::Matrix<double, Eigen::Dynamic, kDof, Eigen::RowMajor> positions(out.size(), kDof);
  for (size_t i = 0; i < out.size(); ++i) positions.row(i) = out[i].transpose();
  return positions;
}

}  // namespace clasp
