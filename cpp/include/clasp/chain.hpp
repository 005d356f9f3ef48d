// The robot model: six standard-DH rows with their joint limits, immutable once built.
// Algorithms take a `const Chain&` and keep their scratch space elsewhere, so one Chain
// serves any number of solver threads at once.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <string>
#include <vector>

namespace clasp {

constexpr int kDof = 6;
using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;
using Vec6 = Eigen::Matrix<double, kDof, 1>;
using Jacobian = Eigen::Matrix<double, 6, kDof>;  // rows: linear (m per unit), angular (rad per unit)

enum class JointType { Revolute, Prismatic };

// One row: T = Rz(theta) Tz(d) Tx(a) Rx(alpha). The joint variable q enters theta
// (revolute) or d (prismatic) as `offset + sign * q`. SI units throughout: m, rad.
struct DHRow {
  JointType type = JointType::Revolute;
  double theta = 0.0;  // rad; the offset of theta for a revolute joint, the fixed theta otherwise
  double d = 0.0;      // m; the offset of d for a prismatic joint, the fixed d otherwise
  double a = 0.0;      // m
  double alpha = 0.0;  // rad
  double sign = 1.0;   // +1 or -1
  double lower = 0.0;  // joint-variable limits (rad or m)
  double upper = 0.0;
};

// A rigid transform as rotation + translation (cheaper to compose than a 4x4).
struct Pose {
  Mat3 R = Mat3::Identity();
  Vec3 p = Vec3::Zero();
  Pose operator*(const Pose& o) const { return {R * o.R, p + R * o.p}; }
};

class Chain {
 public:
  // travel_joint: the prismatic joint whose direction u(q) the task-mode IK aligns with the
  // approach axis; straight_wrist_joint: the joint whose variable task mode pulls towards 0.
  // Throws std::invalid_argument naming the joint when a row is not usable.
  Chain(const std::vector<DHRow>& rows, int travel_joint, int straight_wrist_joint);

  const DHRow& row(int i) const { return rows_[i]; }
  int travel_joint() const { return travel_joint_; }
  int straight_wrist_joint() const { return straight_wrist_joint_; }
  const Vec6& lower() const { return lower_; }
  const Vec6& upper() const { return upper_; }

  // The transform of row i for joint value q (frame i-1 to frame i).
  Pose link(int i, double q) const;

  // Whether joints 1-3 are revolute-revolute-prismatic with a1 = 0 and joint axes 1 and 2
  // not parallel: the structure for which solve_shoulder() has a closed form.
  bool has_shoulder_closed_form() const { return shoulder_closed_form_; }

  bool within_limits(const Vec6& q, double slack = 0.0) const;

 private:
  std::array<DHRow, kDof> rows_;
  std::array<double, kDof> sin_alpha_{}, cos_alpha_{};
  std::array<double, kDof> sin_theta_{}, cos_theta_{};  // of the fixed theta of non-revolute rows
  Vec6 lower_, upper_;
  int travel_joint_;
  int straight_wrist_joint_;
  bool shoulder_closed_form_ = false;
};

}  // namespace clasp
