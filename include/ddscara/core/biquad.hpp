#pragma once
//! Real-time filters; not real-time: allocates (validate_biquad builds std::string messages; configuration time).
//! Bi-Quad filter of Liu et al. 2024, eq. (24), its notch and 2nd-order low-pass special cases,
//! discretized by the bilinear transform with frequency prewarping.
//!
//! Analog prototypes (s in rad/s):
//!   Bi-Quad, eq. (24):  T(s) = (s² + 2 ξz ωz s + ωz²) / (s² + 2 ξp ωp s + ωp²) · (ωp² / ωz²)
//!   Notch:              the Bi-Quad with ωz = ωp = ω0 (ξz = 0 for an infinitely deep notch,
//!                       ξz > 0 for a finite depth ξz/ξp at ω0)
//!   Low-pass:           T(s) = ωp² / (s² + 2 ξp ωp s + ωp²)            (ωz, ξz unused)
//! All three have unit gain at DC.
//!
//! Discretization: s = K (z − 1)/(z + 1) with K = ω0 / tan(ω0 T / 2) (prewarped bilinear
//! transform), so the discrete response at z = exp(j ω0 T) equals the analog one at s = j ω0 exactly.
//! The prewarping frequency ω0 is the notch/peak frequency: ωp for the low-pass, ωz = ωp for the
//! notch, and for a general Bi-Quad ωz when ξz ≤ ξp (a dip, notch-like) and ωp otherwise (a peak).
//!
//! Realization: `Biquad<T>` is the trapezoidal-integrator state-variable filter (TPT SVF,
//! Zavalishin "The Art of VA Filter Design" ch. 4; Simper 2013): two trapezoidal integrators whose
//! states are physical (band-pass and low-pass signals), so its coefficients can change every sample
//! without the transients of the direct forms. `BiquadDf2t<T>` (transposed direct form II) and
//! `BiquadDf1<T>` (direct form I) realize the same H(z) and exist for the structure comparison in
//! tests/servo/filter_bank_test.cpp (measured figures in docs/servo.md).

#include <ddscara/core/types.hpp>

#include <algorithm>
#include <cmath>
#include <complex>
#include <sstream>
#include <string>

