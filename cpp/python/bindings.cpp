// clasp_cli._native: the C++ core seen from Python. Arrays in and out are float64 numpy
// arrays in SI units; 4x4 transforms are row-major (numpy's layout).
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <algorithm>
#include <cmath>
#include <sstream>

#include "clasp/chain.hpp"
#include "clasp/dexterity.hpp"
#include "clasp/ik.hpp"
#include "clasp/ik_residuals.hpp"
#include "clasp/kinematics.hpp"
#include "clasp/profile.hpp"
#include "clasp/shoulder.hpp"

namespace py = pybind11;
using namespace clasp;

namespace {

using Array = py::array_t<double, py::array::c_style | py::array::forcecast>;
using RowMat4 = Eigen::Matrix<double, 4, 4, Eigen::RowMajor>;

Vec6 as_q(const Array& a, const char* what = "q") {
  if (a.ndim() != 1 || a.shape(0) != kDof) {
    throw py::value_error(std::string(what) + " must have shape (6,)");
  }
  return Eigen::Map<const Vec6>(a.data());
}

Pose pose_at(const double* m) {
  const Eigen::Map<const RowMat4> T(m);
  if (!T.allFinite() || (T.row(3) - Eigen::RowVector4d(0, 0, 0, 1)).cwiseAbs().maxCoeff() > 1e-9) {
    throw py::value_error("a transform must be finite with last row [0, 0, 0, 1]");
  }
  return Pose{T.topLeftCorner<3, 3>(), T.topRightCorner<3, 1>()};
}

// A (4, 4) array as a transform; any other shape is refused before its buffer is read.
Pose as_pose(const Array& a, const char* what = "T") {
  if (a.ndim() != 2 || a.shape(0) != 4 || a.shape(1) != 4) {
    throw py::value_error(std::string(what) + " must be a (4, 4) transform");
  }
  return pose_at(a.data());
}

void write_pose(const Pose& P, double* out) {
  Eigen::Map<RowMat4> T(out);
  T.setIdentity();
  T.topLeftCorner<3, 3>() = P.R;
  T.topRightCorner<3, 1>() = P.p;
}

Array pose_array(const Pose& P) {
  Array out({4, 4});
  write_pose(P, out.mutable_data());
  return out;
}

std::vector<Vec3> as_directions(const Array& a) {
  if (a.ndim() != 2 || a.shape(1) != 3) throw py::value_error("directions must be (N, 3)");
  std::vector<Vec3> out(a.shape(0));
  for (py::ssize_t i = 0; i < a.shape(0); ++i) {
    out[i] = Eigen::Map<const Vec3>(a.data() + 3 * i);
    const double n = out[i].norm();
    if (!(n > 0) || !std::isfinite(n)) throw py::value_error("directions must be finite and non-zero");
    out[i] /= n;
  }
  return out;
}

std::string repr(const IkResult& r) {
  std::ostringstream s;
  s << "IKResult(success=" << (r.success ? "True" : "False") << ", reason='" << status_reason(r.status)
    << "', position_error_m=" << r.position_error << ", orientation_error_rad=" << r.orientation_error
    << ", cost=" << r.cost << ", iterations=" << r.iterations << ", starts=" << r.starts << ")";
  return s.str();
}

}  // namespace

