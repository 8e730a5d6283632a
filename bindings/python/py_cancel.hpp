#pragma once
// Ctrl-C for long C++ work called from Python: the work runs with the GIL released and polls a
// ddscara::CancelHook that runs Python's signal handlers (PyErr_CheckSignals under the re-acquired
// GIL). When a handler raises (KeyboardInterrupt on SIGINT) the exception stays set, the hook returns
// true, the work throws ddscara::Cancelled, and run_cancellable() re-raises the Python exception.
#include <ddscara/core/cancel.hpp>

#include <pybind11/pybind11.h>

#include <chrono>
#include <memory>
#include <type_traits>

namespace ddscara::python {
namespace py = pybind11;

//! Minimum wall time between two signal checks: bounds the GIL traffic of a busy loop while keeping
//! the reaction to Ctrl-C far below a second.
inline constexpr std::chrono::milliseconds kSignalCheckInterval{20};

//! A hook that checks Python's signals at most every kSignalCheckInterval. Empty when called off the
//! main thread: Python runs signal handlers in the main thread only, so a worker thread has nothing
//! to check (its work is not interruptible by Ctrl-C, as for any Python code). Call with the GIL held.
inline CancelHook python_signal_hook() {
  const auto main_ident = py::module_::import("threading").attr("main_thread")().attr("ident").cast<unsigned long>();
  if (PyThread_get_thread_ident() != main_ident) return {};
  auto last = std::make_shared<std::chrono::steady_clock::time_point>(std::chrono::steady_clock::now());
  return [last]() {
    const auto now = std::chrono::steady_clock::now();
    if (now - *last < kSignalCheckInterval) return false;
    *last = now;
    py::gil_scoped_acquire gil;
    return PyErr_CheckSignals() != 0;  // the handler's exception stays set for run_cancellable()
  };
}

//! Runs work(hook) with the GIL released; a Cancelled raised because a Python signal handler raised
//! becomes that Python exception (KeyboardInterrupt). Call with the GIL held.
template <typename F>
auto run_cancellable(F&& work) -> std::invoke_result_t<F&, const CancelHook&> {
  const CancelHook hook = python_signal_hook();
  try {
    py::gil_scoped_release release;
    return work(hook);
  } catch (const Cancelled&) {
    if (PyErr_Occurred() != nullptr) throw py::error_already_set();
    throw;
  }
}

}  // namespace ddscara::python
