#pragma once
//! Compliance-aware ("elastic") dynamics feedforward: the inverse of the compliant-joint model of
//! Fig. 6 / eq. (23) (docs/sim.md §1), optionally with the flexible base under the shoulder motor.
//!
//! The rigid feedforward of eq. (25) assumes rotor and link move together. With a spring-damper
//! τs = K_S (θm − θL) + K_CV (θ̇m − θ̇L) between them the link only follows the reference if the motor
//! leads it by the deflection δ = θm − θL the spring torque needs. Given the link reference θL and its
//! derivatives up to the 4th (jerk, snap):
//!   1. spring torques from the arm, eqs. (11)-(16) on the link side of the compliance:
//!        τs = (M(θ2) − diag ΔJ) α̈ + c(θ2, α̇),   α = θL + (φ, 0)  (α0 the absolute link-0 angle)
//!      and their 1st and 2nd time derivatives (product rule through cos θ2, sin θ2);
//!   2. deflection: K_S δ + K_CV δ̇ = τs, solved as the series in the (sub-millisecond) time constant
//!      r = K_CV / K_S:  δ = τs/K − r τ̇s/K + r² τ̈s/K,  δ̇ = τ̇s/K − r τ̈s/K,  δ̈ = τ̈s/K
//!      (truncated where τs⁽³⁾ would be needed: δ̇ and δ̈ differ from the derivatives of δ by r² τs⁽³⁾/K and
//!      r τs⁽³⁾/K; with the preset, r = 0.16 ms / 0.04 ms);
//!   3. motor-side references in encoder coordinates (the encoder reads the rotor against its stator):
//!        q_m = θL + δ,  v_m = θ̇L + δ̇;
//!      current from the rotor's equation Jm θ̈m = N (Kt i − f) − τs, Jm = J N² + ΔJ:
//!        i = ((Jm θ̈m + τs) / N + f(v_m)) / Kt,  θ̈m = α̈ + δ̈   (f of eq. 18, as in eq. 25).
//!   In the rigid limit K → ∞ (δ → 0) this is exactly eq. (25): (J N² + ΔJ) θ̈ + (M − ΔJ) θ̈ + c over N
//!   is J N θ̈ + (M θ̈ + c)/N.
//! Base (when enabled): the stator of motor 0 sits on a mounting J_B φ̈ + D_B φ̇ + K_B φ = −N0 (Kt0 i0 − f0).
//! With the link held on its reference, rotor 0 + base give the zero dynamics of the base,
//!   J_eff(θ2) φ̈ + D_B φ̇ + K_B φ = F(t),  J_eff = J_B + Jm0 + M00(θ2) − ΔJ0,
//!   F = −[(Jm0 + M00 − ΔJ0) θ̈L0 + M01 θ̈L1 + c0(θ2, θ̇L) + Jm0 δ̈0],
//! a stable, lightly damped oscillator driven by the reference. ElasticFeedforward integrates it in real
//! time (semi-implicit Euler at the outer-loop period) and differentiates the ODE for φ⁽³⁾, φ⁽⁴⁾; the
//! feedforward then uses the absolute link motion α0 = θL0 + φ. F also carries −Jm0 δ̈0 of the previous
//! outer tick (exactly, it would make the equation implicit in φ⁽⁴⁾). Neglected: the base rate in the
//! Coriolis term of F and the derivatives of the Jm0 δ̈0 term in φ⁽³⁾, φ⁽⁴⁾.
//!
//! Smoothness: step 3 needs θ̈m, i.e. τ̈s, i.e. θL⁽⁴⁾: the reference must be C4 (a jerk-smoothed S-curve,
//! scurve.hpp). For a less smooth reference ElasticFeedforwardConfig::reference_filter_cutoff > 0 derives the
//! jerk and snap used here from the acceleration through a critically damped 2nd-order filter,
//!   ẍf = ωf² (a − xf) − 2 ωf ẋf,   jerk := ẋf,   snap := ẍf,
//! while q, v and a are used as given (the lag 2/ωf only delays the deflection-rate and motor-inertia
//! corrections, not δ ≈ τs/K itself). required_reference_continuity() states which references a
//! configuration accepts; ddscara::sim::simulate refuses the others.
//!
//! Real-time: elastic_feedforward() and ElasticFeedforward::step() are noexcept and allocate nothing.

#include <ddscara/core/dynamics.hpp>
#include <ddscara/core/robot_params.hpp>
#include <ddscara/core/scara_model.hpp>
#include <ddscara/core/trajectory.hpp>
#include <ddscara/core/types.hpp>

#include <array>
#include <cmath>
#include <string>

