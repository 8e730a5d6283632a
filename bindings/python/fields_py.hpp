#pragma once
// Python attributes from the field lists of ddscara/io/config_fields.hpp: bind_missing_fields<T>(cls)
// (module, after the class is bound) adds a read/write attribute (docstring: the field's file comment) for every listed field the class
// does not bind by hand yet. The hand-written bindings keep their Python-specific docstrings and the
// live-reference properties (axes, joints, slots); a field added to a struct and to its list is then
// a Python attribute, a TOML key and part of the pickle state without touching the bindings.
#include <ddscara/io/config_fields.hpp>

#include <pybind11/pybind11.h>

#include <string>

namespace ddscara::python {
namespace py = pybind11;

//! For the class of T bound in `m` under ConfigFields<T>::name (call after its py::class_ chain).
template <DescribedStruct T>
void bind_missing_fields(py::module_& m) {
  auto cls = py::reinterpret_borrow<py::class_<T>>(m.attr(std::string(ConfigFields<T>::name).c_str()));
  for_each_field<T>([&](const auto& f) {
    const std::string key(f.key);
    if (py::hasattr(cls, key.c_str())) return;
    cls.def_readwrite(key.c_str(), f.member, std::string(f.comment).c_str());
  });
}

}  // namespace ddscara::python
