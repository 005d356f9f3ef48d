#include "clasp/ik.hpp"

#include <ceres/tiny_solver.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <stdexcept>

#include "clasp/box_lm.hpp"
#include "clasp/ik_residuals.hpp"
#include "clasp/kinematics.hpp"
#include "clasp/parallel.hpp"
#include "clasp/shoulder.hpp"
#include "clasp/so3.hpp"

namespace clasp {

namespace {

// Wrist seeds as fractions of the way from 0 towards a limit: (q4, q5) pairs; 0 is the
// straight wrist, which comes first because the secondary objective prefers it.
constexpr std::array<std::array<double, 2>, 9> kWristSeeds{{
    {0.0, 0.0}, {-0.6, 0.0}, {0.6, 0.0}, {0.0, -0.6}, {0.0, 0.6},
    {-0.6, -0.6}, {0.6, 0.6}, {-0.6, 0.6}, {0.6, -0.6},
}};
// Elevation fractions of the range for the fixed seeds that do not come from the closed form.
constexpr std::array<double, 3> kElevationSeeds{0.2, 0.5, 0.8};

double towards_limit(const Chain& chain, int i, double fraction) {
  const double base = std::clamp(0.0, chain.lower()[i], chain.upper()[i]);
  const double limit = fraction < 0 ? chain.lower()[i] : chain.upper()[i];
  return base + std::abs(fraction) * (limit - base);
}

Vec3 wrist_seed(const Chain& chain, const std::array<double, 2>& s) {
  return Vec3(towards_limit(chain, 3, s[0]), towards_limit(chain, 4, s[1]), towards_limit(chain, 5, 0.0));
}

// Turn the last joint so that the tool orientation comes as close to R_d as it can:
// maximise tr(Rot(a, phi) N), N = R0 R_d^T, a the last joint's world axis.
void align_last_joint(const Chain& chain, const Mat3& R_d, Vec6& q) {
  const int last = kDof - 1;
  if (chain.row(last).type != JointType::Revolute) return;
  Frames F;
  forward(chain, q, F);
  const Vec3 a = joint_axis(chain, F, last);
  Mat3 S;
  S << 0, -a.z(), a.y(), a.z(), 0, -a.x(), -a.y(), a.x(), 0;
  const Mat3 N = F.tool().R * R_d.transpose();
  const double A = (S * N).trace(), B = (S * S * N).trace();
  const double phi = std::atan2(A, -B);
  q[last] = std::clamp(q[last] + phi, chain.lower()[last], chain.upper()[last]);
}

struct StartList {
  std::array<Vec6, 64> q;
  int n = 0;
  void push(const Vec6& v) {
    if (n < static_cast<int>(q.size())) q[n++] = v;
  }
};

// Closed-form shoulder starts for one wrist seed: every branch, clamped into the limits.
void push_shoulder_starts(const Chain& chain, const Pose& target, const Vec3& wrist, bool within_only,
                          StartList& out) {
  if (!chain.has_shoulder_closed_form()) return;
  const ShoulderSolutions sol = solve_shoulder(chain, target.p, wrist);
  for (int k = 0; k < 4; ++k) {
    if (!sol.valid[k]) continue;
    Vec6 q;
    q << sol.q[k], wrist;
    if (within_only && !chain.within_limits(q, 1e-9)) continue;
    q = q.cwiseMax(chain.lower()).cwiseMin(chain.upper());
    align_last_joint(chain, target.R, q);
    out.push(q);
  }
}

// The fixed seed set: azimuth turned towards the target, elevations across the range, the
// extension mid-range and a few wrist postures.
void push_fixed_seeds(const Chain& chain, const Pose& target, StartList& out) {
  Vec6 mid = 0.5 * (chain.lower() + chain.upper());
  const Vec3 p_mid = fk(chain, mid).p;
  double q1 = mid[0];
  if (chain.row(0).type == JointType::Revolute && target.p.head<2>().norm() > 1e-9) {
    q1 += std::remainder(std::atan2(target.p.y(), target.p.x()) - std::atan2(p_mid.y(), p_mid.x()),
                         2.0 * M_PI) / chain.row(0).sign;
  }
  for (double e : kElevationSeeds) {
    for (int w : {0, 5, 6}) {
      Vec6 q = mid;
      q[0] = q1;
      q[1] = chain.lower()[1] + e * (chain.upper()[1] - chain.lower()[1]);
      q.tail<3>() = wrist_seed(chain, kWristSeeds[w]);
      q = q.cwiseMax(chain.lower()).cwiseMin(chain.upper());
      align_last_joint(chain, target.R, q);
      out.push(q);
    }
  }
}

struct Attempt {
  Vec6 q;
  double position_error, orientation_error;
  bool converged;
  int iterations;
};

Attempt evaluate(const Chain& chain, const Pose& target, const Vec6& q, bool converged, int iterations) {
  Attempt a;
  a.q = q.cwiseMax(chain.lower()).cwiseMin(chain.upper());
  const Pose T = fk(chain, a.q);
  a.position_error = (T.p - target.p).norm();
  a.orientation_error = rotation_log(target.R.transpose() * T.R).norm();
  a.converged = converged;
  a.iterations = iterations;
  return a;
}

TaskResidual make_task_residual(const Chain& chain, const Pose& target, const IkOptions& o) {
  return TaskResidual{chain, target, 1.0 / o.scale_position, 1.0 / o.scale_orientation,
                      1.0 / o.scale_travel_axis, 1.0 / o.scale_straight_wrist};
}

// Pose mode drives the residual to zero; its solutions lie inside the limits, so TinySolver
// over the sin-bounded parameters serves (cost_threshold ends it at |r| < 1e-2 tolerances).
Attempt run_pose_start(const PoseResidual& residual, const BoundedJoints& bounds, const Vec6& q_start,
                       const IkOptions& options) {
  const SinBounded<PoseResidual> bounded{residual, bounds};
  ceres::TinySolver<SinBounded<PoseResidual>> solver;
  solver.options.max_num_iterations = options.max_iterations;
  solver.options.cost_threshold = 0.5 * 1e-4;
  solver.options.gradient_tolerance = 1e-14;
  solver.options.parameter_tolerance = 1e-12;
  solver.options.function_tolerance = 1e-15;
  Vec6 x = bounds.x(q_start);
  const auto& summary = solver.Solve(bounded, &x);
  return evaluate(residual.chain, residual.target, bounds.q(x), summary.status != decltype(solver)::HIT_MAX_ITERATIONS,
                  summary.iterations);
}

// Task mode has a non-zero minimum, often on a joint limit: the box-constrained LM, stopping
// by scipy's rule (an accepted step that lowers the cost by less than 1e-8 of it).
Attempt run_task_start(const TaskResidual& residual, const Vec6& q_start, const IkOptions& options) {
  BoxLevenbergMarquardt<TaskResidual> solver;
  solver.options.max_iterations = options.max_iterations;
  Vec6 q = q_start;
  const auto summary = solver.Solve(residual, residual.chain.lower(), residual.chain.upper(), &q);
  return evaluate(residual.chain, residual.target, q, summary.converged, summary.iterations);
}

bool meets(const Attempt& a, const IkOptions& o) {
  return a.position_error <= o.position_tolerance && a.orientation_error <= o.orientation_tolerance;
}

// Why nothing met the tolerances, from the shoulder geometry over the wrist seeds: if some
// configuration inside the limits puts the TCP at the target, the orientation is what fails;
// if only the azimuth or elevation limits stand in the way, the joint limits; else the
// extension cannot reach that far (or near): out of reach.
IkStatus failure_reason(const Chain& chain, const Pose& target, const Attempt& best, const IkOptions& o) {
  if (best.position_error <= o.position_tolerance) return IkStatus::OrientationUnreachable;
  if (!chain.has_shoulder_closed_form()) return IkStatus::NotConverged;
  constexpr int kExtension = 2;  // the closed form's prismatic joint
  bool extension_reaches = false;
  for (const auto& s : kWristSeeds) {
    const Vec3 wrist = wrist_seed(chain, s);
    const ShoulderSolutions sol = solve_shoulder(chain, target.p, wrist);
    for (int k = 0; k < 4; ++k) {
      if (!sol.valid[k]) continue;
      Vec6 q;
      q << sol.q[k], wrist;
      if (chain.within_limits(q, 1e-9)) return IkStatus::OrientationUnreachable;
      extension_reaches |= q[kExtension] >= chain.lower()[kExtension] - 1e-9 &&
                           q[kExtension] <= chain.upper()[kExtension] + 1e-9;
    }
  }
  return extension_reaches ? IkStatus::JointLimits : IkStatus::OutOfReach;
}

double secondary_cost(const Chain& chain, const Pose& target, const Vec6& q, const IkOptions& o) {
  Frames F;
  forward(chain, q, F);
  const double du = (travel_axis(chain, F) - target.R.col(2)).norm() / o.scale_travel_axis;
  const double dw = q[chain.straight_wrist_joint()] / o.scale_straight_wrist;
  return du * du + dw * dw;
}

void check_target(const Pose& target) {
  if (!is_rigid(target.R, target.p)) {
    throw std::invalid_argument("the target is not a finite rigid transform (NaN, or R not a rotation)");
  }
}

IkResult finish(const Chain& chain, const Pose& target, const Attempt& best, bool success,
                const IkOptions& o, int iterations, int starts) {
  IkResult r;
  r.q = best.q;
  r.success = success;
  r.status = success ? IkStatus::Success : failure_reason(chain, target, best, o);
  r.position_error = best.position_error;
  r.orientation_error = best.orientation_error;
  r.cost = task_objective(chain, target, best.q, o);
  r.iterations = iterations;
  r.starts = starts;
  return r;
}

IkResult solve_pose(const Chain& chain, const Pose& target, const Vec6* q0, const IkOptions& o) {
  const BoundedJoints bounds(chain);
  // Residual units: one tolerance = one unit, so the two blocks weigh alike.
  const PoseResidual residual{chain, target, 1.0 / o.position_tolerance, 1.0 / o.orientation_tolerance};
  int iterations = 0, starts = 0;
  Attempt best{};
  double best_score = INFINITY;
  auto attempt = [&](const Vec6& q_start) {
    const Attempt a = run_pose_start(residual, bounds, q_start, o);
    iterations += a.iterations;
    ++starts;
    const double score = std::pow(a.position_error / o.position_tolerance, 2) +
                         std::pow(a.orientation_error / o.orientation_tolerance, 2);
    if (starts == 1 || score < best_score) {   // the first attempt stands even where no score is finite
      best_score = score;
      best = a;
    }
    return a;
  };

  if (q0) {
    const Attempt a = attempt(q0->cwiseMax(chain.lower()).cwiseMin(chain.upper()));
    if (meets(a, o)) return finish(chain, target, a, true, o, iterations, starts);
  }
  // Tier 1: the straight-wrist closed-form branches. Several may be exact; the secondary
  // objective picks among them.
  StartList tier1;
  push_shoulder_starts(chain, target, wrist_seed(chain, kWristSeeds[0]), true, tier1);
  const Attempt* chosen = nullptr;
  std::array<Attempt, 64> exact;
  int n_exact = 0;
  for (int k = 0; k < tier1.n; ++k) {
    const Attempt a = attempt(tier1.q[k]);
    if (meets(a, o)) exact[n_exact++] = a;
  }
  double best_secondary = INFINITY;
  for (int k = 0; k < n_exact; ++k) {
    const double s = secondary_cost(chain, target, exact[k].q, o);
    if (s < best_secondary) {
      best_secondary = s;
      chosen = &exact[k];
    }
  }
  if (chosen) return finish(chain, target, *chosen, true, o, iterations, starts);

  // Tier 2: every other start, first exact one wins.
  StartList rest;
  for (std::size_t w = 1; w < kWristSeeds.size(); ++w) {
    push_shoulder_starts(chain, target, wrist_seed(chain, kWristSeeds[w]), false, rest);
  }
  push_shoulder_starts(chain, target, wrist_seed(chain, kWristSeeds[0]), false, rest);
  push_fixed_seeds(chain, target, rest);
  for (int k = 0; k < rest.n; ++k) {
    const Attempt a = attempt(rest.q[k]);
    if (meets(a, o)) return finish(chain, target, a, true, o, iterations, starts);
  }
  return finish(chain, target, best, false, o, iterations, starts);
}

// SPEC 2.1's starts: the closed-form shoulder for the target (straight wrist), the fixed
// seed set, and the warm start.
StartList task_start_list(const Chain& chain, const Pose& target, const Vec6* q0) {
  StartList starts;
  // The nominal configuration: the branches inside the limits, or all of them clamped when
  // none is.
  const Vec3 straight = wrist_seed(chain, kWristSeeds[0]);
  push_shoulder_starts(chain, target, straight, true, starts);
  if (starts.n == 0) push_shoulder_starts(chain, target, straight, false, starts);
  push_fixed_seeds(chain, target, starts);
  if (q0) starts.push(q0->cwiseMax(chain.lower()).cwiseMin(chain.upper()));
  return starts;
}

IkResult solve_task(const Chain& chain, const Pose& target, const Vec6* q0, const IkOptions& o) {
  const TaskResidual residual = make_task_residual(chain, target, o);
  const StartList starts = task_start_list(chain, target, q0);

  // SPEC 2.1: among converged starts keep the smallest TCP position error. Errors within
  // kTie of the best count as equal and the objective decides, so that two starts landing
  // on the same minimum a nanometre apart do not pick the worse objective.
  constexpr double kTie = 1e-4;  // m
  int iterations = 0;
  std::array<Attempt, 64> done;
  std::array<double, 64> objective;
  for (int k = 0; k < starts.n; ++k) {
    done[k] = run_task_start(residual, starts.q[k], o);
    objective[k] = task_objective(chain, target, done[k].q, o);
    iterations += done[k].iterations;
  }
  bool any_converged = false;
  for (int k = 0; k < starts.n; ++k) any_converged |= done[k].converged;
  double min_err = INFINITY;
  for (int k = 0; k < starts.n; ++k) {
    if (done[k].converged || !any_converged) min_err = std::min(min_err, done[k].position_error);
  }
  int pick = 0;
  double pick_objective = INFINITY;
  for (int k = 0; k < starts.n; ++k) {
    if (!(done[k].converged || !any_converged) || done[k].position_error > min_err + kTie) continue;
    if (objective[k] < pick_objective) {
      pick_objective = objective[k];
      pick = k;
    }
  }
  return finish(chain, target, done[pick], meets(done[pick], o), o, iterations, starts.n);
}

}  // namespace

double task_objective(const Chain& chain, const Pose& target, const Vec6& q, const IkOptions& o) {
  Eigen::Matrix<double, TaskResidual::NUM_RESIDUALS, 1> r;
  make_task_residual(chain, target, o)(q.data(), r.data(), nullptr);
  return r.squaredNorm();
}

void task_residual(const Chain& chain, const Pose& target, const Vec6& q, const IkOptions& o, double* residual,
                   double* jacobian_row_major) {
  Eigen::Matrix<double, TaskResidual::NUM_RESIDUALS, kDof> J;
  make_task_residual(chain, target, o)(q.data(), residual, J.data());
  Eigen::Map<Eigen::Matrix<double, TaskResidual::NUM_RESIDUALS, kDof, Eigen::RowMajor>> out(jacobian_row_major);
  out = J;
}

std::vector<Vec6> task_starts(const Chain& chain, const Pose& target, const Vec6* q0) {
  const StartList list = task_start_list(chain, target, q0);
  return std::vector<Vec6>(list.q.begin(), list.q.begin() + list.n);
}

// Beyond this distance from the base no target is within an arm's reach, and the solvers'
// squared residuals would overflow (a target at 1e160 m gave uninitialised joints).
constexpr double kFarTarget_m = 1e3;

// A failure at the start configuration: the warm start, else the middle of the limits.
IkResult unreached(const Chain& chain, const Pose& target, const Vec6* q0, IkStatus status) {
  IkResult r;
  r.q = q0 ? Vec6(q0->cwiseMax(chain.lower()).cwiseMin(chain.upper())) : Vec6(0.5 * (chain.lower() + chain.upper()));
  const Pose T = fk(chain, r.q);
  r.success = false;
  r.status = status;
  r.position_error = (T.p - target.p).stableNorm();
  r.orientation_error = rotation_log(target.R.transpose() * T.R).norm();
  r.cost = INFINITY;   // not defined where nothing was solved
  return r;
}

IkResult solve_ik(const Chain& chain, const Pose& target, const Vec6* q0, const IkOptions& options) {
  check_target(target);
  if (q0 && !q0->allFinite()) throw std::invalid_argument("the warm start q0 holds NaN or inf");
  if (target.p.stableNorm() > kFarTarget_m) return unreached(chain, target, q0, IkStatus::OutOfReach);
  IkResult r = options.mode == IkMode::Pose ? solve_pose(chain, target, q0, options)
                                            : solve_task(chain, target, q0, options);
  if (!r.q.allFinite() || !std::isfinite(r.position_error) || !std::isfinite(r.orientation_error)) {
    IkResult failed = unreached(chain, target, q0, IkStatus::NotConverged);   // no start's arithmetic held
    failed.iterations = r.iterations;
    failed.starts = r.starts;
    return failed;
  }
  return r;
}

std::vector<IkResult> solve_ik_batch(const Chain& chain, const std::vector<Pose>& targets, const Vec6* q0,
                                     bool q0_per_target, const IkOptions& options, int threads) {
  for (std::size_t i = 0; i < targets.size(); ++i) {
    if (!is_rigid(targets[i].R, targets[i].p)) {
      throw std::invalid_argument("target " + std::to_string(i) +
                                  " is not a finite rigid transform (NaN, or R not a rotation)");
    }
  }
  std::vector<IkResult> results(targets.size());
  parallel_for(targets.size(), threads, 16, [&]() {
    return [&](std::size_t i) {
      const Vec6* start = q0 ? (q0_per_target ? q0 + i : q0) : nullptr;
      results[i] = solve_ik(chain, targets[i], start, options);
    };
  });
  return results;
}

const char* status_reason(IkStatus status) {
  switch (status) {
    case IkStatus::Success: return "ok";
    case IkStatus::OutOfReach: return "out of reach";
    case IkStatus::JointLimits: return "joint limits";
    case IkStatus::OrientationUnreachable: return "orientation not achievable";
    case IkStatus::NotConverged: return "not converged";
  }
  return "unknown";
}

}  // namespace clasp
