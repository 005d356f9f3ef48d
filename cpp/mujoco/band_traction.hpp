// The gripper bench's bands, stepped with MuJoCo's C API: what sim/gripper_physics.py
// describes (traction from the band's face force, berries rolled off in turn, carried to the
// net), run inside the step loop so that a 2 ms bench step costs no Python. The bench model
// is built and owned by Python; this holds its pointers and the berries' state.
#pragma once

#include <mujoco/mujoco.h>

#include <array>
#include <vector>

namespace clasp {

// One berry between the fingers: where it is in the bench model, and what it takes to roll it off.
struct BandBerry {
  int geom, body, weld;
  double detach_force_n;  // the pull above which the band rolls it off
  double roll_off_s;      // how much rolling (at the reference band speed) that takes
};

// A band's traction law for this grasp: min(mu * N, saturation), N the face force.
struct Traction {
  double mu;            // mu_eff(width) * this grasp's grip
  double saturation_n;  // F_sat(width)
};

class BandTraction {
 public:
  // `closing_axis`: x_T in the bench's world; `down_band`: -y_T, where a rolled berry is carried.
  BandTraction(mjModel* m, mjData* d, std::array<int, 2> band_geom, int sphere_geom,
               std::vector<BandBerry> berries, std::array<double, 3> closing_axis,
               std::array<double, 3> down_band, Traction traction);

  // `n` physics steps with the bands rolling (`advance_s`: rolling per step in reference-speed
  // seconds, 0 when they stand): the time after each step and the bands' pull on the sphere in
  // it (0 without one) go to `time` and `sphere_pull`, n values each.
  void step(int n, double advance_s, double* time, double* sphere_pull);

  std::vector<unsigned char> attached;
  std::vector<double> taut_s;  // rolling each has had, in reference-speed seconds

 private:
  // The face forces pressing on each band and the geoms each band presses on (one step's contacts).
  void band_contacts(std::array<double, 2>& normal);
  double roll(double advance_s);

  mjModel* m_;
  mjData* d_;
  std::array<int, 2> band_geom_;
  int sphere_geom_;
  std::vector<BandBerry> berries_;
  std::array<double, 3> closing_axis_, down_band_;
  Traction traction_;
  std::array<std::vector<unsigned char>, 2> touched_;  // per band: geom id -> touched this step
};

}  // namespace clasp
