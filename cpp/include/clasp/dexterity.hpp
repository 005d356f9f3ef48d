// Workspace and orientation dexterity (SPEC 3) on the (R, Z) cross-section.
//
// A position P is taken at azimuth 0, P = (R, 0, Z), with the azimuth limits ignored: away
// from them the workspace is rotationally symmetric. Directions are unit vectors in that
// frame (x radial, y tangential, z up), one per antipodal pair.
//
// Structure used: the TCP position and the approach axis z_T depend on the shoulder and on
// the two wrist joints that tilt z_T (q4, q5) only; the last joint spins the tool about z_T
// (a6 = alpha6 = 0). So for each (q4, q5) and each closed-form shoulder branch that reaches P
// inside the limits, the achievable band axes y_T form an arc of the great circle normal to
// z_T. A cluster axis s is achievable iff, somewhere in that feasible wrist region,
// s . z_T(q4, q5) = 0 and the q6 that turns y_T onto +-s lies inside its limits.
//
// That zero set is found on a (q4, q5) grid: on every grid edge with both ends feasible
// where s . z_T changes sign, the crossing is interpolated and the q6 test applied there. A
// direction counts only where the arm can align with it at such a crossing, so the estimate
// converges to |S(P)| / 2 pi from below as the grid is refined (no bin-size strip). Blocks of
// the grid carry a bounding cone of their z_T so that a direction skips blocks whose z_T
// cannot be normal to it.
#pragma once

#include <cstdint>
#include <vector>

#include "clasp/chain.hpp"

namespace clasp {

struct DexterityOptions {
  double wrist_step = 1.5 * M_PI / 180.0;  // rad: grid spacing of q4 and q5 (at most)
  int threads = 0;                         // 0: all hardware threads
};

// n unit vectors spread uniformly over the upper hemisphere (a Fibonacci lattice): equal
// areas on the sphere, so each stands for 2 pi / n steradians of RP^2.
std::vector<Vec3> fibonacci_hemisphere(int n);

struct CellResult {
  bool reachable = false;
  double rho = 0.0;  // fraction of the directions achievable
};

// rho at many positions (R, Z), in parallel over positions; deterministic.
// Throws std::invalid_argument when the chain lacks the structure above.
std::vector<CellResult> dexterity_cells(const Chain& chain, const std::vector<Eigen::Vector2d>& positions,
                                        const std::vector<Vec3>& directions, const DexterityOptions& options);

// Which directions are achievable at one position (for S(P) plots).
std::vector<std::uint8_t> achievable_directions(const Chain& chain, const Eigen::Vector2d& position,
                                                const std::vector<Vec3>& directions, const DexterityOptions& options);

// Distances of the TCP from the elevation pivot: with the wrist neutral (q4..q6 = 0, clamped
// into their limits) and over every wrist posture of the grid.
struct ReachRange {
  double neutral_min, neutral_max, min, max;
};
ReachRange reach_range(const Chain& chain, const DexterityOptions& options);

}  // namespace clasp
