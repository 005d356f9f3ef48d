#include "clasp/kinematics.hpp"

namespace clasp {

void forward(const Chain& chain, const Vec6& q, Frames& out) {
  out.frame[0] = Pose{};
  for (int i = 0; i < kDof; ++i) out.frame[i + 1] = out.frame[i] * chain.link(i, q[i]);
}

Pose fk(const Chain& chain, const Vec6& q) {
  Pose T;
  for (int i = 0; i < kDof; ++i) T = T * chain.link(i, q[i]);
  return T;
}

Vec3 joint_axis(const Chain& chain, const Frames& frames, int i) {
  return chain.row(i).sign * frames.frame[i].R.col(2);
}

Jacobian jacobian(const Chain& chain, const Frames& frames) {
  Jacobian J;
  const Vec3& p_tool = frames.tool().p;
  for (int i = 0; i < kDof; ++i) {
    const Vec3 axis = joint_axis(chain, frames, i);
    if (chain.row(i).type == JointType::Revolute) {
      J.col(i).head<3>() = axis.cross(p_tool - frames.frame[i].p);
      J.col(i).tail<3>() = axis;
    } else {
      J.col(i).head<3>() = axis;
      J.col(i).tail<3>().setZero();
    }
  }
  return J;
}

Vec3 travel_axis(const Chain& chain, const Frames& frames) {
  // A prismatic joint moves every later frame along its own axis, whatever the joints after it.
  return joint_axis(chain, frames, chain.travel_joint());
}

}  // namespace clasp
