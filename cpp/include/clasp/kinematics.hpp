// Forward kinematics, the geometric Jacobian and the travel axis u(q) of a Chain.
#pragma once

#include <array>

#include "clasp/chain.hpp"

namespace clasp {

// Every joint frame for one configuration: frame[0] is the base, frame[i] the frame after row i,
// frame[kDof] the tool frame {T}.
struct Frames {
  std::array<Pose, kDof + 1> frame;
  const Pose& tool() const { return frame[kDof]; }
};

void forward(const Chain& chain, const Vec6& q, Frames& out);
Pose fk(const Chain& chain, const Vec6& q);

// Geometric Jacobian of the tool origin in the base frame, per unit of each joint variable
// (the row's sign included). Rows 0-2 linear velocity, rows 3-5 angular velocity.
Jacobian jacobian(const Chain& chain, const Frames& frames);

// The world-frame axis of joint i (z of frame i-1), times the joint's sign: the angular
// velocity per unit joint rate for a revolute joint, the linear one for a prismatic joint.
Vec3 joint_axis(const Chain& chain, const Frames& frames, int i);

// u(q): the unit direction in which the tool centre point moves when the travel joint extends.
Vec3 travel_axis(const Chain& chain, const Frames& frames);

}  // namespace clasp
