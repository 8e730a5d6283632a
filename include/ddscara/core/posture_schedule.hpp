#pragma once
//! Real-time evaluate(); not real-time: allocates (fit_polynomial's Eigen::MatrixXd fit, validate()'s messages).
//! Posture schedule of a filter's physical parameters (ωz, ξz, ωp, ξp) over the elbow angle θ2,
//! as the seed fits them from measured resonances (Liu et al. 2024, Section V-B).
//!
//! Two forms:
//!  - a table of knots (θ2, ωz, ξz, ωp, ξp) interpolated per parameter by monotone piecewise-cubic
//!    Hermite interpolation (PCHIP, Fritsch & Carlson, SIAM J. Numer. Anal. 17 (1980) 238-246, with
//!    the Fritsch-Butland harmonic-mean slopes): C¹, exact at the knots, monotone on every interval
//!    where the data is monotone and never outside the range of the two neighbouring knots, so an
//!    interpolated parameter is valid whenever the knots are;
//!  - a polynomial in θ2 per parameter (a fit to measurements), checked at configuration on a dense
//!    grid of its θ2 range.
//! Outside the θ2 range the end values are held. Physical parameters are interpolated, never raw
//! filter coefficients.

#include <ddscara/core/biquad.hpp>

#include <Eigen/Dense>

#include <array>
#include <cmath>
#include <span>
#include <string>

namespace ddscara {

//! Compile-time maximum number of knots of a table schedule.
constexpr int kMaxScheduleKnots = 16;
//! Compile-time maximum degree of a polynomial schedule.
constexpr int kMaxScheduleDegree = 6;

//! One measured point: the filter parameters at elbow angle θ2.
struct ScheduleKnot {
  double theta2{0.0};  ///< θ2 [rad]
  BiquadParams params{};
};

enum class ScheduleMode : int {
  Constant = 0,    ///< one parameter set for every posture
  Pchip = 1,       ///< monotone cubic interpolation of a knot table
  Polynomial = 2,  ///< polynomial in θ2 per parameter
};

class PostureSchedule {
 public:
  //! Constant schedule with default parameters.
  PostureSchedule() = default;

  //! The same parameters at every posture.
  static PostureSchedule constant(const BiquadParams& p) {
    PostureSchedule s;
    s.mode_ = ScheduleMode::Constant;
    s.n_ = 1;
    s.knots_[0] = ScheduleKnot{0.0, p};
    return s;
  }

  //! PCHIP through the knots. Throws ConfigError unless 1 <= n <= kMaxScheduleKnots, every θ2 is
  //! finite and strictly increasing. (Parameter validity is checked by validate().)
  static PostureSchedule pchip(std::span<const ScheduleKnot> knots) {
    const int n = static_cast<int>(knots.size());
    if (n < 1 || n > kMaxScheduleKnots)
      throw ConfigError("PostureSchedule.knots: count = " + std::to_string(n) + " is invalid: must be in [1, " +
                        std::to_string(kMaxScheduleKnots) + "]");
    PostureSchedule s;
    s.mode_ = n == 1 ? ScheduleMode::Constant : ScheduleMode::Pchip;
    s.n_ = n;
    for (int i = 0; i < n; ++i) {
      const ScheduleKnot& k = knots[static_cast<std::size_t>(i)];
      if (!std::isfinite(k.theta2) || (i > 0 && !(k.theta2 > knots[static_cast<std::size_t>(i - 1)].theta2)))
        throw ConfigError("PostureSchedule.knots[" + std::to_string(i) + "].theta2 = " + std::to_string(k.theta2) +
                          " is invalid: must be finite and > the previous knot's theta2 (strictly increasing)");
      s.knots_[static_cast<std::size_t>(i)] = k;
    }
    s.compute_slopes();
    return s;
  }

  //! Polynomial p_j(θ2) = Σ_k c[j][k] θ2^k for j = (ωz, ξz, ωp, ξp), used on [theta_min, theta_max]
  //! (held outside). Throws ConfigError on a bad range or non-finite coefficients.
  static PostureSchedule polynomial(const std::array<std::array<double, kMaxScheduleDegree + 1>, 4>& coeffs,
                                    double theta_min, double theta_max) {
    if (!(std::isfinite(theta_min) && std::isfinite(theta_max) && theta_max > theta_min))
      throw ConfigError("PostureSchedule.polynomial: theta_max = " + std::to_string(theta_max) +
                        " is invalid: must be finite and > theta_min = " + std::to_string(theta_min));
    for (const auto& row : coeffs)
      for (double c : row)
        if (!std::isfinite(c))
          throw ConfigError("PostureSchedule.polynomial: coefficient = " + std::to_string(c) +
                            " is invalid: must be finite");
    PostureSchedule s;
    s.mode_ = ScheduleMode::Polynomial;
    s.poly_ = coeffs;
    s.theta_min_ = theta_min;
    s.theta_max_ = theta_max;
    return s;
  }

