#pragma once
// Pickling of plain configuration and result structs (needed to send them to worker processes:
// ddscara.batch, multiprocessing, Dask). A struct's state is the tuple of its fields in the order
// of one list of member pointers, so __getstate__ and __setstate__ cannot disagree; nested structs
// go into the tuple as Python objects and are pickled by their own py::pickle. The first tuple
// entry is a format version: a state from another layout is refused with a message, never
// misread. Configuration structs take their list from ddscara/io/config_fields.hpp (described_pickle).
#include <ddscara/io/config_fields.hpp>

#include <pybind11/pybind11.h>

#include <cstddef>
#include <string>
#include <tuple>
#include <utility>

namespace ddscara::python {
namespace py = pybind11;

//! Version of every state tuple written here; bump it when a field list changes.
//! 2: ServoConfig gained dff_model and dff_elastic, PlanOptions the limit options, PlanResult max_limit_violation.
//! 3: PlanOptions gained cold_interior_point, ServoConfig state_feedback_enabled.
constexpr int kPickleVersion = 3;

//! (kPickleVersion, obj.*m0, obj.*m1, ...) for a tuple of member pointers.
template <typename T, typename Fields>
py::tuple state_of(const T& obj, const Fields& fields) {
  return std::apply([&](auto... m) { return py::make_tuple(kPickleVersion, obj.*m...); }, fields);
}

//! Checks a state tuple's version and length; `what` names the type in the message.
inline void check_state(const py::tuple& t, std::size_t fields, const char* what) {
  const std::string version = t.size() > 0 ? py::repr(t[0]).cast<std::string>() : std::string("none");
  if (t.size() != fields + 1 || version != std::to_string(kPickleVersion))
    throw py::value_error(std::string("cannot unpickle ") + what + ": state has " + std::to_string(t.size()) +
                          " entries (version " + version + "), expected " + std::to_string(fields + 1) +
                          " (version " + std::to_string(kPickleVersion) +
                          "); it was pickled by another ddscara version");
}

//! Rebuilds a T (default-constructed, then every listed field assigned) from state_of's tuple.
template <typename T, typename Fields>
T from_state(const py::tuple& t, const Fields& fields, const char* what) {
  constexpr std::size_t n = std::tuple_size_v<Fields>;
  check_state(t, n, what);
  T obj{};
  [&]<std::size_t... I>(std::index_sequence<I...>) {
    ((obj.*std::get<I>(fields) = t[I + 1].template cast<std::remove_reference_t<decltype(obj.*std::get<I>(fields))>>()),
     ...);
  }(std::make_index_sequence<n>{});
  return obj;
}

//! py::pickle for a struct described by a tuple of member pointers.
template <typename T, typename Fields>
auto struct_pickle(Fields fields, const char* what) {
  return py::pickle([fields](const T& obj) { return state_of(obj, fields); },
                    [fields, what](const py::tuple& t) { return from_state<T>(t, fields, what); });
}

//! py::pickle for a struct with a field list (ddscara/io/config_fields.hpp: ServoConfig, PlantConfig
//! and the structs inside them): the state is the list's members in its order, so the TOML files
//! and pickling cannot disagree on which fields a configuration has.
template <DescribedStruct T>
auto described_pickle() {
  return struct_pickle<T>(member_pointers<T>(), ConfigFields<T>::name.data());
}

}  // namespace ddscara::python
