// ddscara._ddscara: the compiled core of the ddscara Python package.
#include <pybind11/pybind11.h>

namespace py = pybind11;

namespace ddscara::python {
void define_core(py::module_& m);
#ifdef DDSCARA_PY_HAVE_SERVO
void define_servo(py::module_& m);
#endif
#ifdef DDSCARA_PY_HAVE_PLANNER
void define_planner(py::module_& m);
#endif
#ifdef DDSCARA_PY_HAVE_SIM
void define_sim(py::module_& m);
#endif
}  // namespace ddscara::python

PYBIND11_MODULE(_ddscara, m) {
  m.doc() = "Compiled core of ddscara: SCARA model, S-curve, copper loss, servo, planner, simulator.";
  m.attr("__version__") = DDSCARA_VERSION;
  ddscara::python::define_core(m);
#ifdef DDSCARA_PY_HAVE_SERVO
  ddscara::python::define_servo(m);
#endif
#ifdef DDSCARA_PY_HAVE_PLANNER
  ddscara::python::define_planner(m);
#endif
#ifdef DDSCARA_PY_HAVE_SIM
  ddscara::python::define_sim(m);
#endif
}
