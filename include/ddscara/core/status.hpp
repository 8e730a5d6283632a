#pragma once
//! Status values returned by real-time functions (which never throw).

namespace ddscara {

//! Result of a real-time call. Negative values are errors; outputs are left unchanged on error.
enum class Status : int {
  Ok = 0,                    ///< Success.
  Saturated = 1,             ///< Success, but an output was clamped to its limit.
  ErrorInvalidInput = -100,  ///< An input is outside its documented domain.
  ErrorNonFinite = -101,     ///< An input is NaN or infinite.
};

//! Short English name of a Status, for logs and Python.
constexpr const char* to_string(Status s) noexcept {
  switch (s) {
    case Status::Ok: return "Ok";
    case Status::Saturated: return "Saturated";
    case Status::ErrorInvalidInput: return "ErrorInvalidInput";
    case Status::ErrorNonFinite: return "ErrorNonFinite";
  }
  return "Unknown";
}

}  // namespace ddscara