  //! Least-squares polynomial of degree `degree` per parameter through measured points (as the seed
  //! fits its filter parameters to θ2, Section V-B), used on [first θ2, last θ2]. Configuration
  //! code (allocates). Throws ConfigError unless 0 <= degree <= kMaxScheduleDegree, there are more
  //! than `degree` points and θ2 is finite and strictly increasing. The fit is solved by a
  //! column-pivoting QR of the Vandermonde matrix in the centred, scaled variable, then expanded
  //! back to powers of θ2.
  static PostureSchedule fit_polynomial(std::span<const ScheduleKnot> points, int degree) {
    const int n = static_cast<int>(points.size());
    if (degree < 0 || degree > kMaxScheduleDegree)
      throw ConfigError("PostureSchedule.fit_polynomial: degree = " + std::to_string(degree) +
                        " is invalid: must be in [0, " + std::to_string(kMaxScheduleDegree) + "]");
    if (n <= degree)
      throw ConfigError("PostureSchedule.fit_polynomial: points = " + std::to_string(n) +
                        " is invalid: must be > degree (" + std::to_string(degree) + ")");
    for (int i = 0; i < n; ++i) {
      const double t = points[static_cast<std::size_t>(i)].theta2;
      if (!std::isfinite(t) || (i > 0 && !(t > points[static_cast<std::size_t>(i - 1)].theta2)))
        throw ConfigError("PostureSchedule.fit_polynomial: points[" + std::to_string(i) + "].theta2 = " +
                          std::to_string(t) + " is invalid: must be finite and strictly increasing");
    }
    const double lo = points.front().theta2, hi = points.back().theta2;
    const double c = 0.5 * (lo + hi), h = n > 1 ? 0.5 * (hi - lo) : 1.0;
    Eigen::MatrixXd V(n, degree + 1), Y(n, 4);
    for (int i = 0; i < n; ++i) {
      const ScheduleKnot& k = points[static_cast<std::size_t>(i)];
      const double u = (k.theta2 - c) / h;
      double p = 1.0;
      for (int j = 0; j <= degree; ++j, p *= u) V(i, j) = p;
      Y(i, 0) = k.params.wz, Y(i, 1) = k.params.xz, Y(i, 2) = k.params.wp, Y(i, 3) = k.params.xp;
    }
    const Eigen::MatrixXd A = V.colPivHouseholderQr().solve(Y);  // coefficients in u = (θ2 − c)/h
    // Expand Σ_j a_j ((θ2 − c)/h)^j into powers of θ2 (binomial theorem).
    std::array<std::array<double, kMaxScheduleDegree + 1>, 4> coeffs{};
    for (int j = 0; j <= degree; ++j) {
      double binom = 1.0;  // C(j, m)
      for (int m = 0; m <= j; ++m) {
        const double term = binom * std::pow(-c, j - m) / std::pow(h, j);
        for (int q = 0; q < 4; ++q) coeffs[static_cast<std::size_t>(q)][static_cast<std::size_t>(m)] += A(j, q) * term;
        binom = binom * (j - m) / (m + 1);
      }
    }
    return polynomial(coeffs, lo, n > 1 ? hi : lo + 1e-9);
  }

  ScheduleMode mode() const noexcept { return mode_; }
  int knot_count() const noexcept { return mode_ == ScheduleMode::Polynomial ? 0 : n_; }
  std::span<const ScheduleKnot> knots() const noexcept {
    return {knots_.data(), static_cast<std::size_t>(knot_count())};
  }
  const std::array<std::array<double, kMaxScheduleDegree + 1>, 4>& polynomial_coefficients() const noexcept {
    return poly_;
  }
  //! θ2 range over which the schedule varies [rad].
  double theta_min() const noexcept { return mode_ == ScheduleMode::Polynomial ? theta_min_ : knots_[0].theta2; }
  double theta_max() const noexcept {
    return mode_ == ScheduleMode::Polynomial ? theta_max_ : knots_[static_cast<std::size_t>(n_ - 1)].theta2;
  }

