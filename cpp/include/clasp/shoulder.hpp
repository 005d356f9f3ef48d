// Closed-form position solution of the shoulder (joints 1-3) for fixed wrist joints.
//
// With the wrist fixed, the tool centre point sits at a constant point w of frame 3. For a
// revolute-revolute-prismatic shoulder with a1 = 0, writing t = p - (0, 0, d1) (the target
// seen from the elevation pivot):
//   |t| = |c + d b|                         -> a quadratic in the extension d (two branches)
//   t_z = sin(alpha1) (sin th2 m_x + cos th2 m_y) + cos(alpha1) m_z, m = c + d b
//                                           -> two elevation branches
//   Rz(th1) n = t, n = Rx(alpha1) Rz(th2) m  -> the azimuth, unique per branch
// so up to four shoulder configurations reach p. Limits are not applied here.
#pragma once

#include <array>

#include "clasp/chain.hpp"

namespace clasp {

struct ShoulderSolutions {
  int count = 0;
  std::array<Vec3, 4> q;  // joint variables (q1, q2, q3), angles wrapped next to their limits
};

// Requires chain.has_shoulder_closed_form(). q_wrist holds the joint variables q4..q6.
ShoulderSolutions solve_shoulder(const Chain& chain, const Vec3& p_base, const Vec3& q_wrist);

// Where the tool centre point sits in frame 3 for the given wrist joint variables.
Vec3 wrist_point_in_frame3(const Chain& chain, const Vec3& q_wrist);

}  // namespace clasp
