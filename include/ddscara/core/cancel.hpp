#pragma once
//! Not real-time: allocates (the std::function hook; the Cancelled message); for long configuration-time work.
//! Cancellation of long configuration-time work (simulate, frequency_response,
//! closed_loop_stability, tune_filters): the caller passes a hook that the work polls every few
//! thousand ticks / frequency points; when it returns true the work stops by throwing Cancelled,
//! so no half-built result is ever returned. Never used on the real-time path.

#include <functional>
#include <stdexcept>
#include <string>

namespace ddscara {

//! Polled by long work; returns true to ask it to stop. Empty = never cancelled. Called from the
//! thread that runs the work; it must be cheap (it is called every few milliseconds at most).
using CancelHook = std::function<bool()>;

//! Thrown by long work when its CancelHook returned true. what() names the work that stopped.
class Cancelled : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

//! Simulated ticks between two polls of the hook in simulate() (~1 ms of wall time).
constexpr long kCancelPollTicks = 1000;
//! Frequency points between two polls in frequency_response() and the filter tuner.
constexpr long kCancelPollPoints = 64;

//! Throws Cancelled("<where>: cancelled") when `hook` is set and returns true.
inline void poll_cancel(const CancelHook& hook, const char* where) {
  if (hook && hook()) throw Cancelled(std::string(where) + ": cancelled");
}

}  // namespace ddscara