namespace ddscara {

//! Which dynamics feedforward the servo adds (ServoConfig::dff_model).
enum class DffModel : int {
  Rigid = 0,    ///< eq. (25) on the link reference, the position loop tracks the link reference
  Elastic = 1,  ///< the inverse compliant model (this header): motor-side references and current
};

//! What the elastic feedforward assumes about one joint's transmission (Fig. 6), link side.
struct ElasticJointModel {
  double stiffness{1e4};           ///< K_S [N·m/rad], > 0
  double damping{0.0};             ///< K_CV [N·m·s/rad], >= 0
  //! ΔJ: the part of the axis's own diagonal inertia on the motor side of the compliance [kg·m²], >= 0
  //! (moves with the rotor: Jm = J N² + ΔJ; the arm's M keeps M − diag ΔJ).
  double transferred_inertia{0.0};
};

//! What the elastic feedforward assumes about the flexible mounting under the shoulder motor.
struct ElasticBaseModel {
  bool enabled{false};      ///< false: rigid ground (φ ≡ 0)
  double inertia{1.0};      ///< J_B [kg·m²], > 0 when enabled
  double stiffness{1.6e4};  ///< K_B [N·m/rad], > 0 when enabled
  double damping{0.0};      ///< D_B [N·m·s/rad], >= 0
};

//! Parameters of DffModel::Elastic (ServoConfig::dff_elastic). The servo never reads a plant object: these
//! are the servo's own assumptions (paper_default copies the documented values of the plant preset).
struct ElasticFeedforwardConfig {
  std::array<ElasticJointModel, kNumJoints> joints{};
  ElasticBaseModel base{};
  //! 0: use the setpoint's jerk and snap as given (needs a C4 reference). > 0: derive them from the
  //! acceleration through the critically damped 2nd-order filter of the file comment at this cutoff [Hz],
  //! below 0.05 × the outer-loop rate (its semi-implicit Euler step then has ωf·dt < 0.32).
  double reference_filter_cutoff{0.0};

  //! Checks every field ("<prefix>.joints[0].stiffness = ... is invalid: must be ..."); outer_rate [Hz] bounds
  //! the filter cutoff. Throw = true: throws ConfigError.
  template <bool Throw>
  bool validate(const std::string& prefix, double outer_rate, std::string* why = nullptr) const {
    detail::FieldChecker<Throw> c(why);
    const auto fin = [](double v) { return std::isfinite(v); };
    for (int i = 0; i < kNumJoints; ++i) {
      const ElasticJointModel& j = joints[static_cast<std::size_t>(i)];
      const std::string p = prefix + ".joints[" + std::to_string(i) + "].";
      c.require(fin(j.stiffness) && j.stiffness > 0.0, p + "stiffness", j.stiffness, "> 0 N·m/rad");
      c.require(fin(j.damping) && j.damping >= 0.0, p + "damping", j.damping, ">= 0 N·m·s/rad");
      c.require(fin(j.transferred_inertia) && j.transferred_inertia >= 0.0, p + "transferred_inertia",
                j.transferred_inertia, ">= 0 kg·m²");
    }
    if (base.enabled) {
      c.require(fin(base.inertia) && base.inertia > 0.0, prefix + ".base.inertia", base.inertia, "> 0 kg·m²");
      c.require(fin(base.stiffness) && base.stiffness > 0.0, prefix + ".base.stiffness", base.stiffness,
                "> 0 N·m/rad");
      c.require(fin(base.damping) && base.damping >= 0.0, prefix + ".base.damping", base.damping, ">= 0 N·m·s/rad");
    }
    c.require(fin(reference_filter_cutoff) && reference_filter_cutoff >= 0.0 &&
                  reference_filter_cutoff < 0.05 * outer_rate,
              prefix + ".reference_filter_cutoff", reference_filter_cutoff,
              ">= 0 Hz and < 0.05 x outer loop rate (" + std::to_string(0.05 * outer_rate) + " Hz)");
    return c.ok();
  }

