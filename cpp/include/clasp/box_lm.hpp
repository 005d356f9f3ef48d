// Box-constrained Levenberg-Marquardt for small dense least-squares problems, over the same
// functors as ceres::TinySolver (NUM_RESIDUALS, NUM_PARAMETERS, operator()(x, r, J)).
//
// TinySolver has no bounds. Where the optimum lies on a bound, a smooth reparametrisation
// makes the Gauss-Newton curvature vanish there and the solver crawls; this one keeps the
// bounds by projection inside the iteration instead: variables on a bound whose gradient
// pushes outwards are held (the active set), the damped step is solved for the others, and
// the trial point is projected back into the box. Step acceptance and damping follow
// TinySolver's (Nielsen's) rule.
#pragma once

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>

namespace clasp {

template <typename Function>
class BoxLevenbergMarquardt {
 public:
  static constexpr int R = Function::NUM_RESIDUALS;
  static constexpr int P = Function::NUM_PARAMETERS;
  using Vec = Eigen::Matrix<double, P, 1>;

  struct Options {
    int max_iterations = 100;
    double function_tolerance = 1e-8;   // stop when an accepted step lowers the cost by less than this share of it (scipy's ftol)
    double gradient_tolerance = 1e-10;  // stop when the projected gradient is smaller (max norm)
    double step_tolerance = 1e-10;      // stop when |dx| < step_tolerance * (|x| + step_tolerance)
  };
  struct Summary {
    int iterations = 0;
    bool converged = false;
    double cost = 0.0;  // 1/2 |r|^2
  };

  Summary Solve(const Function& f, const Vec& lower, const Vec& upper, Vec* x_io) const {
    Vec& x = *x_io;
    x = x.cwiseMax(lower).cwiseMin(upper);
    Eigen::Matrix<double, R, 1> r, r_new;
    Eigen::Matrix<double, R, P> J, J_new;
    Summary s;
    f(x.data(), r.data(), J.data());
    double cost = 0.5 * r.squaredNorm();
    double mu = 1e-3, nu = 2.0;  // damping relative to diag(J^T J), Marquardt's scaling
    for (s.iterations = 1; s.iterations <= options.max_iterations; ++s.iterations) {
      const Vec g = J.transpose() * r;
      const Eigen::Matrix<double, P, P> H = J.transpose() * J;
      // Projected gradient: zero where a bound blocks the descent direction.
      Vec free = Vec::Ones();
      for (int i = 0; i < P; ++i) {
        if ((x[i] <= lower[i] && g[i] > 0) || (x[i] >= upper[i] && g[i] < 0)) free[i] = 0;
      }
      if ((g.cwiseProduct(free)).cwiseAbs().maxCoeff() < options.gradient_tolerance) {
        s.converged = true;
        break;
      }
      
      Eigen::Matrix<double, P, P> A = H;
      Vec b = -g;
      for (int i = 0; i < P; ++i) {
        if (free[i] == 0) {  // hold it: decouple the row and column
          A.row(i).setZero();
          A.col(i).setZero();
          A(i, i) = 1.0;
          b[i] = 0.0;
        } else {
          A(i, i) += mu * std::max(H(i, i), 1e-12);
        }
      }
      const Vec step = A.llt().solve(b);  // A is positive definite: damped, held rows decoupled
      const Vec x_new = (x + step).cwiseMax(lower).cwiseMin(upper);
      const Vec dx = x_new - x;
      if (dx.norm() < options.step_tolerance * (x.norm() + options.step_tolerance)) {
        s.converged = true;
        break;
      }
      // Most steps are accepted: evaluating the Jacobian with the trial saves a second pass.
      f(x_new.data(), r_new.data(), J_new.data());
      const double cost_new = 0.5 * r_new.squaredNorm();
      const double predicted = -(g.dot(dx) + 0.5 * dx.dot(H * dx));
      const double actual = cost - cost_new;
      if (actual > 0 && predicted > 0) {
        x = x_new;
        const double rho = actual / predicted;
        mu *= std::max(1.0 / 3.0, 1.0 - std::pow(2.0 * rho - 1.0, 3));
        nu = 2.0;
        if (actual < options.function_tolerance * cost) {
          cost = cost_new;
          s.converged = true;
          break;
        }
        r = r_new;
        J = J_new;
        cost = cost_new;
      } else {
        mu *= nu;
        nu *= 2.0;
      }
    }
    s.iterations = std::min(s.iterations, options.max_iterations);
    s.cost = cost;
    return s;
  }

  Options options;
};

}  // namespace clasp
