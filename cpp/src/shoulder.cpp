#include "clasp/shoulder.hpp"

#include <algorithm>
#include <cmath>

namespace clasp {

namespace {

Mat3 rot_x(double a) {
  const double c = std::cos(a), s = std::sin(a);
  Mat3 R;
  R << 1, 0, 0, 0, c, -s, 0, s, c;
  return R;
}

Mat3 rot_z(double a) {
  const double c = std::cos(a), s = std::sin(a);
  Mat3 R;
  R << c, -s, 0, s, c, 0, 0, 0, 1;
  return R;
}

// Joint variable for an angle theta of row i; shifted by whole turns to sit inside the limits
// when some representative does, else to the representative closest to them.
double revolute_variable(const DHRow& row, double theta) {
  double q = (theta - row.theta) / row.sign;
  const double mid = 0.5 * (row.lower + row.upper);
  q = mid + std::remainder(q - mid, 2.0 * M_PI);
  return q;
}

}  // namespace

Vec3 wrist_point_in_frame3(const Chain& chain, const Vec3& q_wrist) {
  Pose T;
  for (int i = 3; i < kDof; ++i) T = T * chain.link(i, q_wrist[i - 3]);
  return T.p;
}

ShoulderGeometry shoulder_geometry(const Chain& chain, const Vec3& q_wrist) {
  const DHRow& r2 = chain.row(1);
  const DHRow& r3 = chain.row(2);
  const Vec3 w = wrist_point_in_frame3(chain, q_wrist);
  // Frame 2 position of the TCP: v + d e_z.
  const Vec3 v = rot_z(r3.theta) * (Vec3(r3.a, 0, 0) + rot_x(r3.alpha) * w);
  const Mat3 Rx2 = rot_x(r2.alpha);
  ShoulderGeometry g;
  g.c = Vec3(r2.a, 0, r2.d) + Rx2 * v;
  g.b = Rx2.col(2);
  const double d0 = r3.d + r3.sign * r3.lower, d1 = r3.d + r3.sign * r3.upper;
  g.d_lower = std::min(d0, d1);
  g.d_upper = std::max(d0, d1);
  return g;
}

std::pair<double, double> pivot_distance_range(const ShoulderGeometry& g) {
  // |c + d b| with |b| = 1 is convex in d: its maximum sits at an end, its minimum at an end
  // or at d = -c.b.
  const double at_lower = (g.c + g.d_lower * g.b).norm(), at_upper = (g.c + g.d_upper * g.b).norm();
  const double d_star = std::clamp(-g.c.dot(g.b), g.d_lower, g.d_upper);
  return {(g.c + d_star * g.b).norm(), std::max(at_lower, at_upper)};
}

ShoulderSolutions solve_shoulder(const Chain& chain, const Vec3& p_base, const Vec3& q_wrist) {
  const DHRow& r1 = chain.row(0);
  const DHRow& r2 = chain.row(1);
  const DHRow& r3 = chain.row(2);
  const ShoulderGeometry g = shoulder_geometry(chain, q_wrist);
  const Vec3& c = g.c;
  const Vec3& b = g.b;
  const Vec3 t = p_base - Vec3(0, 0, r1.d);

  ShoulderSolutions out;
  const double cb = c.dot(b);
  const double disc = cb * cb - c.squaredNorm() + t.squaredNorm();
  if (disc < 0) return out;
  const double sq = std::sqrt(disc);
  const double sa1 = std::sin(r1.alpha), ca1 = std::cos(r1.alpha);
  const Mat3 Rx1 = rot_x(r1.alpha);

  const double roots_d[2] = {-cb + sq, -cb - sq};
  for (int i = 0; i < 2; ++i) {
    if (i == 1 && sq == 0.0) break;  // a double root: one extension only
    const double d = roots_d[i];
    const Vec3 m = c + d * b;
    const double A = sa1 * m.x(), B = sa1 * m.y(), C = t.z() - ca1 * m.z();
    const double rho = std::hypot(A, B);
    if (rho < 1e-12 || std::abs(C) > rho) continue;
    const double phi = std::atan2(A, B);
    const double delta = std::acos(std::clamp(C / rho, -1.0, 1.0));
    const double roots_th2[2] = {phi + delta, phi - delta};
    for (int j = 0; j < 2; ++j) {
      if (j == 1 && delta == 0.0) break;
      const double th2 = roots_th2[j];
      const Vec3 n = Rx1 * (rot_z(th2) * m);
      // On the base axis the azimuth is free; keep it at 0 there.
      const double th1 = (std::hypot(t.x(), t.y()) < 1e-12)
                             ? r1.theta
                             : std::atan2(t.y(), t.x()) - std::atan2(n.y(), n.x());
      const int slot = 2 * i + j;
      out.q[slot] << revolute_variable(r1, th1), revolute_variable(r2, th2), (d - r3.d) / r3.sign;
      out.valid[slot] = true;
    }
  }
  return out;
}

}  // namespace clasp