  //! The documented assumptions of the plant preset ddscara::sim::PlantConfig::paper_default (docs/sim.md,
  //! "Plant preset"), copied as numbers: ΔJ = 0.05 / 0.001 kg·m², K_S = 7926.96 / 4878.26 N·m/rad (74 / 272 Hz
  //! at θ2 = 47°), 3 % modal damping K_CV = 2 ζ √(K_S Jm) with Jm = J N² + ΔJ of `model`, base J_B = 1 kg·m²,
  //! K_B = (2π·20 Hz)² J_B, D_B = 2 ζ √(K_B J_B). A test checks they equal the preset's.
  static ElasticFeedforwardConfig paper_default(const ScaraModel& model) {
    ElasticFeedforwardConfig c;
    constexpr double kZeta = 0.03;
    constexpr double kTwoPi = 6.28318530717958647692;
    c.joints[0].transferred_inertia = 0.05;
    c.joints[1].transferred_inertia = 0.001;
    c.joints[0].stiffness = 7926.96;
    c.joints[1].stiffness = 4878.26;
    for (int j = 0; j < kNumJoints; ++j) {
      ElasticJointModel& e = c.joints[static_cast<std::size_t>(j)];
      const double N = model.ratio()(j);
      const double Jm = model.rotor_inertia()(j) * N * N + e.transferred_inertia;
      e.damping = 2.0 * kZeta * std::sqrt(e.stiffness * Jm);
    }
    c.base.enabled = true;
    c.base.inertia = 1.0;
    c.base.stiffness = std::pow(kTwoPi * 20.0, 2) * c.base.inertia;
    c.base.damping = 2.0 * kZeta * std::sqrt(c.base.stiffness * c.base.inertia);
    return c;
  }
};

//! The least continuity of reference the elastic feedforward accepts: C4 when it uses the setpoint's
//! snap (reference_filter_cutoff = 0), C0 with the derivative filter (then any reference, as eq. 25).
inline Continuity required_reference_continuity(const ElasticFeedforwardConfig& c) noexcept {
  return c.reference_filter_cutoff > 0.0 ? Continuity::C0 : Continuity::C4;
}

//! Motion of the base (shoulder stator) and its derivatives φ, φ̇, φ̈, φ⁽³⁾, φ⁽⁴⁾ [rad, rad/s, ...].
template <typename T>
struct BaseMotion {
  std::array<T, 5> d{};
};

//! The elastic feedforward's references for one instant.
template <typename T>
struct ElasticReference {
  JointVec<T> position{JointVec<T>::Zero()};    ///< motor-side position reference θL + δ, encoder coordinates, link side [rad]
  JointVec<T> velocity{JointVec<T>::Zero()};    ///< its rate θ̇L + δ̇ [rad/s]
  JointVec<T> current{JointVec<T>::Zero()};     ///< feedforward q-axis current [A]
  JointVec<T> deflection{JointVec<T>::Zero()};  ///< δ = θm − θL [rad]
  JointVec<T> spring_torque{JointVec<T>::Zero()};  ///< τs [N·m]
  JointVec<T> deflection_acceleration{JointVec<T>::Zero()};  ///< δ̈ [rad/s²]
};

namespace detail {
//! A time function's value and first two derivatives, propagated by the product rule.
template <typename T>
struct Jet2 {
  T x, d, dd;
};
template <typename T>
Jet2<T> operator+(const Jet2<T>& a, const Jet2<T>& b) noexcept { return {a.x + b.x, a.d + b.d, a.dd + b.dd}; }
template <typename T>
Jet2<T> operator-(const Jet2<T>& a, const Jet2<T>& b) noexcept { return {a.x - b.x, a.d - b.d, a.dd - b.dd}; }
template <typename T>
Jet2<T> operator*(const Jet2<T>& a, const Jet2<T>& b) noexcept {
  return {a.x * b.x, a.d * b.x + a.x * b.d, a.dd * b.x + T(2) * a.d * b.d + a.x * b.dd};
}
template <typename T>
Jet2<T> scale(const Jet2<T>& a, double k) noexcept { return {T(k) * a.x, T(k) * a.d, T(k) * a.dd}; }
template <typename T>
Jet2<T> offset(const Jet2<T>& a, double k) noexcept { return {a.x + T(k), a.d, a.dd}; }
}  // namespace detail

//! The inverse compliant model (file comment, steps 1-3) for link reference (q, v, a, jerk, snap) [rad,
//! rad/s, ..., rad/s⁴] and base motion `base` (zeros for a rigid ground). coulomb_width as in eq. (25).
template <typename T>
ElasticReference<T> elastic_feedforward(const ScaraModel& m, const ElasticFeedforwardConfig& cfg,
                                        const JointVec<T>& q, const JointVec<T>& v, const JointVec<T>& a,
                                        const JointVec<T>& jerk, const JointVec<T>& snap, const BaseMotion<T>& base,
                                        double coulomb_width = 0.0) noexcept {
  using std::cos;
  using std::sin;
  using J = detail::Jet2<T>;
  const double dJ0 = cfg.joints[0].transferred_inertia, dJ1 = cfg.joints[1].transferred_inertia;
  // Absolute link motion: α0 = θL0 + φ, α1 = θ2 (the elbow is measured on link 0).
  const J w0{v(0) + base.d[1], a(0) + base.d[2], jerk(0) + base.d[3]};  // α̇0 and its derivatives
  const J w1{v(1), a(1), jerk(1)};
  const J acc0{a(0) + base.d[2], jerk(0) + base.d[3], snap(0) + base.d[4]};  // α̈0 ...
  const J acc1{a(1), jerk(1), snap(1)};
  const T c2 = cos(q(1)), s2 = sin(q(1));
  const J cq{c2, -s2 * v(1), -c2 * v(1) * v(1) - s2 * a(1)};  // cos θ2
  const J sq{s2, c2 * v(1), -s2 * v(1) * v(1) + c2 * a(1)};   // sin θ2
  // Step 1, eqs. (11)-(16) on the link side of the compliance (M − diag ΔJ).
  const J M00 = offset(scale(cq, 2.0 * m.b()), m.a() - dJ0);
  const J M01 = offset(scale(cq, m.b()), m.c());
  const T M11 = T(m.c() - dJ1);
  const J h = scale(sq, -m.b());  // eq. (16)
  const J c0 = h * (scale(w0 * w1, 2.0) + w1 * w1);
  const J c1 = scale(h * w0 * w0, -1.0);
  const std::array<J, kNumJoints> tau{M00 * acc0 + M01 * acc1 + c0,
                                      M01 * acc0 + J{M11 * acc1.x, M11 * acc1.d, M11 * acc1.dd} + c1};
  const std::array<T, kNumJoints> rotor_acc_link{acc0.x, acc1.x};
  ElasticReference<T> out;
  JointVec<T> theta_m_acc;
  for (int k = 0; k < kNumJoints; ++k) {
    const auto u = static_cast<std::size_t>(k);
    const ElasticJointModel& jm = cfg.joints[u];
    // Step 2: K δ + D δ̇ = τs, series in D/K.
    const T iK = T(1.0 / jm.stiffness), r = T(jm.damping / jm.stiffness);
    const J& t = tau[u];
    const T delta = iK * (t.x - r * t.d + r * r * t.dd);
    const T delta_d = iK * (t.d - r * t.dd);
    const T delta_dd = iK * t.dd;
    out.spring_torque(k) = t.x;
    out.deflection(k) = delta;
    out.deflection_acceleration(k) = delta_dd;
    // Step 3: motor-side references (encoder coordinates) and the rotor's acceleration.
    out.position(k) = q(k) + delta;
    out.velocity(k) = v(k) + delta_d;
    theta_m_acc(k) = rotor_acc_link[u] + delta_dd;
  }
  const JointVec<T> fr = friction_torque(m, out.velocity, coulomb_width);  // eq. (18) at the motor's rate
  for (int k = 0; k < kNumJoints; ++k) {
    const double N = m.ratio()(k);
    const T Jm = T(m.rotor_inertia()(k) * N * N + cfg.joints[static_cast<std::size_t>(k)].transferred_inertia);
    out.current(k) = ((Jm * theta_m_acc(k) + out.spring_torque(k)) * T(m.inverse_ratio()(k)) + fr(k)) *
                     T(m.inverse_torque_constant()(k));
  }
  return out;
}

//! The servo's stateful elastic feedforward: the optional reference-derivative filter and the base's zero
//! dynamics (file comment), stepped once per outer-loop period dt.
class ElasticFeedforward {
 public:
  ElasticFeedforward() = default;
  //! cfg validated by the caller (ServoConfig::validate); dt = outer-loop period [s].
  ElasticFeedforward(const ElasticFeedforwardConfig& cfg, double dt) noexcept : cfg_(cfg), dt_(dt) {
    const double wf = 6.28318530717958647692 * cfg.reference_filter_cutoff;
    wf_ = wf;
  }
  //! Base at rest, filter restarts from the next acceleration.
  void reset() noexcept {
    phi_ = phi_d_ = 0.0;
    last_deflection_acc0_ = 0.0;
    af_.setZero();
    af_d_.setZero();
    primed_ = false;
  }
  //! Base angle φ [rad] and rate [rad/s] of the internal model (0 without base).
  double base_angle() const noexcept { return phi_; }
  double base_rate() const noexcept { return phi_d_; }

