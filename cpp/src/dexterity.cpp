#include "clasp/dexterity.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <stdexcept>

#include "clasp/kinematics.hpp"
#include "clasp/parallel.hpp"
#include "clasp/shoulder.hpp"

namespace clasp {

namespace {

constexpr int kBranches = 4;
constexpr int kBlock = 4;  // grid cells per block side

void check_structure(const Chain& chain) {
  if (!chain.has_shoulder_closed_form()) {
    throw std::invalid_argument("dexterity needs a revolute-revolute-prismatic shoulder with a1 = 0");
  }
  const DHRow& last = chain.row(kDof - 1);
  if (last.type != JointType::Revolute || std::abs(last.a) > 1e-12 || std::abs(std::sin(last.alpha)) > 1e-12) {
    throw std::invalid_argument("dexterity needs the last joint to spin the tool about z_T (revolute, a6 = alpha6 = 0)");
  }
}

struct Axis {
  int n;
  double lo, step;
  double at(int i) const { return lo + i * step; }
};

Axis wrist_axis(const Chain& chain, int joint, double max_step) {
  const double lo = chain.lower()[joint], hi = chain.upper()[joint];
  if (hi - lo < 1e-12) return {1, lo, 0.0};
  const int n = static_cast<int>(std::ceil((hi - lo) / max_step)) + 1;
  return {n, lo, (hi - lo) / (n - 1)};
}

// The allowed turns a = s6 * q6 of the last joint, modulo pi (y_T and -y_T are one axis).
struct SpinRange {
  double a_min, a_max;
  bool full;
  bool contains_mod_pi(double a) const {
    if (full) return true;
    return std::floor((a_max - a) / M_PI) >= std::ceil((a_min - a) / M_PI);
  }
};

// Everything about one position that does not depend on the direction: per branch and grid
// vertex, whether the shoulder reaches P inside its limits, z_T, and x_T, y_T at q6 = 0.
class PositionGrid {
 public:
  PositionGrid(const Chain& chain, const DexterityOptions& options)
      : chain_(chain), a4_(wrist_axis(chain, 3, options.wrist_step)), a5_(wrist_axis(chain, 4, options.wrist_step)) {
    const int n = a4_.n * a5_.n;
    for (auto& b : branch_) b.resize(n);
    const int blocks = block_count(a4_.n) * block_count(a5_.n);
    for (auto& c : cones_) c.resize(blocks);
    // x_T, y_T are sampled at q6 = q6_ref; turning the last joint by dq6 from there turns them
    // by s6 * dq6 about z_T.
    const DHRow& last = chain.row(kDof - 1);
    q6_ref_ = std::clamp(0.0, last.lower, last.upper);
    const double a0 = last.sign * (last.lower - q6_ref_), a1 = last.sign * (last.upper - q6_ref_);
    spin_ = {std::min(a0, a1), std::max(a0, a1), std::abs(a1 - a0) >= M_PI};
  }

  // Fill the grid for P; returns whether any branch reaches P anywhere on it.
  bool build(const Vec3& P) {
    bool reachable = false;
    for (int i = 0; i < a4_.n; ++i) {
      for (int j = 0; j < a5_.n; ++j) {
        const Vec3 wrist(a4_.at(i), a5_.at(j), q6_ref_);
        const ShoulderSolutions sol = solve_shoulder(chain_, P, wrist);
        for (int k = 0; k < kBranches; ++k) {
          Vertex& v = branch_[k][index(i, j)];
          v.feasible = false;
          if (!sol.valid[k]) continue;
          Vec6 q;
          q << sol.q[k], wrist;
          // The azimuth is free here (rotational symmetry); elevation and extension are not.
          if (q[1] < chain_.lower()[1] || q[1] > chain_.upper()[1] || q[2] < chain_.lower()[2] ||
              q[2] > chain_.upper()[2]) {
            continue;
          }
          const Pose T = fk(chain_, q);
          v.feasible = true;
          v.z = T.R.col(2);
          v.x0 = T.R.col(0);
          v.y0 = T.R.col(1);
          reachable = true;
        }
      }
    }
    if (reachable) build_cones();
    return reachable;
  }