PYBIND11_MODULE(_native, m) {
  m.doc() = "CLASP native kinematics core (Eigen, Ceres)";

  py::enum_<JointType>(m, "JointType")
      .value("revolute", JointType::Revolute)
      .value("prismatic", JointType::Prismatic);

  py::class_<DHRow>(m, "DHRow")
      .def(py::init<>())
      .def_readwrite("type", &DHRow::type)
      .def_readwrite("theta", &DHRow::theta, "rad: theta offset (revolute) or fixed theta")
      .def_readwrite("d", &DHRow::d, "m: d offset (prismatic) or fixed d")
      .def_readwrite("a", &DHRow::a, "m")
      .def_readwrite("alpha", &DHRow::alpha, "rad")
      .def_readwrite("sign", &DHRow::sign, "+1 or -1: how the joint variable enters")
      .def_readwrite("lower", &DHRow::lower)
      .def_readwrite("upper", &DHRow::upper);

  py::class_<Chain>(m, "Chain")
      .def(py::init<const std::vector<DHRow>&, int, int>(), py::arg("rows"), py::arg("travel_joint"),
           py::arg("straight_wrist_joint"))
      .def_property_readonly("lower", [](const Chain& c) { return Vec6(c.lower()); })
      .def_property_readonly("upper", [](const Chain& c) { return Vec6(c.upper()); })
      .def_property_readonly("has_shoulder_closed_form", &Chain::has_shoulder_closed_form);

  py::enum_<IkMode>(m, "IkMode").value("pose", IkMode::Pose).value("task", IkMode::Task);
  py::enum_<IkStatus>(m, "IkStatus")
      .value("success", IkStatus::Success)
      .value("out_of_reach", IkStatus::OutOfReach)
      .value("joint_limits", IkStatus::JointLimits)
      .value("orientation_unreachable", IkStatus::OrientationUnreachable)
      .value("not_converged", IkStatus::NotConverged);

  py::class_<IkOptions>(m, "IkOptions")
      .def(py::init<>())
      .def_readwrite("mode", &IkOptions::mode)
      .def_readwrite("position_tolerance", &IkOptions::position_tolerance, "m")
      .def_readwrite("orientation_tolerance", &IkOptions::orientation_tolerance, "rad")
      .def_readwrite("scale_position", &IkOptions::scale_position, "m")
      .def_readwrite("scale_orientation", &IkOptions::scale_orientation, "rad")
      .def_readwrite("scale_travel_axis", &IkOptions::scale_travel_axis, "rad")
      .def_readwrite("scale_straight_wrist", &IkOptions::scale_straight_wrist, "rad")
      .def_readwrite("max_iterations", &IkOptions::max_iterations);

  py::class_<IkResult>(m, "IkResult")
      .def_readonly("q", &IkResult::q)
      .def_readonly("success", &IkResult::success)
      .def_readonly("status", &IkResult::status)
      .def_property_readonly("reason", [](const IkResult& r) { return status_reason(r.status); })
      .def_readonly("position_error_m", &IkResult::position_error)
      .def_readonly("orientation_error_rad", &IkResult::orientation_error)
      .def_readonly("cost", &IkResult::cost)
      .def_readonly("iterations", &IkResult::iterations)
      .def_readonly("starts", &IkResult::starts)
      .def("__repr__", &repr);

  py::class_<ProfileFollower>(m, "ProfileFollower",
                              "Joints that head for their setpoints on trapezoids re-planned each tick "
                              "(the controllers' own profiles); rad or m, per s and s^2.")
      .def(py::init([](const Array& q0, const Array& vmax, const Array& amax, const Array& lower, const Array& upper) {
             const Vec6 v = as_q(vmax, "vmax"), a = as_q(amax, "amax");
             if (!(v.array() > 0).all() || !(a.array() > 0).all() || !v.allFinite() || !a.allFinite()) {
               throw py::value_error("speed and acceleration limits must be positive and finite");
             }
             return ProfileFollower(as_q(q0, "q0"), v, a, as_q(lower, "lower"), as_q(upper, "upper"));
           }),
           py::arg("q0"), py::arg("vmax"), py::arg("amax"), py::arg("lower"), py::arg("upper"))
      .def("set_target", [](ProfileFollower& f, const Array& q) { return f.set_target(as_q(q, "setpoint")); },
           py::arg("setpoint"), "The setpoint clipped to the limits, as set.")
      .def("hold", &ProfileFollower::hold, "Stop as fast as the acceleration allows.")
      .def("tick", &ProfileFollower::tick, py::arg("dt"))
      .def_property_readonly("moving", &ProfileFollower::moving)
      .def_property_readonly("q", [](const ProfileFollower& f) { return f.q; })
      .def_property_readonly("v", [](const ProfileFollower& f) { return f.v; })
      .def_property_readonly("target", [](const ProfileFollower& f) { return f.target; })
      .def_property_readonly("vmax", [](const ProfileFollower& f) { return f.vmax; })
      .def_property_readonly("amax", [](const ProfileFollower& f) { return f.amax; });

  m.def(
      "follow_setpoints",
      [](ProfileFollower& f, const Array& setpoints, double dt, int settle_ticks) {
        if (setpoints.ndim() != 2 || setpoints.shape(1) != kDof) throw py::value_error("setpoints must be (N, 6)");
        if (!(dt > 0) || !std::isfinite(dt)) throw py::value_error("dt must be positive");
        using Rows = Eigen::Matrix<double, Eigen::Dynamic, kDof, Eigen::RowMajor>;
        const Eigen::Map<const Rows> rows(setpoints.data(), setpoints.shape(0), kDof);
        if (!rows.allFinite()) throw py::value_error("setpoints must be finite");
        return follow_setpoints(f, rows, dt, std::max(settle_ticks, 0));
      },
      py::arg("follower"), py::arg("setpoints"), py::arg("dt"), py::arg("settle_ticks"),
      "One setpoint a tick, then up to settle_ticks towards the last while moving: the positions "
      "after every tick, the start first, (M, 6).");

  m.def("fk", [](const Chain& c, const Array& q) { return pose_array(fk(c, as_q(q))); },
        py::arg("chain"), py::arg("q"), "Base-to-tool transform, (4, 4).");

  m.def("frames",
        [](const Chain& c, const Array& q) {
          Frames F;
          forward(c, as_q(q), F);
          Array out({kDof + 1, 4, 4});
          for (int i = 0; i <= kDof; ++i) write_pose(F.frame[i], out.mutable_data() + 16 * i);
          return out;
        },
        py::arg("chain"), py::arg("q"), "Base-to-frame transforms, (7, 4, 4): base, then after each row.");

  m.def("frame_origins",
        [](const Chain& c, const Array& Q) {
          if (Q.ndim() != 2 || Q.shape(1) != kDof) throw py::value_error("Q must be (N, 6)");
          const py::ssize_t n = Q.shape(0);
          Array out({n, static_cast<py::ssize_t>(kDof + 1), static_cast<py::ssize_t>(3)});
          Frames F;
          for (py::ssize_t k = 0; k < n; ++k) {
            const Vec6 q = Eigen::Map<const Vec6>(Q.data() + kDof * k);
            if (!q.allFinite()) throw py::value_error("Q must be finite");
            forward(c, q, F);
            for (int i = 0; i <= kDof; ++i) {
              Eigen::Map<Vec3>(out.mutable_data() + 3 * ((kDof + 1) * k + i)) = F.frame[i].p;
            }
          }
          return out;
        },
        py::arg("chain"), py::arg("Q"),
        "The origins of the base and of the frame after each row, for N configurations: (N, 7, 3).");

  m.def("jacobian",
        [](const Chain& c, const Array& q) {
          Frames F;
          forward(c, as_q(q), F);
          return Eigen::Matrix<double, 6, kDof>(jacobian(c, F));
        },
        py::arg("chain"), py::arg("q"), "Geometric Jacobian (6, 6) in the base frame: rows v (m), w (rad).");

  m.def("travel_axis",
        [](const Chain& c, const Array& q) {
          Frames F;
          forward(c, as_q(q), F);
          return Vec3(travel_axis(c, F));
        },
        py::arg("chain"), py::arg("q"), "u(q): unit direction of dp/d(travel joint), (3,).");

  m.def("solve_shoulder",
        [](const Chain& c, const Array& p, const Array& q_wrist) {
          if (!c.has_shoulder_closed_form()) throw py::value_error("this chain has no closed-form shoulder");
          if (p.size() != 3 || q_wrist.size() != 3) throw py::value_error("p and q_wrist must have 3 entries");
          const ShoulderSolutions s = solve_shoulder(c, Eigen::Map<const Vec3>(p.data()),
                                                     Eigen::Map<const Vec3>(q_wrist.data()));
          Array out({s.count(), 3});
          for (int k = 0, row = 0; k < 4; ++k) {
            if (s.valid[k]) Eigen::Map<Vec3>(out.mutable_data() + 3 * row++) = s.q[k];
          }
          return out;
        },
        py::arg("chain"), py::arg("p"), py::arg("q_wrist"),
        "All (q1, q2, q3) putting the TCP at p for wrist joints q4..q6, (k, 3), limits not applied.");

  m.def("ik",
        [](const Chain& c, const Array& T, py::object q0, const IkOptions& o) {
          const Pose target = as_pose(T);
          Vec6 start;
          const bool warm = !q0.is_none();
          if (warm) start = as_q(q0.cast<Array>(), "q0");
          py::gil_scoped_release release;
          return solve_ik(c, target, warm ? &start : nullptr, o);
        },
        py::arg("chain"), py::arg("T"), py::arg("q0") = py::none(), py::arg_v("options", IkOptions(), "IkOptions()"));

  m.def("ik_batch",
        [](const Chain& c, const Array& Ts, py::object q0, const IkOptions& o, int threads) {
          if (Ts.ndim() != 3 || Ts.shape(1) != 4 || Ts.shape(2) != 4) throw py::value_error("T must be (N, 4, 4)");
          const py::ssize_t n = Ts.shape(0);
          std::vector<Pose> targets;
          targets.reserve(n);
          for (py::ssize_t i = 0; i < n; ++i) targets.push_back(pose_at(Ts.data() + 16 * i));
          std::vector<Vec6> starts;
          bool per_target = false;
          if (!q0.is_none()) {
            const Array a = q0.cast<Array>();
            if (a.ndim() == 1) {
              starts.push_back(as_q(a, "q0"));
            } else if (a.ndim() == 2 && a.shape(0) == n && a.shape(1) == kDof) {
              per_target = true;
              for (py::ssize_t i = 0; i < n; ++i) starts.push_back(Eigen::Map<const Vec6>(a.data() + kDof * i));
            } else {
              throw py::value_error("q0 must be (6,) or (N, 6)");
            }
            for (const Vec6& s : starts) {
              if (!s.allFinite()) throw py::value_error("q0 holds NaN or inf");
            }
          }
          std::vector<IkResult> results;
          {
            py::gil_scoped_release release;
            results = solve_ik_batch(c, targets, starts.empty() ? nullptr : starts.data(), per_target, o, threads);
          }
          Array Q({n, static_cast<py::ssize_t>(kDof)});
          py::array_t<bool> ok(n);
          Array pos_err(n), ori_err(n);
          for (py::ssize_t i = 0; i < n; ++i) {
            Eigen::Map<Vec6>(Q.mutable_data() + kDof * i) = results[i].q;
            ok.mutable_data()[i] = results[i].success;
            pos_err.mutable_data()[i] = results[i].position_error;
            ori_err.mutable_data()[i] = results[i].orientation_error;
          }
          return py::make_tuple(Q, ok, pos_err, ori_err);
        },
        py::arg("chain"), py::arg("T"), py::arg("q0") = py::none(), py::arg_v("options", IkOptions(), "IkOptions()"),
        py::arg("threads") = 0,
        "Solve many targets with the GIL released: (Q (N, 6), success (N,), position_error_m, orientation_error_rad).");

  m.def("task_starts",
        [](const Chain& c, const Array& T, py::object q0) {
          Vec6 start;
          const bool warm = !q0.is_none();
          if (warm) start = as_q(q0.cast<Array>(), "q0");
          const std::vector<Vec6> s = task_starts(c, as_pose(T), warm ? &start : nullptr);
          Array out({static_cast<py::ssize_t>(s.size()), static_cast<py::ssize_t>(kDof)});
          for (std::size_t k = 0; k < s.size(); ++k) Eigen::Map<Vec6>(out.mutable_data() + kDof * k) = s[k];
          return out;
        },
        py::arg("chain"), py::arg("T"), py::arg("q0") = py::none(),
        "The starts task mode solves from, (k, 6): closed-form shoulder, fixed seeds, warm start.");

  py::class_<DexterityOptions>(m, "DexterityOptions")
      .def(py::init<>())
      .def_readwrite("wrist_step", &DexterityOptions::wrist_step, "rad: grid spacing of q4 and q5 (at most)")
      .def_readwrite("threads", &DexterityOptions::threads, "0: all hardware threads");

  m.def("fibonacci_hemisphere",
        [](int n) {
          const std::vector<Vec3> d = fibonacci_hemisphere(n);
          Array out({static_cast<py::ssize_t>(n), static_cast<py::ssize_t>(3)});
          for (int i = 0; i < n; ++i) Eigen::Map<Vec3>(out.mutable_data() + 3 * i) = d[i];
          return out;
        },
        py::arg("n"), "n uniform unit vectors over the upper hemisphere (Fibonacci lattice), (n, 3).");

  m.def("dexterity_cells",
        [](const Chain& c, const Array& rz, const Array& dirs, const DexterityOptions& o) {
          if (rz.ndim() != 2 || rz.shape(1) != 2) throw py::value_error("positions must be (K, 2): R, Z in m");
          std::vector<Eigen::Vector2d> pos(rz.shape(0));
          for (py::ssize_t i = 0; i < rz.shape(0); ++i) pos[i] = Eigen::Map<const Eigen::Vector2d>(rz.data() + 2 * i);
          const std::vector<Vec3> d = as_directions(dirs);
          std::vector<CellResult> res;
          {
            py::gil_scoped_release release;
            res = dexterity_cells(c, pos, d, o);
          }
          py::array_t<bool> reachable(res.size());
          Array rho(res.size());
          for (std::size_t i = 0; i < res.size(); ++i) {
            reachable.mutable_data()[i] = res[i].reachable;
            rho.mutable_data()[i] = res[i].rho;
          }
          return py::make_tuple(reachable, rho);
        },
        py::arg("chain"), py::arg("positions"), py::arg("directions"), py::arg_v("options", DexterityOptions(), "DexterityOptions()"),
        "(reachable (K,), rho (K,)) at cross-section positions (R, Z), GIL released, threaded over positions.");

  m.def("achievable_directions",
        [](const Chain& c, double R, double Z, const Array& dirs, const DexterityOptions& o) {
          const std::vector<Vec3> d = as_directions(dirs);
          std::vector<std::uint8_t> mask;
          {
            py::gil_scoped_release release;
            mask = achievable_directions(c, Eigen::Vector2d(R, Z), d, o);
          }
          py::array_t<bool> out(mask.size());
          std::copy(mask.begin(), mask.end(), out.mutable_data());
          return out;
        },
        py::arg("chain"), py::arg("R"), py::arg("Z"), py::arg("directions"), py::arg_v("options", DexterityOptions(), "DexterityOptions()"),
        "Which cluster-axis directions some configuration reaching (R, 0, Z) aligns y_T with, (N,) bool.");

  m.def("reach_range",
        [](const Chain& c, const DexterityOptions& o) {
          const ReachRange r = reach_range(c, o);
          return py::dict(py::arg("neutral_min_m") = r.neutral_min, py::arg("neutral_max_m") = r.neutral_max,
                          py::arg("min_m") = r.min, py::arg("max_m") = r.max);
        },
        py::arg("chain"), py::arg_v("options", DexterityOptions(), "DexterityOptions()"),
        "TCP distance from the elevation pivot: neutral wrist, and over all wrist postures.");

  m.def("task_residual",
        [](const Chain& c, const Array& T, const Array& q, const IkOptions& o) {
          Array r(10), J({10, kDof});
          task_residual(c, as_pose(T), as_q(q), o, r.mutable_data(), J.mutable_data());
          return py::make_tuple(r, J);
        },
        py::arg("chain"), py::arg("T"), py::arg("q"), py::arg_v("options", IkOptions(), "IkOptions()"),
        "SPEC 2.1's residual r(q) (10,) and its analytic Jacobian (10, 6).");

  m.def("pose_residual_bounded",
        [](const Chain& c, const Array& T, const Array& x, const IkOptions& o) {
          const PoseResidual residual{c, as_pose(T), 1.0 / o.position_tolerance, 1.0 / o.orientation_tolerance};
          const BoundedJoints bounds(c);
          const SinBounded<PoseResidual> bounded{residual, bounds};
          Array r(6), J({6, kDof});
          Eigen::Matrix<double, 6, kDof> J_col;
          bounded(as_q(x, "x").data(), r.mutable_data(), J_col.data());
          Eigen::Map<Eigen::Matrix<double, 6, kDof, Eigen::RowMajor>>(J.mutable_data()) = J_col;
          return py::make_tuple(r, J);
        },
        py::arg("chain"), py::arg("T"), py::arg("x"), py::arg_v("options", IkOptions(), "IkOptions()"),
        "Pose mode's residual (6,) over the sin-bounded parameters x (q = centre + half * sin(x)), as its "
        "solver sees it, and the analytic Jacobian dr/dx (6, 6).");

  m.def("task_objective",
        [](const Chain& c, const Array& T, const Array& q, const IkOptions& o) {
          return task_objective(c, as_pose(T), as_q(q), o);
        },
        py::arg("chain"), py::arg("T"), py::arg("q"), py::arg_v("options", IkOptions(), "IkOptions()"),
        "SPEC 2.1's objective ||r(q)||^2 at q for target T.");
}