  //! References for setpoint sp (finite; the caller checks), then advances the internal states by dt.
  ElasticReference<double> step(const ScaraModel& m, const TrajectorySample& sp, double coulomb_width) noexcept {
    JointVec<> jerk = sp.jerk, snap = sp.snap;
    if (wf_ > 0.0) {
      if (!primed_) {
        af_ = sp.a;
        af_d_.setZero();
      }
      const JointVec<> af_dd = wf_ * wf_ * (sp.a - af_) - 2.0 * wf_ * af_d_;
      jerk = af_d_;
      snap = af_dd;
      af_d_ += dt_ * af_dd;  // semi-implicit Euler (ωf dt < 0.32: cutoff < 0.05 f_outer)
      af_ += dt_ * af_d_;
    }
    primed_ = true;
    BaseMotion<double> base;
    double phi_dd = 0.0;
    if (cfg_.base.enabled) {
      // Zero dynamics of the base (file comment): J_eff φ̈ + D_B φ̇ + K_B φ = F, with jets for φ⁽³⁾, φ⁽⁴⁾.
      using J = detail::Jet2<double>;
      const double dJ0 = cfg_.joints[0].transferred_inertia;
      const double N0 = m.ratio()(0);
      const double Jm0 = m.rotor_inertia()(0) * N0 * N0 + dJ0;
      const double c2 = std::cos(sp.q(1)), s2 = std::sin(sp.q(1));
      const J cq{c2, -s2 * sp.v(1), -c2 * sp.v(1) * sp.v(1) - s2 * sp.a(1)};
      const J sq{s2, c2 * sp.v(1), -s2 * sp.v(1) * sp.v(1) + c2 * sp.a(1)};
      const J M00 = offset(scale(cq, 2.0 * m.b()), m.a() - dJ0);
      const J M01 = offset(scale(cq, m.b()), m.c());
      const J w0{sp.v(0), sp.a(0), jerk(0)}, w1{sp.v(1), sp.a(1), jerk(1)};
      const J acc0{sp.a(0), jerk(0), snap(0)}, acc1{sp.a(1), jerk(1), snap(1)};
      const J c0 = scale(sq, -m.b()) * (scale(w0 * w1, 2.0) + w1 * w1);
      J F = scale(offset(M00, Jm0) * acc0 + M01 * acc1 + c0, -1.0);
      // The rotor's deflection acceleration, one outer tick old (its own dependence on φ⁽⁴⁾ would make the
      // base equation implicit): at the jerk edges of a move Jm0 δ̈0 is a fifth of the motor torque.
      F.x -= Jm0 * last_deflection_acc0_;
      const J Je = offset(M00, Jm0 + cfg_.base.inertia);
      const double KB = cfg_.base.stiffness, DB = cfg_.base.damping;
      phi_dd = (F.x - DB * phi_d_ - KB * phi_) / Je.x;
      const double phi_3 = (F.d - (Je.d + DB) * phi_dd - KB * phi_d_) / Je.x;
      const double phi_4 = (F.dd - (2.0 * Je.d + DB) * phi_3 - (Je.dd + KB) * phi_dd) / Je.x;
      base.d = {phi_, phi_d_, phi_dd, phi_3, phi_4};
    }
    const ElasticReference<double> r =
        elastic_feedforward<double>(m, cfg_, sp.q, sp.v, sp.a, jerk, snap, base, coulomb_width);
    last_base_ = base;
    last_jerk_ = jerk;
    last_snap_ = snap;
    last_deflection_acc0_ = std::isfinite(r.deflection_acceleration(0)) ? r.deflection_acceleration(0) : 0.0;
    if (cfg_.base.enabled) {  // semi-implicit Euler over one outer period
      phi_d_ += dt_ * phi_dd;
      phi_ += dt_ * phi_d_;
      if (!std::isfinite(phi_) || !std::isfinite(phi_d_)) phi_ = phi_d_ = 0.0;
    }
    return r;
  }

  //! The references of the last step()'s setpoint sp for another model m2, with that step's base motion, jerk and
  //! snap (the servo's payload regressor, servo/payload_estimator.hpp). Changes no state.
  ElasticReference<double> reevaluate(const ScaraModel& m2, const TrajectorySample& sp,
                                      double coulomb_width) const noexcept {
    return elastic_feedforward<double>(m2, cfg_, sp.q, sp.v, sp.a, last_jerk_, last_snap_, last_base_, coulomb_width);
  }

 private:
  ElasticFeedforwardConfig cfg_{};
  double dt_{5e-5};
  BaseMotion<double> last_base_{};
  JointVec<> last_jerk_{JointVec<>::Zero()}, last_snap_{JointVec<>::Zero()};
  double wf_{0.0};
  double phi_{0.0}, phi_d_{0.0};
  double last_deflection_acc0_{0.0};  // δ̈0 of the previous step [rad/s²]
  JointVec<> af_{JointVec<>::Zero()}, af_d_{JointVec<>::Zero()};
  bool primed_{false};
};

}  // namespace ddscara