  bool achievable(const Vec3& s) const {
    for (int k = 0; k < kBranches; ++k) {
      const int nb4 = block_count(a4_.n), nb5 = block_count(a5_.n);
      for (int bi = 0; bi < nb4; ++bi) {
        for (int bj = 0; bj < nb5; ++bj) {
          const Cone& cone = cones_[k][bi * nb5 + bj];
          if (cone.empty || std::abs(s.dot(cone.axis)) > cone.sin_half_angle) continue;
          if (block_has_alignment(k, bi, bj, s)) return true;
        }
      }
    }
    return false;
  }

 private:
  struct Vertex {
    bool feasible = false;
    Vec3 z, x0, y0;
  };
  struct Cone {
    bool empty = true;
    Vec3 axis;
    double sin_half_angle;  // >= 1: no pruning
  };

  static int block_count(int n) { return std::max(1, (n - 1 + kBlock - 1) / kBlock); }
  int index(int i, int j) const { return i * a5_.n + j; }
  // Vertex ranges of a block, its far edge included (shared with the next block).
  std::pair<int, int> span(int b, int n) const { return {b * kBlock, std::min(n - 1, (b + 1) * kBlock)}; }

  void build_cones() {
    const int nb4 = block_count(a4_.n), nb5 = block_count(a5_.n);
    for (int k = 0; k < kBranches; ++k) {
      for (int bi = 0; bi < nb4; ++bi) {
        for (int bj = 0; bj < nb5; ++bj) {
          Cone& cone = cones_[k][bi * nb5 + bj];
          const auto [i0, i1] = span(bi, a4_.n);
          const auto [j0, j1] = span(bj, a5_.n);
          Vec3 sum = Vec3::Zero();
          int count = 0;
          for (int i = i0; i <= i1; ++i) {
            for (int j = j0; j <= j1; ++j) {
              const Vertex& v = branch_[k][index(i, j)];
              if (v.feasible) {
                sum += v.z;
                ++count;
              }
            }
          }
          cone.empty = count < 2;
          if (cone.empty) continue;
          cone.axis = sum.norm() > 1e-9 ? Vec3(sum.normalized()) : Vec3::UnitZ();
          double min_cos = 1.0;
          for (int i = i0; i <= i1; ++i) {
            for (int j = j0; j <= j1; ++j) {
              const Vertex& v = branch_[k][index(i, j)];
              if (v.feasible) min_cos = std::min(min_cos, v.z.dot(cone.axis));
            }
          }
          // s . z = 0 for some z of the cone only if |s . axis| <= sin(half angle); a little
          // slack covers rounding.
          const double half = std::acos(std::clamp(min_cos, -1.0, 1.0));
          cone.sin_half_angle = half >= M_PI / 2 ? 2.0 : std::sin(half) + 1e-9;
        }
      }
    }
  }

  // The grid edges of one block (both ends feasible) where s . z_T changes sign, each with
  // the q6 test at the interpolated crossing. (Computing s . z_T once per vertex first was
  // measured slower: the scan usually stops at an early crossing.)
  bool block_has_alignment(int k, int bi, int bj, const Vec3& s) const {
    const auto [i0, i1] = span(bi, a4_.n);
    const auto [j0, j1] = span(bj, a5_.n);
    const std::vector<Vertex>& g = branch_[k];
    auto aligned_on_edge = [&](const Vertex& a, const Vertex& b) {
      if (!a.feasible || !b.feasible) return false;
      const double ha = s.dot(a.z), hb = s.dot(b.z);
      if ((ha > 0 && hb > 0) || (ha < 0 && hb < 0) || (ha == 0 && hb == 0)) return false;
      const double t = ha / (ha - hb);
      const double alpha = s.dot(a.x0 + t * (b.x0 - a.x0));
      const double beta = s.dot(a.y0 + t * (b.y0 - a.y0));
      // y_T(a) = cos(a) y0 - sin(a) x0 is parallel to s when tan(a) = -alpha / beta.
      return spin_.contains_mod_pi(std::atan2(-alpha, beta));
    };
    for (int i = i0; i <= i1; ++i) {
      for (int j = j0; j <= j1; ++j) {
        const Vertex& v = g[index(i, j)];
        if (j < j1 && aligned_on_edge(v, g[index(i, j + 1)])) return true;
        if (i < i1 && aligned_on_edge(v, g[index(i + 1, j)])) return true;
      }
    }
    return false;
  }

