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
#include <utility>

#include "clasp/chain.hpp"

namespace clasp {

// Up to four branches in fixed slots, 2 * (extension root) + (elevation root), so that a
// branch keeps its slot as the wrist moves (dexterity sampling follows each branch).
struct ShoulderSolutions {
  std::array<Vec3, 4> q;  // joint variables (q1, q2, q3), angles wrapped next to their limits
  std::array<bool, 4> valid{};
  int count() const { return valid[0] + valid[1] + valid[2] + valid[3]; }
};

// Requires chain.has_shoulder_closed_form(). q_wrist holds the joint variables q4..q6.
ShoulderSolutions solve_shoulder(const Chain& chain, const Vec3& p_base, const Vec3& q_wrist);

// Where the tool centre point sits in frame 3 for the given wrist joint variables.
Vec3 wrist_point_in_frame3(const Chain& chain, const Vec3& q_wrist);

// For fixed wrist joints, the TCP seen from the elevation pivot (frame-1 origin) lies at
// distance |c + d b| whatever the azimuth and elevation, d the extension's DH d.
struct ShoulderGeometry {
  Vec3 c, b;
  double d_lower, d_upper;  // d at the extension's limits
};
ShoulderGeometry shoulder_geometry(const Chain& chain, const Vec3& q_wrist);

// The range of distances from the elevation pivot the TCP takes over the extension's range.
std::pair<double, double> pivot_distance_range(const ShoulderGeometry& g);

}  // namespace clasp