  //! Parameters at elbow angle θ2 [rad] (real-time; θ2 clamped to the schedule's range; a
  //! non-finite θ2 gives the first knot / the polynomial at theta_min).
  BiquadParams evaluate(double theta2) const noexcept {
    if (mode_ == ScheduleMode::Constant) return knots_[0].params;
    double t = std::isfinite(theta2) ? theta2 : theta_min();
    t = std::clamp(t, theta_min(), theta_max());
    if (mode_ == ScheduleMode::Polynomial) {
      std::array<double, 4> v{};
      for (int j = 0; j < 4; ++j) {
        double acc = 0.0;
        for (int k = kMaxScheduleDegree; k >= 0; --k) acc = acc * t + poly_[static_cast<std::size_t>(j)][static_cast<std::size_t>(k)];
        v[static_cast<std::size_t>(j)] = acc;
      }
      return BiquadParams{v[0], v[1], v[2], v[3]};
    }
    // Interval [i, i+1] containing t (n_ <= 16: linear scan is cheapest and branch-predictable).
    int i = 0;
    while (i < n_ - 2 && t > knots_[static_cast<std::size_t>(i + 1)].theta2) ++i;
    const ScheduleKnot& k0 = knots_[static_cast<std::size_t>(i)];
    const ScheduleKnot& k1 = knots_[static_cast<std::size_t>(i + 1)];
    const double h = k1.theta2 - k0.theta2;
    const double s = (t - k0.theta2) / h;
    // Cubic Hermite basis.
    const double h00 = (1 + 2 * s) * (1 - s) * (1 - s), h10 = s * (1 - s) * (1 - s);
    const double h01 = s * s * (3 - 2 * s), h11 = s * s * (s - 1);
    std::array<double, 4> v{};
    const auto y0 = as_array(k0.params), y1 = as_array(k1.params);
    for (std::size_t j = 0; j < 4; ++j) {
      v[j] = h00 * y0[j] + h * h10 * slope_[static_cast<std::size_t>(i)][j] + h01 * y1[j] +
             h * h11 * slope_[static_cast<std::size_t>(i + 1)][j];
    }
    return BiquadParams{v[0], v[1], v[2], v[3]};
  }

  //! Checks that every posture gives valid parameters for filter type `type` at fs [Hz]: every
  //! knot (PCHIP stays within neighbouring knots), or a 256-point grid of the polynomial's range.
  template <bool Throw>
  bool validate(FilterType type, double fs, const std::string& field, std::string* why = nullptr) const {
    if (mode_ == ScheduleMode::Polynomial) {
      for (int k = 0; k <= 256; ++k) {
        const double t = theta_min_ + (theta_max_ - theta_min_) * k / 256.0;
        if (!validate_biquad<Throw>(type, evaluate(t), fs, field + "(theta2=" + std::to_string(t) + ")", why))
          return false;
      }
      return true;
    }
    for (int i = 0; i < n_; ++i)
      if (!validate_biquad<Throw>(type, knots_[static_cast<std::size_t>(i)].params, fs,
                                  field + ".knots[" + std::to_string(i) + "]", why))
        return false;
    return true;
  }

 private:
  static std::array<double, 4> as_array(const BiquadParams& p) noexcept { return {p.wz, p.xz, p.wp, p.xp}; }

  //! Fritsch-Carlson / Fritsch-Butland slopes: zero at local extrema, weighted harmonic mean of
  //! the secants elsewhere; one-sided three-point ends limited to keep monotonicity (as SciPy's
  //! PchipInterpolator).
  void compute_slopes() noexcept {
    const int n = n_;
    std::array<std::array<double, 4>, kMaxScheduleKnots> delta{};
    std::array<double, kMaxScheduleKnots> h{};
    for (int i = 0; i + 1 < n; ++i) {
      const auto a = as_array(knots_[static_cast<std::size_t>(i)].params);
      const auto b = as_array(knots_[static_cast<std::size_t>(i + 1)].params);
      h[static_cast<std::size_t>(i)] = knots_[static_cast<std::size_t>(i + 1)].theta2 - knots_[static_cast<std::size_t>(i)].theta2;
      for (std::size_t j = 0; j < 4; ++j) delta[static_cast<std::size_t>(i)][j] = (b[j] - a[j]) / h[static_cast<std::size_t>(i)];
    }
    for (std::size_t j = 0; j < 4; ++j) {
      if (n == 2) {
        slope_[0][j] = slope_[1][j] = delta[0][j];
        continue;
      }
      for (int i = 1; i + 1 < n; ++i) {
        const auto u = static_cast<std::size_t>(i);
        const double d0 = delta[u - 1][j], d1 = delta[u][j];
        if (d0 * d1 <= 0.0) {
          slope_[u][j] = 0.0;
        } else {
          const double w1 = 2 * h[u] + h[u - 1], w2 = h[u] + 2 * h[u - 1];
          slope_[u][j] = (w1 + w2) / (w1 / d0 + w2 / d1);
        }
      }
      const auto end_slope = [](double h0, double h1, double m0, double m1) {
        double d = ((2 * h0 + h1) * m0 - h0 * m1) / (h0 + h1);
        if (d * m0 <= 0.0) return 0.0;
        if (m0 * m1 <= 0.0 && std::abs(d) > std::abs(3 * m0)) return 3 * m0;
        return d;
      };
      slope_[0][j] = end_slope(h[0], h[1], delta[0][j], delta[1][j]);
      const auto L = static_cast<std::size_t>(n - 1);
      slope_[L][j] = end_slope(h[L - 1], h[L - 2], delta[L - 1][j], delta[L - 2][j]);
    }
  }

  ScheduleMode mode_{ScheduleMode::Constant};
  int n_{1};
  std::array<ScheduleKnot, kMaxScheduleKnots> knots_{};
  std::array<std::array<double, 4>, kMaxScheduleKnots> slope_{};
  std::array<std::array<double, kMaxScheduleDegree + 1>, 4> poly_{};
  double theta_min_{0.0}, theta_max_{0.0};
};

}  // namespace ddscara