namespace ddscara {

//! Which analog prototype a filter slot uses.
enum class FilterType : int {
  LowPass = 0,  ///< ωp² / (s² + 2 ξp ωp s + ωp²)
  Notch = 1,    ///< eq. (24) with ωp forced to ωz
  Biquad = 2,   ///< eq. (24) general
};

constexpr const char* to_string(FilterType t) noexcept {
  switch (t) {
    case FilterType::LowPass: return "LowPass";
    case FilterType::Notch: return "Notch";
    case FilterType::Biquad: return "Biquad";
  }
  return "Unknown";
}

//! Physical parameters of eq. (24).
struct BiquadParams {
  double wz{100.0};  ///< ωz, natural frequency of the zero pair [rad/s]
  double xz{0.0};    ///< ξz, damping of the zero pair [-], >= 0
  double wp{100.0};  ///< ωp, natural frequency of the pole pair [rad/s]
  double xp{0.5};    ///< ξp, damping of the pole pair [-], > 0
};

//! Highest filter frequency accepted, as a fraction of the sample rate: f < 0.45 fs.
constexpr double kMaxFilterFrequencyRatio = 0.45;

//! Analog numerator/denominator H(s) = (n2 s² + n1 s + n0) / (s² + d1 s + d0).
struct AnalogBiquad {
  double n2{0.0}, n1{0.0}, n0{1.0}, d1{1.0}, d0{1.0};
};

//! Discrete H(z) = (b0 + b1 z⁻¹ + b2 z⁻²) / (1 + a1 z⁻¹ + a2 z⁻²).
struct DigitalBiquad {
  double b0{1.0}, b1{0.0}, b2{0.0}, a1{0.0}, a2{0.0};
};

namespace detail {
constexpr double kTwoPi = 6.283185307179586476925286766559;

//! Parameters with the type's constraints applied (notch: ωp = ωz; low-pass: zero pair unused).
inline BiquadParams normalized(FilterType type, BiquadParams p) noexcept {
  if (type == FilterType::Notch) p.wp = p.wz;
  if (type == FilterType::LowPass) {
    p.wz = p.wp;
    p.xz = 0.0;
  }
  return p;
}
}  // namespace detail

//! Checks a filter's parameters at sample rate fs [Hz]. With Throw = true a violation throws
//! ConfigError "<field>.<name> = <value> is invalid: must be <limit> (<why>)"; with Throw = false it
//! returns false and writes the message to *why.
template <bool Throw>
bool validate_biquad(FilterType type, const BiquadParams& p_in, double fs, const std::string& field,
                     std::string* why = nullptr) {
  const auto fail = [&](const char* name, double value, const std::string& limit, const char* reason) {
    std::ostringstream msg;
    msg.precision(12);
    msg << field << "." << name << " = " << value << " is invalid: must be " << limit << " (" << reason << ")";
    if constexpr (Throw) {
      throw ConfigError(msg.str());
    } else {
      if (why != nullptr) *why = msg.str();
    }
    return false;
  };
  if (!(std::isfinite(fs) && fs > 0.0)) return fail("sample_rate", fs, "> 0 Hz and finite", "no sampling");
  const double wmax = kMaxFilterFrequencyRatio * fs * detail::kTwoPi;
  std::ostringstream lim;
  lim.precision(12);
  lim << "> 0 and < 0.45 fs = " << wmax << " rad/s (" << kMaxFilterFrequencyRatio * fs << " Hz)";
  const BiquadParams p = detail::normalized(type, p_in);
  if (type != FilterType::LowPass) {
    if (!(std::isfinite(p_in.wz) && p_in.wz > 0.0 && p_in.wz < wmax))
      return fail("wz", p_in.wz, lim.str(), "zero frequency must be positive and well below Nyquist");
    if (!(std::isfinite(p_in.xz) && p_in.xz >= 0.0))
      return fail("xz", p_in.xz, ">= 0", "a negative zero damping puts the zeros in the right half plane");
  }
  if (type != FilterType::Notch) {
    if (!(std::isfinite(p.wp) && p.wp > 0.0 && p.wp < wmax))
      return fail("wp", p.wp, lim.str(), "pole frequency must be positive and well below Nyquist");
  }
  if (!(std::isfinite(p.xp) && p.xp > 0.0))
    return fail("xp", p.xp, "> 0", "xp <= 0 puts the poles on or right of the imaginary axis: unstable");
  return true;
}

//! Analog coefficients of the prototype (eq. 24 or the low-pass).
inline AnalogBiquad analog_coefficients(FilterType type, const BiquadParams& p_in) noexcept {
  const BiquadParams p = detail::normalized(type, p_in);
  AnalogBiquad a;
  a.d1 = 2.0 * p.xp * p.wp;
  a.d0 = p.wp * p.wp;
  if (type == FilterType::LowPass) {
    a.n2 = 0.0;
    a.n1 = 0.0;
    a.n0 = a.d0;
  } else {
    const double g = (p.wp * p.wp) / (p.wz * p.wz);  // ωp²/ωz², eq. (24)
    a.n2 = g;
    a.n1 = g * 2.0 * p.xz * p.wz;
    a.n0 = g * p.wz * p.wz;
  }
  return a;
}

//! The prewarping frequency ω0 [rad/s] (see the file comment).
inline double prewarp_frequency(FilterType type, const BiquadParams& p_in) noexcept {
  const BiquadParams p = detail::normalized(type, p_in);
  if (type == FilterType::LowPass) return p.wp;
  return p.xz <= p.xp ? p.wz : p.wp;
}

//! Analog response T(jω) of eq. (24) / the low-pass at ω [rad/s].
inline std::complex<double> analog_response(FilterType type, const BiquadParams& p, double omega) noexcept {
  const AnalogBiquad a = analog_coefficients(type, p);
  const std::complex<double> s(0.0, omega);
  return (a.n2 * s * s + a.n1 * s + a.n0) / (s * s + a.d1 * s + a.d0);
}

//! Prewarped bilinear transform of the prototype at sample rate fs [Hz] (coefficients normalized
//! so that a0 = 1).
inline DigitalBiquad discretize(FilterType type, const BiquadParams& p, double fs) noexcept {
  const AnalogBiquad a = analog_coefficients(type, p);
  const double w0 = prewarp_frequency(type, p);
  const double K = w0 / std::tan(w0 / (2.0 * fs));  // s = K (z-1)/(z+1)
  const double K2 = K * K;
  const double e0 = K2 + a.d1 * K + a.d0;
  DigitalBiquad d;
  d.b0 = (a.n2 * K2 + a.n1 * K + a.n0) / e0;
  d.b1 = 2.0 * (a.n0 - a.n2 * K2) / e0;
  d.b2 = (a.n2 * K2 - a.n1 * K + a.n0) / e0;
  d.a1 = 2.0 * (a.d0 - K2) / e0;
  d.a2 = (K2 - a.d1 * K + a.d0) / e0;
  return d;
}

//! H(exp(j ω / fs)) of a discrete biquad at ω [rad/s].
inline std::complex<double> digital_response(const DigitalBiquad& d, double omega, double fs) noexcept {
  const std::complex<double> zi = std::exp(std::complex<double>(0.0, -omega / fs));  // z⁻¹
  return (d.b0 + d.b1 * zi + d.b2 * zi * zi) / (1.0 + d.a1 * zi + d.a2 * zi * zi);
}

namespace detail {

//! Keeps real-time parameter updates inside the validated domain (never throws, never NaN):
//! non-finite values keep the previous parameter, frequencies are clamped into (0, 0.45 fs),
//! ξz into [0, 1e3] and ξp into [1e-6, 1e3].
inline BiquadParams sanitize(FilterType type, const BiquadParams& p, const BiquadParams& prev, double fs) noexcept {
  const double wmax = kMaxFilterFrequencyRatio * fs * kTwoPi * (1.0 - 1e-9);
  const double wmin = 1e-6 * wmax;
  const auto pick = [](double v, double old, double lo, double hi) {
    if (!std::isfinite(v)) v = old;
    return std::clamp(v, lo, hi);
  };
  BiquadParams q;
  q.wz = pick(p.wz, prev.wz, wmin, wmax);
  q.xz = pick(p.xz, prev.xz, 0.0, 1e3);
  q.wp = pick(p.wp, prev.wp, wmin, wmax);
  q.xp = pick(p.xp, prev.xp, 1e-6, 1e3);
  return normalized(type, q);
}

//! Shared parameter handling of the three realizations.
class BiquadBase {
 public:
  BiquadBase(FilterType type, const BiquadParams& p, double fs) : type_(type), fs_(fs) {
    validate_biquad<true>(type, p, fs, "Biquad");
    params_ = normalized(type, p);
  }
  FilterType type() const noexcept { return type_; }
  double sample_rate() const noexcept { return fs_; }         ///< fs [Hz]
  const BiquadParams& params() const noexcept { return params_; }  ///< currently loaded
  //! Discrete coefficients of the currently loaded parameters.
  DigitalBiquad coefficients() const noexcept { return discretize(type_, params_, fs_); }
  //! Discrete response H(exp(j ω T)) with the coefficients currently loaded, ω [rad/s].
  std::complex<double> response(double omega) const noexcept {
    return digital_response(coefficients(), omega, fs_);
  }

