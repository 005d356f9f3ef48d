// Rotation helpers: the axis-angle map phi(R) of SPEC 2.1 and its derivative.
#pragma once

#include "clasp/chain.hpp"

namespace clasp {

// phi(R): the axis-angle vector of R (angle in [0, pi]).
Vec3 rotation_log(const Mat3& R);

// Inverse left Jacobian of SO(3): for E' = exp([delta]x) E with small delta,
// log(E') = log(E) + left_jacobian_inverse(log(E)) * delta.
Mat3 left_jacobian_inverse(const Vec3& phi);

// Whether T is a finite proper rigid transform (R orthonormal, det +1) within tol.
bool is_rigid(const Mat3& R, const Vec3& p, double tol = 1e-6);

}  // namespace clasp
