#include "clasp/chain.hpp"

#include <cmath>
#include <stdexcept>

namespace clasp {

namespace {
std::string joint_label(int i) { return "joint " + std::to_string(i + 1); }
}  // namespace

Chain::Chain(const std::vector<DHRow>& rows, int travel_joint, int straight_wrist_joint)
    : travel_joint_(travel_joint), straight_wrist_joint_(straight_wrist_joint) {
  if (rows.size() != kDof) {
    throw std::invalid_argument("a chain needs " + std::to_string(kDof) + " DH rows, got " +
                                std::to_string(rows.size()));
  }
  for (int i = 0; i < kDof; ++i) {
    const DHRow& r = rows[i];
    for (double v : {r.theta, r.d, r.a, r.alpha, r.lower, r.upper}) {
      if (!std::isfinite(v)) throw std::invalid_argument(joint_label(i) + ": a DH value is not finite");
    }
    if (r.sign != 1.0 && r.sign != -1.0) {
      throw std::invalid_argument(joint_label(i) + ": sign must be +1 or -1");
    }
    if (r.lower > r.upper) {
      throw std::invalid_argument(joint_label(i) + ": lower limit " + std::to_string(r.lower) +
                                  " exceeds upper limit " + std::to_string(r.upper));
    }
    rows_[i] = r;
    sin_alpha_[i] = std::sin(r.alpha);
    cos_alpha_[i] = std::cos(r.alpha);
    sin_theta_[i] = std::sin(r.theta);
    cos_theta_[i] = std::cos(r.theta);
    lower_[i] = r.lower;
    upper_[i] = r.upper;
  }
  if (travel_joint < 0 || travel_joint >= kDof || rows_[travel_joint].type != JointType::Prismatic) {
    throw std::invalid_argument("the travel joint must name a prismatic joint");
  }
  if (straight_wrist_joint < 0 || straight_wrist_joint >= kDof) {
    throw std::invalid_argument("the straight-wrist joint is out of range");
  }
  shoulder_closed_form_ = rows_[0].type == JointType::Revolute && rows_[1].type == JointType::Revolute &&
                          rows_[2].type == JointType::Prismatic && std::abs(rows_[0].a) < 1e-12 &&
                          std::abs(sin_alpha_[0]) > 1e-9;
}

Pose Chain::link(int i, double q) const {
  const DHRow& r = rows_[i];
  const bool revolute = r.type == JointType::Revolute;
  const double theta = r.theta + r.sign * q;
  const double d = revolute ? r.d : r.d + r.sign * q;
  const double ct = revolute ? std::cos(theta) : cos_theta_[i];
  const double st = revolute ? std::sin(theta) : sin_theta_[i];
  const double ca = cos_alpha_[i], sa = sin_alpha_[i];
  Pose T;
  T.R << ct, -st * ca, st * sa,
         st, ct * ca, -ct * sa,
         0.0, sa, ca;
  T.p << r.a * ct, r.a * st, d;
  return T;
}

bool Chain::within_limits(const Vec6& q, double slack) const {
  return ((q.array() >= lower_.array() - slack) && (q.array() <= upper_.array() + slack)).all();
}

}  // namespace clasp