  const Chain& chain_;
  Axis a4_, a5_;
  double q6_ref_;
  SpinRange spin_;
  std::array<std::vector<Vertex>, kBranches> branch_;
  std::array<std::vector<Cone>, kBranches> cones_;
};

Vec3 position_at(const Eigen::Vector2d& rz) { return Vec3(rz[0], 0.0, rz[1]); }

}  // namespace

std::vector<Vec3> fibonacci_hemisphere(int n) {
  if (n < 1) throw std::invalid_argument("the number of directions must be positive");
  std::vector<Vec3> out(n);
  const double golden = M_PI * (3.0 - std::sqrt(5.0));
  for (int i = 0; i < n; ++i) {
    const double z = (i + 0.5) / n;  // uniform in z is uniform in area (Archimedes)
    const double r = std::sqrt(std::max(0.0, 1.0 - z * z));
    out[i] = Vec3(r * std::cos(golden * i), r * std::sin(golden * i), z);
  }
  return out;
}

std::vector<CellResult> dexterity_cells(const Chain& chain, const std::vector<Eigen::Vector2d>& positions,
                                        const std::vector<Vec3>& directions, const DexterityOptions& options) {
  check_structure(chain);
  std::vector<CellResult> results(positions.size());
  parallel_for(positions.size(), options.threads, 1, [&]() {
    return [&, grid = PositionGrid(chain, options)](std::size_t c) mutable {
      CellResult& r = results[c];
      r.reachable = grid.build(position_at(positions[c]));
      if (!r.reachable) return;
      std::size_t hits = 0;
      for (const Vec3& s : directions) hits += grid.achievable(s);
      r.rho = static_cast<double>(hits) / directions.size();
    };
  });
  return results;
}

std::vector<std::uint8_t> achievable_directions(const Chain& chain, const Eigen::Vector2d& position,
                                                const std::vector<Vec3>& directions, const DexterityOptions& options) {
  check_structure(chain);
  PositionGrid grid(chain, options);
  std::vector<std::uint8_t> out(directions.size(), 0);
  if (!grid.build(position_at(position))) return out;
  for (std::size_t i = 0; i < directions.size(); ++i) out[i] = grid.achievable(directions[i]);
  return out;
}

ReachRange reach_range(const Chain& chain, const DexterityOptions& options) {
  check_structure(chain);
  auto clamp_joint = [&](int j) { return std::clamp(0.0, chain.lower()[j], chain.upper()[j]); };
  const auto neutral = pivot_distance_range(shoulder_geometry(chain, Vec3(clamp_joint(3), clamp_joint(4), clamp_joint(5))));
  ReachRange r{neutral.first, neutral.second, INFINITY, -INFINITY};
  const Axis a4 = wrist_axis(chain, 3, options.wrist_step), a5 = wrist_axis(chain, 4, options.wrist_step);
  for (int i = 0; i < a4.n; ++i) {
    for (int j = 0; j < a5.n; ++j) {
      const auto range = pivot_distance_range(shoulder_geometry(chain, Vec3(a4.at(i), a5.at(j), clamp_joint(5))));
      r.min = std::min(r.min, range.first);
      r.max = std::max(r.max, range.second);
    }
  }
  return r;
}

}  // namespace clasp
