// Inverse kinematics (SPEC 2.1) on Ceres's TinySolver, in two modes:
//  - Pose: reach a full 6-D target exactly; the travel-axis and straight-wrist terms only
//    choose among exact solutions, they never trade accuracy away.
//  - Task: SPEC 2.1's four-block least squares, exactly as published.
// Joint limits are kept by a bounded reparametrisation q = centre + half * sin(x), so every q
// the solver visits, and every q returned, lies inside the limits.
#pragma once

#include <vector>

#include "clasp/chain.hpp"

namespace clasp {

enum class IkMode { Pose, Task };

// Result codes, Ruckig-style: 0 is success, negative values say why not.
enum class IkStatus {
  Success = 0,
  OutOfReach = -1,              // no shoulder configuration reaches the position at all
  JointLimits = -2,             // reachable by the geometry, but not inside the joint limits
  OrientationUnreachable = -3,  // the position is met, the orientation is not
  NotConverged = -4,            // no start met the tolerances (chain without a closed-form shoulder)
};

struct IkOptions {
  IkMode mode = IkMode::Pose;
  double position_tolerance = 1e-6;                     // m: success threshold on |p - p_d|
  double orientation_tolerance = 1e-3 * M_PI / 180.0;   // rad: success threshold on |phi(R_d^T R)|
  // Scales of the four task-mode blocks (SPEC 2.1); pose mode uses the last two for its
  // secondary objective.
  double scale_position = 0.005;                        // m
  double scale_orientation = 10.0 * M_PI / 180.0;       // rad
  double scale_travel_axis = 5.0 * M_PI / 180.0;        // rad
  double scale_straight_wrist = 33.0 * M_PI / 180.0;    // rad
  int max_iterations = 100;                             // per start
};

struct IkResult {
  Vec6 q = Vec6::Zero();
  bool success = false;
  IkStatus status = IkStatus::NotConverged;
  double position_error = 0.0;     // m
  double orientation_error = 0.0;  // rad
  double cost = 0.0;               // SPEC 2.1 objective ||r(q)||^2 at q (both modes)
  int iterations = 0;              // solver iterations, all starts together
  int starts = 0;                  // starts tried
};

// q0: warm start (the current configuration), or nullptr.
IkResult solve_ik(const Chain& chain, const Pose& target, const Vec6* q0, const IkOptions& options);

// Many targets on `threads` worker threads (0: all hardware threads). q0 is nullptr, one
// configuration for all, or one per target (q0_per_target).
std::vector<IkResult> solve_ik_batch(const Chain& chain, const std::vector<Pose>& targets,
                                     const Vec6* q0, bool q0_per_target, const IkOptions& options,
                                     int threads);

// SPEC 2.1's objective ||r(q)||^2 for a configuration (the reference implementations compare on it).
double task_objective(const Chain& chain, const Pose& target, const Vec6& q, const IkOptions& options);

// SPEC 2.1's residual vector r(q) (10) and its analytic Jacobian (10 x 6, row-major), for tests.
void task_residual(const Chain& chain, const Pose& target, const Vec6& q, const IkOptions& options,
                   double* residual, double* jacobian_row_major);

// The starts task mode solves from (SPEC 2.1), for reference implementations to share.
std::vector<Vec6> task_starts(const Chain& chain, const Pose& target, const Vec6* q0);

const char* status_reason(IkStatus status);

}  // namespace clasp
