// How the arm's controllers follow streamed setpoints: every joint heads for its setpoint on
// a trapezoid re-planned each tick (the stepper firmware's stop-distance law, the Dynamixels'
// profile). The simulator steps it once per control period; the motion planner runs it over a
// whole streamed trajectory to predict where the arm will really be.
#pragma once

#include <Eigen/Core>

#include "clasp/chain.hpp"

namespace clasp {

struct ProfileFollower {
  ProfileFollower(const Vec6& q0, const Vec6& vmax, const Vec6& amax, const Vec6& lower, const Vec6& upper);

  // The setpoint clipped to the limits; returned as set.
  Vec6 set_target(const Vec6& setpoint);
  // Stop as fast as the acceleration allows, from where the joints are.
  void hold();
  void tick(double dt);
  bool moving() const;

  Vec6 q, v, target;
  Vec6 vmax, amax, lower, upper;
};

// One setpoint a tick (rows of `setpoints`), then `settle_ticks` more towards the last until the
// joints stop: the positions after every tick, the start first.
Eigen::Matrix<double, Eigen::Dynamic, kDof, Eigen::RowMajor> follow_setpoints(
    ProfileFollower& follower, const Eigen::Ref<const Eigen::Matrix<double, Eigen::Dynamic, kDof, Eigen::RowMajor>>& setpoints,
    double dt, int settle_ticks);

}  // namespace clasp
