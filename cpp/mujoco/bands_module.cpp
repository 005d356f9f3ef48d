// clasp_cli._bands: the gripper bench's band physics over MuJoCo's C API, for the bench model
// that sim/gripper_physics.py builds (see band_traction.hpp). It is its own module because it
// links MuJoCo's library from the mujoco package, which the kinematics core does not need.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cstdint>
#include <string>

#include "band_traction.hpp"

namespace py = pybind11;
using namespace clasp;

namespace {

using IntArray = py::array_t<int, py::array::c_style | py::array::forcecast>;
using Array = py::array_t<double, py::array::c_style | py::array::forcecast>;

template <typename T>
T* address_of(const py::object& mujoco_struct) {
  return reinterpret_cast<T*>(mujoco_struct.attr("_address").cast<std::uintptr_t>());
}

// The bench's model and data stay alive as long as the bands that step them.
struct Bands {
  py::object model, data;
  BandTraction traction;
};

py::array_t<bool> bools(const std::vector<unsigned char>& v) {
  py::array_t<bool> out(static_cast<py::ssize_t>(v.size()));
  for (size_t i = 0; i < v.size(); ++i) out.mutable_data()[i] = v[i] != 0;
  return out;
}

Bands make_bands(py::object model, py::object data, std::array<int, 2> band_geom, int sphere_geom,
                 const IntArray& geom, const IntArray& body, const IntArray& weld, const Array& detach_force_n,
                 const Array& roll_off_s, std::array<double, 3> closing_axis, std::array<double, 3> down_band,
                 double mu, double saturation_n) {
  auto* m = address_of<mjModel>(model);
  const py::ssize_t n = geom.size();
  if (body.size() != n || weld.size() != n || detach_force_n.size() != n || roll_off_s.size() != n) {
    throw py::value_error("every berry needs its geom, body, weld, detachment force and roll-off");
  }
  std::vector<BandBerry> berries;
  for (py::ssize_t k = 0; k < n; ++k) {
    const BandBerry b{geom.at(k), body.at(k), weld.at(k), detach_force_n.at(k), roll_off_s.at(k)};
    if (b.geom < 0 || b.geom >= m->ngeom || b.body < 0 || b.body >= m->nbody || b.weld < 0 || b.weld >= m->neq) {
      throw py::value_error("a berry's geom, body or weld is not in the bench model");
    }
    berries.push_back(b);
  }
  const auto in_model = [m](int g) { return g >= 0 && g < m->ngeom; };
  if (!in_model(band_geom[0]) || !in_model(band_geom[1]) || (sphere_geom != -1 && !in_model(sphere_geom))) {
    throw py::value_error("a band or the sphere is not a geom of the bench model");
  }
  BandTraction bands(m, address_of<mjData>(data), band_geom, sphere_geom, std::move(berries), closing_axis,
                     down_band, Traction{mu, saturation_n});
  return Bands{std::move(model), std::move(data), std::move(bands)};
}

}  // namespace

PYBIND11_MODULE(_bands, mod) {
  mod.doc() = "The gripper bench's band physics over MuJoCo's C API";
  if (mj_version() != mjVERSION_HEADER) {
    throw py::import_error("clasp_cli._bands was built against MuJoCo " + std::to_string(mjVERSION_HEADER) +
                           " but MuJoCo " + mj_versionString() + " is loaded: reinstall clasp (make setup)");
  }

  py::class_<Bands>(mod, "Bands")
      .def(py::init(&make_bands), py::arg("model"), py::arg("data"), py::arg("band_geom"), py::arg("sphere_geom"),
           py::arg("geom"), py::arg("body"), py::arg("weld"), py::arg("detach_force_n"), py::arg("roll_off_s"),
           py::arg("closing_axis"), py::arg("down_band"), py::arg("mu"), py::arg("saturation_n"),
           "The bands of a bench model: its two band geoms, the sphere's geom (-1: none) and per berry its "
           "geom, body, weld, detachment force and roll-off; the closing axis and the way to the net in the "
           "bench's world; the traction law min(mu N, saturation_n).")
      .def(
          "step",
          [](Bands& b, int n, double advance_s) {
            if (n < 0) throw py::value_error("the number of steps must be >= 0");
            Array time(n), pull(n);
            b.traction.step(n, advance_s, time.mutable_data(), pull.mutable_data());
            return py::make_tuple(time, pull);
          },
          py::arg("n"), py::arg("advance_s"),
          "n physics steps, the bands rolling each berry they pull hard enough by advance_s (0: the bands "
          "stand): the time after each step and the bands' pull on the sphere then, (n,) each.")
      .def_property_readonly("attached", [](const Bands& b) { return bools(b.traction.attached); },
                             "Which berries still hang on their pedicels, in the order given.");
}
