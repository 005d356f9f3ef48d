// The residual functors of the IK, in TinySolver's form (analytic Jacobians, column-major,
// with respect to the joint variables q), and the bounded reparametrisation that lets the
// unbounded TinySolver keep the joint limits.
#pragma once

#include <cmath>

#include "clasp/chain.hpp"
#include "clasp/kinematics.hpp"
#include "clasp/so3.hpp"

namespace clasp {

// The box [lower, upper] as the image of sin: smooth, and no step can leave it. Its slope
// vanishes at the limits, so it suits problems whose solutions lie inside the box (pose mode,
// exact solutions); task mode, whose optimum often sits on a limit, uses BoxLevenbergMarquardt.
struct BoundedJoints {
  Vec6 centre, half;
  explicit BoundedJoints(const Chain& chain)
      : centre(0.5 * (chain.lower() + chain.upper())), half(0.5 * (chain.upper() - chain.lower())) {}
  Vec6 q(const Vec6& x) const { return centre + half.cwiseProduct(x.array().sin().matrix()); }
  Vec6 dq_dx(const Vec6& x) const { return half.cwiseProduct(x.array().cos().matrix()); }
  // Starts are pulled just inside the box: at the limit itself sin has zero slope.
  Vec6 x(const Vec6& q) const {
    Vec6 x;
    for (int i = 0; i < kDof; ++i) {
      x[i] = half[i] > 0 ? std::asin(std::clamp((q[i] - centre[i]) / half[i], -0.98, 0.98)) : 0.0;
    }
    return x;
  }
};

// The position and orientation rows both modes share: [(p - p_d) * inv_p ; phi(R_d^T R) * inv_R],
// and, when J is given, their Jacobian. Orientation: a left perturbation of E = R_d^T R by
// R_d^T omega changes phi by Jl^-1(phi) R_d^T omega.
template <typename Rows, typename JacobianRows>
void pose_rows(const Chain& chain, const Frames& F, const Pose& target, double inv_p, double inv_R, Rows r,
               JacobianRows* J) {
  const Vec3 phi = rotation_log(target.R.transpose() * F.tool().R);
  r.template head<3>() = (F.tool().p - target.p) * inv_p;
  r.template tail<3>() = phi * inv_R;
  if (J) {
    const Jacobian Jg = jacobian(chain, F);
    J->template topRows<3>() = Jg.template topRows<3>() * inv_p;
    J->template bottomRows<3>() = left_jacobian_inverse(phi) * target.R.transpose() * Jg.template bottomRows<3>() * inv_R;
  }
}

// Pose mode: the pose rows alone, scaled so that one success tolerance is one unit.
struct PoseResidual {
  using Scalar = double;
  enum { NUM_RESIDUALS = 6, NUM_PARAMETERS = kDof };

  const Chain& chain;
  Pose target;
  double inv_scale_p, inv_scale_R;

  bool operator()(const double* q_ptr, double* r_ptr, double* J_ptr) const {
    Frames F;
    forward(chain, Eigen::Map<const Vec6>(q_ptr), F);
    Eigen::Map<Eigen::Matrix<double, 6, kDof>> J(J_ptr);
    pose_rows(chain, F, target, inv_scale_p, inv_scale_R, Eigen::Map<Eigen::Matrix<double, 6, 1>>(r_ptr),
              J_ptr ? &J : nullptr);
    return true;
  }
};

// Task mode, SPEC 2.1 (the sign of the position block does not change the objective):
//   r = [ (p - p_d) / eps_p ; phi(R_d^T R) / eps_R ; (u(q) - z_T) / eps_u ; q_w / eps_theta ]
// u(q) is the travel joint's axis; only the revolute joints before it turn it:
//   du/dq_j = omega_j x u.
struct TaskResidual {
  using Scalar = double;
  enum { NUM_RESIDUALS = 10, NUM_PARAMETERS = kDof };

  const Chain& chain;
  Pose target;
  double inv_eps_p, inv_eps_R, inv_eps_u, inv_eps_theta;

  bool operator()(const double* q_ptr, double* r_ptr, double* J_ptr) const {
    const Eigen::Map<const Vec6> q(q_ptr);
    Frames F;
    forward(chain, q, F);
    Eigen::Map<Eigen::Matrix<double, 10, 1>> r(r_ptr);
    Eigen::Map<Eigen::Matrix<double, 10, kDof>> J(J_ptr);
    auto J_pose = J.topRows<6>();
    pose_rows(chain, F, target, inv_eps_p, inv_eps_R, r.head<6>(), J_ptr ? &J_pose : nullptr);
    const Vec3 u = travel_axis(chain, F);
    const int w = chain.straight_wrist_joint();
    r.segment<3>(6) = (u - target.R.col(2)) * inv_eps_u;
    r[9] = q[w] * inv_eps_theta;
    if (J_ptr) {
      J.bottomRows<4>().setZero();
      for (int j = 0; j < chain.travel_joint(); ++j) {
        if (chain.row(j).type == JointType::Revolute) {
          J.block<3, 1>(6, j) = joint_axis(chain, F, j).cross(u) * inv_eps_u;
        }
      }
      J(9, w) = inv_eps_theta;
    }
    return true;
  }
};

// A q-space residual seen through BoundedJoints: parameters x, q = centre + half * sin(x).
template <typename Residual>
struct SinBounded {
  using Scalar = double;
  enum { NUM_RESIDUALS = Residual::NUM_RESIDUALS, NUM_PARAMETERS = kDof };

  const Residual& residual;
  const BoundedJoints& bounds;

  bool operator()(const double* x_ptr, double* r_ptr, double* J_ptr) const {
    const Eigen::Map<const Vec6> x(x_ptr);
    const Vec6 q = bounds.q(x);
    if (!residual(q.data(), r_ptr, J_ptr)) return false;
    if (J_ptr) {
      Eigen::Map<Eigen::Matrix<double, NUM_RESIDUALS, kDof>> J(J_ptr);
      J = J * bounds.dq_dx(x).asDiagonal();
    }
    return true;
  }
};

}  // namespace clasp