 protected:
  //! Stores sanitized parameters; returns them.
  const BiquadParams& store(const BiquadParams& p) noexcept {
    params_ = sanitize(type_, p, params_, fs_);
    return params_;
  }
  FilterType type_{FilterType::Biquad};
  double fs_{1.0};
  BiquadParams params_{};
};

}  // namespace detail

//! Bi-Quad of eq. (24) (or notch / low-pass) realized as a TPT state-variable filter.
//! Real-time: set_params() and step() are noexcept and allocation-free; coefficients may change
//! every sample. T is float or double (state and per-sample arithmetic in T).
template <typename T = double>
class Biquad : public detail::BiquadBase {
 public:
  //! Throws ConfigError if the parameters are invalid at sample rate fs [Hz] (see validate_biquad).
  Biquad(FilterType type, const BiquadParams& p, double fs) : BiquadBase(type, p, fs) { load(); }

  //! Loads new physical parameters (real-time; out-of-range values are clamped, see sanitize()).
  void set_params(const BiquadParams& p) noexcept {
    store(p);
    load();
  }
  //! Filters one sample.
  T step(T v0) noexcept {
    // Simper's trapezoidal SVF: v1 = band-pass, v2 = low-pass state outputs.
    const T v3 = v0 - ic2_;
    const T v1 = a1_ * ic1_ + a2_ * v3;
    const T v2 = ic2_ + a2_ * ic1_ + a3_ * v3;
    ic1_ = T(2) * v1 - ic1_;
    ic2_ = T(2) * v2 - ic2_;
    return m0_ * v0 + m1_ * v1 + m2_ * v2;
  }
  //! Sets the state to the steady state for a constant input x (output = x, DC gain 1).
  void reset(T x = T(0)) noexcept {
    ic1_ = T(0);
    ic2_ = x;
  }

