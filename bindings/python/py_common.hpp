#pragma once
// Helpers shared by the binding sources: (2,) / (n, 2) array handling.
#include <ddscara/core/scara_model.hpp>
#include <ddscara/core/types.hpp>

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <stdexcept>
#include <string>

namespace ddscara::python {
namespace py = pybind11;
using Array = py::array_t<double, py::array::c_style | py::array::forcecast>;

//! The Python-side `ddscara.Robot`: parameters plus the validated model built from them. Every
//! binding source that takes a robot takes `const Robot&`.
class Robot {
 public:
  explicit Robot(const RobotParams& p) : model_(p) {}
  const ScaraModel& model() const { return model_; }
  const RobotParams& params() const { return model_.params(); }

 private:
  ScaraModel model_;
};

//! Number of rows of a state argument: (2,) -> 1 (single), (n, 2) -> n. Throws ValueError.
inline py::ssize_t state_rows(const Array& a, const char* name, bool* single) {
  if (a.ndim() == 1 && a.shape(0) == 2) {
    *single = true;
    return 1;
  }
  if (a.ndim() == 2 && a.shape(1) == 2) {
    *single = false;
    return a.shape(0);
  }
  std::string shape = "(";
  for (py::ssize_t i = 0; i < a.ndim(); ++i) shape += (i ? ", " : "") + std::to_string(a.shape(i));
  shape += a.ndim() == 1 ? ",)" : ")";
  throw py::value_error(std::string(name) + " has shape " + shape + ": expected (2,) or (n, 2)");
}

inline JointVec<> row(const Array& a, py::ssize_t i) {
  const double* p = a.data() + 2 * i;
  return JointVec<>(p[0], p[1]);
}

//! Applies f(row_i of each input) -> JointVec over n rows; returns (2,) or (n, 2).
template <typename F>
Array map_states(F&& f, std::initializer_list<std::pair<const char*, const Array*>> inputs) {
  bool single = true;
  py::ssize_t n = -1;
  bool first = true;
  for (const auto& [name, arr] : inputs) {
    bool s = false;
    const py::ssize_t k = state_rows(*arr, name, &s);
    if (first) {
      n = k;
      single = s;
      first = false;
    } else if (k != n || s != single) {
      throw py::value_error(std::string(name) + " has " + std::to_string(k) + " rows; the first argument has " +
                            std::to_string(n));
    }
  }
  Array out = single ? Array({py::ssize_t{2}}) : Array({n, py::ssize_t{2}});
  double* o = out.mutable_data();
  for (py::ssize_t i = 0; i < n; ++i) {
    const JointVec<> r = f(i);
    o[2 * i] = r(0);
    o[2 * i + 1] = r(1);
  }
  return out;
}

}  // namespace ddscara::python
