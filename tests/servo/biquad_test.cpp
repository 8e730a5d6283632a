// Bi-Quad of eq. (24): discrete response against the analog formula at the prewarped frequency,
// against a response measured by running sinusoids through the filter, notch depth, DC gain,
// the three realizations against each other, float vs double, and configuration errors.
#include <ddscara/core/biquad.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <complex>
#include <string>

namespace ddscara {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kFs = 20000.0;

// Eq. (24) written out independently of biquad.hpp.
std::complex<double> eq24(double wz, double xz, double wp, double xp, double w) {
  const std::complex<double> s(0.0, w);
  return (s * s + 2.0 * xz * wz * s + wz * wz) / (s * s + 2.0 * xp * wp * s + wp * wp) * (wp * wp / (wz * wz));
}

// Amplitude and phase of a filter at ω measured by driving it with sin(ω t) until steady and
// correlating one integer number of periods of the output with sin and cos (no use of H(z)).
template <typename F>
std::complex<double> measured_response(F& f, double w, double fs) {
  const double T = 1.0 / fs;
  const int settle = static_cast<int>(2.0 * fs);  // 2 s: far beyond every time constant used
  for (int n = 0; n < settle; ++n) f.step(std::sin(w * n * T));
  // Integrate over a whole number of samples closest to an integer number of periods.
  const int periods = std::max(1, static_cast<int>(0.5 * w / (2 * kPi)));
  const int N = static_cast<int>(std::lround(periods * 2 * kPi / (w * T)));
  double cs = 0.0, cc = 0.0, ss = 0.0, sc = 0.0, cc2 = 0.0;
  for (int n = settle; n < settle + N; ++n) {
    const double y = f.step(std::sin(w * n * T));
    const double s = std::sin(w * n * T), c = std::cos(w * n * T);
    cs += y * s;
    cc += y * c;
    ss += s * s;
    cc2 += c * c;
    sc += s * c;
  }
  // Least squares y = A sin + B cos  ->  H = A + j B (since A sin + B cos = Im((A + jB) e^{jwt})).
  const double det = ss * cc2 - sc * sc;
  const double A = (cs * cc2 - cc * sc) / det, B = (cc * ss - cs * sc) / det;
  return {A, B};
}

TEST(Biquad, DiscreteEqualsAnalogAtPrewarpFrequency) {
  struct Case {
    FilterType type;
    BiquadParams p;
  };
  const double w74 = 2 * kPi * 74.0, w272 = 2 * kPi * 272.0, w3k = 2 * kPi * 3000.0;
  const Case cases[] = {
      {FilterType::Notch, {w272, 0.05, w272, 0.3}},
      {FilterType::Notch, {w3k, 0.02, w3k, 0.5}},
      {FilterType::Biquad, {w74, 0.05, 1.2 * w74, 0.4}},   // dip: prewarp at wz
      {FilterType::Biquad, {w74, 0.6, 0.8 * w74, 0.1}},    // peak: prewarp at wp
      {FilterType::LowPass, {0.0, 0.0, 2 * kPi * 1000.0, 0.7}},
      {FilterType::LowPass, {0.0, 0.0, 2 * kPi * 8000.0, 0.3}},  // near 0.45 fs: warping matters
  };
  for (const Case& c : cases) {
    const Biquad<double> f(c.type, c.p, kFs);
    const double w0 = prewarp_frequency(c.type, c.p);
    std::complex<double> ref;
    if (c.type == FilterType::LowPass) {
      const std::complex<double> s(0.0, w0);
      ref = c.p.wp * c.p.wp / (s * s + 2.0 * c.p.xp * c.p.wp * s + c.p.wp * c.p.wp);
    } else {
      const double wp = c.type == FilterType::Notch ? c.p.wz : c.p.wp;
      ref = eq24(c.p.wz, c.p.xz, wp, c.p.xp, w0);
    }
    const std::complex<double> h = f.response(w0);
    EXPECT_NEAR(h.real(), ref.real(), 1e-10 * (1 + std::abs(ref))) << to_string(c.type);
    EXPECT_NEAR(h.imag(), ref.imag(), 1e-10 * (1 + std::abs(ref))) << to_string(c.type);
    // The analog helper agrees with the independent eq. (24) everywhere.
    for (double w : {0.3 * w0, w0, 2.5 * w0}) {
      std::complex<double> r2 = analog_response(c.type, c.p, w);
      std::complex<double> r1;
      if (c.type == FilterType::LowPass) {
        const std::complex<double> s(0.0, w);
        r1 = c.p.wp * c.p.wp / (s * s + 2.0 * c.p.xp * c.p.wp * s + c.p.wp * c.p.wp);
      } else {
        r1 = eq24(c.p.wz, c.p.xz, c.type == FilterType::Notch ? c.p.wz : c.p.wp, c.p.xp, w);
      }
      EXPECT_NEAR(std::abs(r1 - r2), 0.0, 1e-12 * (1 + std::abs(r1)));
    }
  }
}

TEST(Biquad, WithoutPrewarpTheFrequencyWouldShift) {
  // Guard that the test above is meaningful: the plain bilinear map (K = 2 fs) misses the notch at
  // 3 kHz by a measurable amount, the prewarped one does not.
  const double w0 = 2 * kPi * 3000.0;
  const BiquadParams p{w0, 0.0, w0, 0.3};
  const Biquad<double> f(FilterType::Notch, p, kFs);
  EXPECT_LT(std::abs(f.response(w0)), 1e-9);
  // The unwarped bilinear map sends analog w0 to digital 2 fs atan(w0 / (2 fs)).
  const double w_unwarped = 2 * kFs * std::atan(w0 / (2 * kFs));
  EXPECT_GT(std::abs(f.response(w_unwarped)), 0.05);
}

TEST(Biquad, NotchDepthAndUnitDcGain) {
  const double w0 = 2 * kPi * 272.0;
  for (double xz : {0.0, 0.01, 0.05, 0.1}) {
    for (double xp : {0.1, 0.3, 0.7}) {
      const Biquad<double> f(FilterType::Notch, {w0, xz, w0, xp}, kFs);
      // |T(j w0)| = ξz / ξp for ωz = ωp (eq. 24).
      EXPECT_NEAR(std::abs(f.response(w0)), xz / xp, 1e-9);
      EXPECT_NEAR(std::abs(f.response(0.0) - 1.0), 0.0, 1e-12);
      // Far from the notch the gain returns to ~1.
      EXPECT_NEAR(std::abs(f.response(w0 / 20)), 1.0, 0.01);
    }
  }
  // Minimum of |H| over a fine grid sits at the notch frequency.
  const Biquad<double> f(FilterType::Notch, {w0, 0.02, w0, 0.3}, kFs);
  double wmin = 0, hmin = 1e9;
  for (double w = 0.5 * w0; w < 1.5 * w0; w += 0.0005 * w0) {
    if (std::abs(f.response(w)) < hmin) hmin = std::abs(f.response(w)), wmin = w;
  }
  EXPECT_NEAR(wmin, w0, 0.001 * w0);
}

TEST(Biquad, RealizationsMatchTheirTransferFunction) {
  // Each realization's measured sinusoidal response equals H(z) from discretize().
  const double w74 = 2 * kPi * 74.0;
  const BiquadParams p{w74, 0.05, 1.1 * w74, 0.35};
  for (double f_hz : {5.0, 60.0, 74.0, 90.0, 400.0, 2500.0}) {
    const double w = 2 * kPi * f_hz;
    Biquad<double> svf(FilterType::Biquad, p, kFs);
    BiquadDf2t<double> df2t(FilterType::Biquad, p, kFs);
    BiquadDf1<double> df1(FilterType::Biquad, p, kFs);
    const std::complex<double> h = digital_response(discretize(FilterType::Biquad, p, kFs), w, kFs);
    EXPECT_NEAR(std::abs(measured_response(svf, w, kFs) - h), 0.0, 2e-6) << f_hz << " Hz, SVF";
    EXPECT_NEAR(std::abs(measured_response(df2t, w, kFs) - h), 0.0, 2e-6) << f_hz << " Hz, DF-II-T";
    EXPECT_NEAR(std::abs(measured_response(df1, w, kFs) - h), 0.0, 2e-6) << f_hz << " Hz, DF-I";
  }
}

TEST(Biquad, ImpulseResponsesOfTheThreeRealizationsAgree) {
  const double w = 2 * kPi * 272.0;
  const BiquadParams p{w, 0.02, w, 0.25};
  Biquad<double> a(FilterType::Notch, p, kFs);
  BiquadDf2t<double> b(FilterType::Notch, p, kFs);
  BiquadDf1<double> c(FilterType::Notch, p, kFs);
  for (int n = 0; n < 4000; ++n) {
    const double x = n == 0 ? 1.0 : 0.0;
    const double ya = a.step(x), yb = b.step(x), yc = c.step(x);
    EXPECT_NEAR(ya, yb, 1e-12);
    EXPECT_NEAR(ya, yc, 1e-12);
  }
}

TEST(Biquad, FloatAgreesWithDouble) {
  const double w = 2 * kPi * 74.0;
  const BiquadParams p{w, 0.05, w, 0.3};
  Biquad<double> d(FilterType::Notch, p, kFs);
  Biquad<float> f(FilterType::Notch, p, kFs);
  double max_err = 0.0;
  for (int n = 0; n < 40000; ++n) {
    const double x = std::sin(2 * kPi * 30.0 * n / kFs) + 0.5 * std::sin(2 * kPi * 74.0 * n / kFs) + 0.3;
    const double yd = d.step(x);
    const double yf = f.step(static_cast<float>(x));
    max_err = std::max(max_err, std::abs(yd - yf));
  }
  // float: ~1e-7 relative per op; a 74 Hz notch at 20 kHz (poles ~0.98 from z = 1) amplifies that
  // by about 1/(1 - |p|) ~ 100.
  EXPECT_LT(max_err, 2e-4);
  RecordProperty("float_vs_double_max_abs_error", std::to_string(max_err));
  std::printf("float vs double, 74 Hz notch at 20 kHz, 2 s of signal: max |Δy| = %.3g\n", max_err);
}

TEST(Biquad, RejectsMeaninglessParameters) {
  const auto msg = [](FilterType t, BiquadParams p) {
    try {
      Biquad<double> f(t, p, kFs);
    } catch (const ConfigError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  const double w = 2 * kPi * 100.0;
  std::string m = msg(FilterType::Biquad, {w, 0.1, w, 0.0});
  EXPECT_NE(m.find("xp = 0"), std::string::npos) << m;
  EXPECT_NE(m.find("unstable"), std::string::npos) << m;
  m = msg(FilterType::Biquad, {w, 0.1, w, -0.2});
  EXPECT_NE(m.find("xp = -0.2"), std::string::npos) << m;
  m = msg(FilterType::Biquad, {-w, 0.1, w, 0.3});
  EXPECT_NE(m.find("wz = -"), std::string::npos) << m;
  m = msg(FilterType::LowPass, {0.0, 0.0, 0.0, 0.7});
  EXPECT_NE(m.find("wp = 0"), std::string::npos) << m;
  // 0.45 fs = 9 kHz: 9 kHz itself is rejected, 8.99 kHz is accepted.
  m = msg(FilterType::Notch, {2 * kPi * 9000.0, 0.0, 0.0, 0.3});
  EXPECT_NE(m.find("0.45 fs"), std::string::npos) << m;
  EXPECT_EQ(msg(FilterType::Notch, {2 * kPi * 8990.0, 0.0, 0.0, 0.3}), "");
  m = msg(FilterType::Biquad, {w, -0.1, w, 0.3});
  EXPECT_NE(m.find("xz = -0.1"), std::string::npos) << m;
  m = msg(FilterType::Biquad, {w, 0.1, std::nan(""), 0.3});
  EXPECT_NE(m.find("wp = nan"), std::string::npos) << m;
}

TEST(Biquad, RealTimeUpdatesAreClampedNeverNaN) {
  Biquad<double> f(FilterType::Notch, {2 * kPi * 100.0, 0.0, 0.0, 0.3}, kFs);
  f.set_params({std::nan(""), -1.0, 1e12, -5.0});
  EXPECT_TRUE(std::isfinite(f.params().wz));
  EXPECT_GE(f.params().xz, 0.0);
  EXPECT_GT(f.params().xp, 0.0);
  for (int n = 0; n < 1000; ++n) EXPECT_TRUE(std::isfinite(f.step(1.0)));
  f.set_params({2 * kPi * 1e6, 0.0, 0.0, 0.3});  // above 0.45 fs: clamped below it
  EXPECT_LT(f.params().wz, 0.45 * kFs * 2 * kPi);
  for (int n = 0; n < 1000; ++n) EXPECT_TRUE(std::isfinite(f.step(1.0)));
}

}  // namespace
}  // namespace ddscara
