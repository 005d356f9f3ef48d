#include "band_traction.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>

namespace clasp {

namespace {
constexpr double kCarryCapN = 0.05;  // the most a band pushes a loose berry towards the net
}

BandTraction::BandTraction(mjModel* m, mjData* d, std::array<int, 2> band_geom, int sphere_geom,
                           std::vector<BandBerry> berries, std::array<double, 3> closing_axis,
                           std::array<double, 3> down_band, Traction traction)
    : attached(berries.size(), 1),
      taut_s(berries.size(), 0.0),
      m_(m),
      d_(d),
      band_geom_(band_geom),
      sphere_geom_(sphere_geom),
      berries_(std::move(berries)),
      closing_axis_(closing_axis),
      down_band_(down_band),
      traction_(traction) {
  for (auto& t : touched_) t.assign(static_cast<size_t>(m->ngeom), 0);
}

void BandTraction::band_contacts(std::array<double, 2>& normal) {
  // As mj_contactForce reads it on a pyramidal cone: a contact's normal force is the sum of
  // its 2 (dim - 1) pyramid edge forces (one row when frictionless). Only the share along the
  // closing axis presses on the band's face (a berry against the band box's top or end is not
  // pressed into the band). Contacts are taken in MuJoCo's order, so the sums are the same
  // whichever language adds them.
  for (auto& t : touched_) std::fill(t.begin(), t.end(), 0);
  normal = {0.0, 0.0};
  for (int i = 0; i < d_->ncon; ++i) {
    const mjContact& c = d_->contact[i];
    for (int end = 0; end < 2; ++end) {
      for (int side = 0; side < 2; ++side) {
        if (c.geom[end] != band_geom_[side] || c.efc_address < 0) continue;
        const int rows = c.dim > 1 ? 2 * (c.dim - 1) : 1;
        double force = 0.0;
        for (int r = 0; r < rows; ++r) force += d_->efc_force[c.efc_address + r];
        const double on_face = std::fabs(c.frame[0] * closing_axis_[0] + c.frame[1] * closing_axis_[1] +
                                         c.frame[2] * closing_axis_[2]);
        const double n = force * on_face;
        if (n > 0) {
          normal[side] += n;
          const int other = c.geom[1 - end];
          if (other >= 0) touched_[side][other] = 1;
        }
      }
    }
  }
}

double BandTraction::roll(double advance_s) {
  std::array<double, 2> normal;
  band_contacts(normal);
  double sphere_pull = 0.0;
  for (int side = 0; side < 2; ++side) {
    const double pull = std::min(traction_.mu * std::max(normal[side], 0.0), traction_.saturation_n);
    const auto& touched = touched_[side];
    if (sphere_geom_ >= 0 && touched[sphere_geom_]) sphere_pull += pull;
    // the band twists the berries it pulls hard enough in turn, sharing its rolling among them
    long taut = 0;
    for (size_t k = 0; k < berries_.size(); ++k) {
      taut += touched[berries_[k].geom] && attached[k] && pull > berries_[k].detach_force_n;
    }
    const bool any_taut = taut > 0;
    for (size_t k = 0; any_taut && k < berries_.size(); ++k) {
      const BandBerry& b = berries_[k];
      if (!(touched[b.geom] && attached[k] && pull > b.detach_force_n)) continue;
      taut_s[k] += advance_s / static_cast<double>(taut);
      if (taut_s[k] >= b.roll_off_s) {
        attached[k] = 0;
        d_->eq_active[b.weld] = 0;
        m_->body_gravcomp[b.body] = 0.0;  // it falls
      }
    }
    // the band carries what it has rolled off towards the net
    const double carry = std::min(pull, kCarryCapN);
    for (size_t k = 0; k < berries_.size(); ++k) {
      if (!touched[berries_[k].geom] || attached[k]) continue;
      mjtNum* f = d_->xfrc_applied + 6 * berries_[k].body;
      for (int a = 0; a < 3; ++a) f[a] += down_band_[a] * carry;
    }
  }
  return sphere_pull;
}

void BandTraction::step(int n, double advance_s, double* time, double* sphere_pull) {
  for (int i = 0; i < n; ++i) {
    std::memset(d_->xfrc_applied, 0, sizeof(mjtNum) * 6 * m_->nbody);
    sphere_pull[i] = advance_s > 0 ? roll(advance_s) : 0.0;
    mj_step(m_, d_);
    time[i] = d_->time;
  }
}

}  // namespace clasp