 private:
  void load() noexcept {
    // H(s) = c_hp HP + c_bp BP + c_lp LP with HP = s'²/D, BP = s'/D, LP = 1/D, s' = s/ωp,
    // D = s'² + k s' + 1, k = 2 ξp; the integrator gain g = ωp / K is the prewarped tan(ωp T/2).
    const AnalogBiquad a = analog_coefficients(type_, params_);
    const T wp = T(params_.wp);
    const T w0 = T(prewarp_frequency(type_, params_));
    const T g = wp * std::tan(w0 / T(2.0 * fs_)) / w0;
    const T k = T(2) * T(params_.xp);
    const T c_hp = T(a.n2), c_bp = T(a.n1) / wp, c_lp = T(a.n0) / (wp * wp);
    a1_ = T(1) / (T(1) + g * (g + k));
    a2_ = g * a1_;
    a3_ = g * a2_;
    m0_ = c_hp;               // output = m0 v0 + m1 v1 + m2 v2, high = v0 - k v1 - v2
    m1_ = c_bp - k * c_hp;
    m2_ = c_lp - c_hp;
  }
  T a1_{1}, a2_{0}, a3_{0}, m0_{0}, m1_{0}, m2_{1};
  T ic1_{0}, ic2_{0};
};

//! The same H(z) in transposed direct form II (for comparison; misbehaves under fast modulation).
template <typename T = double>
class BiquadDf2t : public detail::BiquadBase {
 public:
  BiquadDf2t(FilterType type, const BiquadParams& p, double fs) : BiquadBase(type, p, fs) { load(); }
  void set_params(const BiquadParams& p) noexcept {
    store(p);
    load();
  }
  T step(T x) noexcept {
    const T y = b0_ * x + s1_;
    s1_ = b1_ * x - a1_ * y + s2_;
    s2_ = b2_ * x - a2_ * y;
    return y;
  }
  void reset(T x = T(0)) noexcept {  // steady state for constant x (DC gain 1)
    s2_ = b2_ * x - a2_ * x;
    s1_ = b1_ * x - a1_ * x + s2_;
  }

 private:
  void load() noexcept {
    const DigitalBiquad d = coefficients();
    b0_ = T(d.b0), b1_ = T(d.b1), b2_ = T(d.b2), a1_ = T(d.a1), a2_ = T(d.a2);
  }
  T b0_{1}, b1_{0}, b2_{0}, a1_{0}, a2_{0};
  T s1_{0}, s2_{0};
};

//! The same H(z) in direct form I (for comparison).
template <typename T = double>
class BiquadDf1 : public detail::BiquadBase {
 public:
  BiquadDf1(FilterType type, const BiquadParams& p, double fs) : BiquadBase(type, p, fs) { load(); }
  void set_params(const BiquadParams& p) noexcept {
    store(p);
    load();
  }
  T step(T x) noexcept {
    const T y = b0_ * x + b1_ * x1_ + b2_ * x2_ - a1_ * y1_ - a2_ * y2_;
    x2_ = x1_, x1_ = x, y2_ = y1_, y1_ = y;
    return y;
  }
  void reset(T x = T(0)) noexcept { x1_ = x2_ = y1_ = y2_ = x; }

 private:
  void load() noexcept {
    const DigitalBiquad d = coefficients();
    b0_ = T(d.b0), b1_ = T(d.b1), b2_ = T(d.b2), a1_ = T(d.a1), a2_ = T(d.a2);
  }
  T b0_{1}, b1_{0}, b2_{0}, a1_{0}, a2_{0};
  T x1_{0}, x2_{0}, y1_{0}, y2_{0};
};

}  // namespace ddscara
