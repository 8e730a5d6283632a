// Plant model and its CVODE integration (see include/ddscara/sim/plant.hpp for the equations).
#include <ddscara/core/dynamics.hpp>
#include <ddscara/sim/plant.hpp>

#include <arkode/arkode_arkstep.h>
#include <cvode/cvode.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_context.h>
#include <sunlinsol/sunlinsol_dense.h>
#include <sunmatrix/sunmatrix_dense.h>

#include <unsupported/Eigen/AutoDiff>

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <sstream>

namespace ddscara::sim {

namespace {
constexpr double kTwoPi = 2.0 * std::numbers::pi;
}


// ---- right-hand side ---------------------------------------------------------------------------

namespace {

using I = PlantIndex;

//! Constants of the right-hand side, gathered once.
struct RhsConstants {
  const ScaraModel* model{nullptr};
  bool compliant[2]{true, true};
  bool base{false};
  double Jm[2]{1.0, 1.0};   // J_M N² + ΔJ, link side [kg·m²]
  double dJ[2]{0.0, 0.0};   // ΔJ removed from M(θ)'s diagonal [kg·m²]
  double K[2]{0.0, 0.0}, D[2]{0.0, 0.0};
  double JB{1.0}, KB{0.0}, DB{0.0};
  double N[2]{1.0, 1.0}, Kt[2]{1.0, 1.0}, R[2]{1.0, 1.0}, L[2]{1.0, 1.0};
  double width{0.01};
  // Reciprocals, so the right-hand side multiplies (it runs 4 times per tick with FixedRk4).
  double inv_Jm[2]{1.0, 1.0}, inv_L[2]{1.0, 1.0}, inv_JB{1.0}, inv_width{100.0};
};

RhsConstants make_constants(const ScaraModel& m, const PlantConfig& c) {
  RhsConstants k;
  k.model = &m;
  for (int j = 0; j < 2; ++j) {
    const auto& jc = c.joints[static_cast<std::size_t>(j)];
    const auto& jp = m.params().joints[static_cast<std::size_t>(j)];
    k.compliant[j] = jc.compliant;
    k.N[j] = jp.ratio;
    k.dJ[j] = jc.compliant ? jc.transferred_inertia : 0.0;
    k.Jm[j] = jp.rotor_inertia * jp.ratio * jp.ratio + k.dJ[j];
    k.K[j] = jc.compliant ? jc.stiffness : 0.0;
    k.D[j] = jc.compliant ? jc.damping : 0.0;
    k.Kt[j] = jp.torque_constant;
    k.R[j] = jp.resistance;
    k.L[j] = jp.inductance;
  }
  k.base = c.base.enabled;
  k.JB = c.base.inertia;
  k.KB = c.base.enabled ? c.base.stiffness : 0.0;
  k.DB = c.base.enabled ? c.base.damping : 0.0;
  k.width = c.coulomb_width;
  for (int j = 0; j < 2; ++j) {
    k.inv_Jm[j] = 1.0 / k.Jm[j];
    k.inv_L[j] = 1.0 / k.L[j];
  }
  k.inv_JB = 1.0 / k.JB;
  k.inv_width = 1.0 / k.width;
  return k;
}

//! tanh(x) for the smoothed Coulomb sign of the plant (eq. 18 with tanh, as friction_torque). The AD
//! types (Jacobian) use std::tanh; double uses (1 − e) / (1 + e), e = exp(−2|x|), one exp instead of
//! glibc's expm1-based tanh (absolute error below 2e-16; the result multiplies Fc), and ±1 without any
//! exp for |x| > 19.1, where tanh(x) rounds to ±1 in double (a rotor moving faster than 19 w).
//! (Profile of the fixed-step square task: tanh was 22 % of the time.)
template <typename T>
T smooth_sign(const T& x) {
  using std::tanh;
  return tanh(x);
}
template <>
double smooth_sign<double>(const double& x) {
  const double ax = std::abs(x);
  if (ax > 19.1) return std::copysign(1.0, x);
  const double e = std::exp(-2.0 * ax);
  return std::copysign((1.0 - e) / (1.0 + e), x);
}

//! x' = f(x, v, τ_ext), templated on the scalar so the Jacobian comes from forward-mode AD.
template <typename T>
Eigen::Matrix<T, kPlantStates, 1> rhs(const RhsConstants& k, const Eigen::Matrix<T, kPlantStates, 1>& x,
                                      const JointVec<>& v, const JointVec<>& tau_ext) {
  const T zero(0.0);
  const T w_base = k.base ? x(I::kVel + I::kBase) : zero;
  // Rotor coordinates: a rigid joint's rotor follows its link.
  const T rot0_v = k.compliant[0] ? x(I::kVel + I::kRotor0) : x(I::kVel + I::kLink0);
  const T rot1_v = k.compliant[1] ? x(I::kVel + I::kRotor1) : x(I::kVel + I::kLink1);
  // Rotor rates relative to their stators, link side (motor side = N times this).
  JointVec<T> rotor_rel;
  rotor_rel << rot0_v - w_base, rot1_v;
  JointVec<T> u;  // motor torque minus friction, link side [N·m]
  for (int j = 0; j < 2; ++j) {
    // Friction of eq. (18), motor side, as friction_torque() with the tanh sign: Bv qd + Fc tanh(qd / w).
    const T qd = T(k.model->ratio()(j)) * rotor_rel(j);
    const T fr = T(k.model->viscous()(j)) * qd + T(k.model->coulomb()(j)) * smooth_sign<T>(qd * T(k.inv_width));
    u(j) = T(k.N[j]) * (T(k.Kt[j]) * x(I::kCurrent + j) - fr);
  }
  // Transmission torques, Fig. 6.
  T ts0 = zero, ts1 = zero;
  if (k.compliant[0])
    ts0 = T(k.K[0]) * (x(I::kRotor0) - x(I::kLink0)) +
          T(k.D[0]) * (x(I::kVel + I::kRotor0) - x(I::kVel + I::kLink0));
  if (k.compliant[1])
    ts1 = T(k.K[1]) * (x(I::kRotor1) - x(I::kLink1)) +
          T(k.D[1]) * (x(I::kVel + I::kRotor1) - x(I::kVel + I::kLink1));
  // Coupled arm on (α0, θ2), eqs. (11)-(16).
  JointVec<T> qa, va;
  qa << x(I::kLink0), x(I::kLink1);
  va << x(I::kVel + I::kLink0), x(I::kVel + I::kLink1);
  JointMat<T> M = mass_matrix<T>(*k.model, qa);
  const JointVec<T> c = coriolis_torque<T>(*k.model, qa, va);
  JointVec<T> Q;
  Q(0) = (k.compliant[0] ? ts0 : u(0)) - c(0) + T(tau_ext(0));
  Q(1) = (k.compliant[1] ? ts1 : u(1)) - c(1) + T(tau_ext(1));
  if (!k.compliant[0]) M(0, 0) += T(k.Jm[0]);
  if (!k.compliant[1]) M(1, 1) += T(k.Jm[1]);
  M(0, 0) -= T(k.dJ[0]);
  M(1, 1) -= T(k.dJ[1]);
  const T inv_det = T(1) / (M(0, 0) * M(1, 1) - M(0, 1) * M(1, 0));
  const T acc0 = (M(1, 1) * Q(0) - M(0, 1) * Q(1)) * inv_det;
  const T acc1 = (M(0, 0) * Q(1) - M(1, 0) * Q(0)) * inv_det;

  Eigen::Matrix<T, kPlantStates, 1> dx;
  dx.setConstant(zero);
  for (int p = 0; p < 5; ++p) dx(p) = x(I::kVel + p);
  dx(I::kVel + I::kLink0) = acc0;
  dx(I::kVel + I::kLink1) = acc1;
  if (k.compliant[0]) {
    dx(I::kVel + I::kRotor0) = (u(0) - ts0) * T(k.inv_Jm[0]);
  } else {
    dx(I::kRotor0) = x(I::kVel + I::kLink0);
    dx(I::kVel + I::kRotor0) = acc0;
  }
  if (k.compliant[1]) {
    dx(I::kVel + I::kRotor1) = (u(1) - ts1) * T(k.inv_Jm[1]);
  } else {
    dx(I::kRotor1) = x(I::kVel + I::kLink1);
    dx(I::kVel + I::kRotor1) = acc1;
  }
  if (k.base) {
    dx(I::kVel + I::kBase) = (-T(k.KB) * x(I::kBase) - T(k.DB) * x(I::kVel + I::kBase) - u(0)) * T(k.inv_JB);
  } else {
    dx(I::kBase) = zero;
    dx(I::kVel + I::kBase) = zero;
  }
  // q-axis electrics: L di/dt = v - R i - Ke ω_motor, Ke = Kt (SI), ω_motor = N · rotor_rel.
  for (int j = 0; j < 2; ++j)
    dx(I::kCurrent + j) = (T(v(j)) - T(k.R[j]) * x(I::kCurrent + j) - T(k.Kt[j] * k.N[j]) * rotor_rel(j)) * T(k.inv_L[j]);
  return dx;
}

using Ad = Eigen::AutoDiffScalar<Eigen::Matrix<double, kPlantStates, 1>>;

PlantMatrix ad_jacobian(const RhsConstants& k, const PlantState& x, const JointVec<>& v, const JointVec<>& tau) {
  Eigen::Matrix<Ad, kPlantStates, 1> xa;
  for (int i = 0; i < kPlantStates; ++i) {
    xa(i).value() = x(i);
    xa(i).derivatives() = Eigen::Matrix<double, kPlantStates, 1>::Unit(i);
  }
  const Eigen::Matrix<Ad, kPlantStates, 1> f = rhs<Ad>(k, xa, v, tau);
  PlantMatrix J;
  for (int i = 0; i < kPlantStates; ++i) {
    if (f(i).derivatives().size() == kPlantStates) {
      J.row(i) = f(i).derivatives().transpose();
    } else {
      J.row(i).setZero();  // constant entry (no derivative vector)
    }
  }
  return J;
}

}  // namespace

// ---- SUNDIALS -----------------------------------------------------------------------------------

struct Plant::Impl {
  SUNContext ctx{nullptr};
  void* cvode{nullptr};
  void* arkode{nullptr};
  N_Vector y{nullptr};
  N_Vector abstol{nullptr};
  SUNMatrix J{nullptr};
  SUNLinearSolver LS{nullptr};
  RhsConstants k{};
  const JointVec<>* voltage{nullptr};
  const JointVec<>* tau_ext{nullptr};
  bool nonfinite_rhs{false};
  long last_steps{0}, last_rhs{0}, last_jac{0};

  ~Impl() {
    if (LS) SUNLinSolFree(LS);
    if (J) SUNMatDestroy(J);
    if (abstol) N_VDestroy(abstol);
    if (y) N_VDestroy(y);
    if (cvode) CVodeFree(&cvode);
    if (arkode) ARKStepFree(&arkode);
    if (rk4_table) ARKodeButcherTable_Free(rk4_table);
    if (ctx) SUNContext_Free(&ctx);
  }

  static int f(sunrealtype /*t*/, N_Vector yv, N_Vector ydot, void* ud) {
    auto* self = static_cast<Impl*>(ud);
    const Eigen::Map<const PlantState> x(N_VGetArrayPointer(yv));
    Eigen::Map<PlantState> dx(N_VGetArrayPointer(ydot));
    dx = rhs<double>(self->k, PlantState(x), *self->voltage, *self->tau_ext);
    if (!dx.allFinite()) {
      self->nonfinite_rhs = true;
      return -1;  // unrecoverable
    }
    return 0;
  }
  static int jac(sunrealtype /*t*/, N_Vector yv, N_Vector /*fy*/, SUNMatrix Jm, void* ud, N_Vector, N_Vector,
                 N_Vector) {
    auto* self = static_cast<Impl*>(ud);
    const Eigen::Map<const PlantState> x(N_VGetArrayPointer(yv));
    Eigen::Map<PlantMatrix>(SUNDenseMatrix_Data(Jm)) = ad_jacobian(self->k, PlantState(x), *self->voltage, *self->tau_ext);
    return 0;
  }

  ARKodeButcherTable rk4_table{nullptr};  // ArkodeRk4Fixed

  //! Restarts the integrator from y at time t.
  void restart(double t) {
    if (cvode) CVodeReInit(cvode, t, y);
    if (arkode) ARKStepReset(arkode, t, y);
  }
  //! Cumulative counters (CVodeReInit zeroes CVODE's counters; deltas are accumulated).
  void accumulate(PlantStats* st) {
    long steps = 0, nfe = 0, nfi = 0, nje = 0;
    if (!cvode && !arkode) return;  // FixedRk4 counts its own steps
    if (cvode) {
      CVodeGetNumSteps(cvode, &steps);
      CVodeGetNumRhsEvals(cvode, &nfe);
      CVodeGetNumJacEvals(cvode, &nje);
    } else {
      ARKStepGetNumSteps(arkode, &steps);
      ARKStepGetNumRhsEvals(arkode, &nfe, &nfi);
      if (LS) ARKStepGetNumJacEvals(arkode, &nje);
      nfe += nfi;
    }
    const auto add = [](long now, long* last, long* total) {
      *total += now >= *last ? now - *last : now;
      *last = now;
    };
    add(steps, &last_steps, &st->steps);
    add(nfe, &last_rhs, &st->rhs_evals);
    add(nje, &last_jac, &st->jac_evals);
  }
};

namespace {
void check_flag(int flag, const char* what) {
  if (flag < 0) throw std::runtime_error(std::string("SUNDIALS call ") + what + " failed with flag " + std::to_string(flag));
}
SimStatus map_cvode_flag(int flag, bool nonfinite_rhs) {
  if (flag >= 0) return SimStatus::Ok;
  if (nonfinite_rhs) return SimStatus::RhsFailure;
  switch (flag) {
    case CV_TOO_MUCH_WORK: return SimStatus::TooMuchWork;
    case CV_TOO_MUCH_ACC: return SimStatus::TooMuchAccuracy;
    case CV_ERR_FAILURE: return SimStatus::ErrorTestFailure;
    case CV_CONV_FAILURE:
    case CV_LSETUP_FAIL:
    case CV_LSOLVE_FAIL: return SimStatus::ConvergenceFailure;
    case CV_RHSFUNC_FAIL:
    case CV_UNREC_RHSFUNC_ERR:
    case CV_REPTD_RHSFUNC_ERR: return SimStatus::RhsFailure;
    default: return SimStatus::SolverError;
  }
}
SimStatus map_arkode_flag(int flag, bool nonfinite_rhs) {
  if (flag >= 0) return SimStatus::Ok;
  if (nonfinite_rhs) return SimStatus::RhsFailure;
  switch (flag) {
    case ARK_TOO_MUCH_WORK: return SimStatus::TooMuchWork;
    case ARK_TOO_MUCH_ACC: return SimStatus::TooMuchAccuracy;
    case ARK_ERR_FAILURE: return SimStatus::ErrorTestFailure;
    case ARK_CONV_FAILURE:
    case ARK_LSETUP_FAIL:
    case ARK_LSOLVE_FAIL: return SimStatus::ConvergenceFailure;
    case ARK_RHSFUNC_FAIL:
    case ARK_UNREC_RHSFUNC_ERR:
    case ARK_REPTD_RHSFUNC_ERR: return SimStatus::RhsFailure;
    default: return SimStatus::SolverError;
  }
}
}  // namespace

Plant::Plant(const ScaraModel& robot, const PlantConfig& config)
    : model_(plant_params(robot.params(), config)), config_(config), impl_(std::make_unique<Impl>()) {
  for (int j = 0; j < 2; ++j) {
    inductance_(j) = model_.params().joints[static_cast<std::size_t>(j)].inductance;
    const auto& jc = config_.joints[static_cast<std::size_t>(j)];
    const double Jm = model_.rotor_inertia()(j) + jc.transferred_inertia;
    if (jc.compliant && !(Jm > 0.0)) {
      std::ostringstream m;
      m << "PlantConfig.joints[" << j << "]: rotor_inertia + transferred_inertia = " << Jm
        << " is invalid: must be > 0 kg·m² for a compliant joint (or set compliant = false)";
      throw ConfigError(m.str());
    }
  }
  // The load side M(θ) - diag(ΔJ) must stay positive definite over the elbow range.
  {
    const double d0 = config_.joints[0].compliant ? config_.joints[0].transferred_inertia : 0.0;
    const double d1 = config_.joints[1].compliant ? config_.joints[1].transferred_inertia : 0.0;
    const auto& j1 = model_.params().joints[1];
    for (int g = 0; g <= 32; ++g) {
      const double th = j1.position_min + (j1.position_max - j1.position_min) * g / 32.0;
      JointMat<> M = mass_matrix<double>(model_, JointVec<>(0.0, th));
      M(0, 0) -= d0;
      M(1, 1) -= d1;
      if (!(M(0, 0) > 0.0 && M(1, 1) > 0.0 && M.determinant() > 0.0)) {
        std::ostringstream m;
        m << "PlantConfig.joints[].transferred_inertia = (" << d0 << ", " << d1
          << ") kg·m² is invalid: the load side M(θ) - diag(ΔJ) is not positive definite at θ2 = " << th
          << " rad (must be < the axis's own load inertia)";
        throw ConfigError(m.str());
      }
    }
  }
  rng_.seed(config_.noise_seed);
  Impl& s = *impl_;
  s.k = make_constants(model_, config_);
  s.voltage = &voltage_;
  s.tau_ext = &external_torque_;
  check_flag(SUNContext_Create(nullptr, &s.ctx), "SUNContext_Create");
  s.y = N_VNew_Serial(kPlantStates, s.ctx);
  s.abstol = N_VNew_Serial(kPlantStates, s.ctx);
  if (!s.y || !s.abstol) throw std::runtime_error("N_VNew_Serial failed");
  double* at = N_VGetArrayPointer(s.abstol);
  for (int i = 0; i < kPlantStates; ++i)
    at[i] = i < I::kVel ? config_.atol_position : (i < I::kCurrent ? config_.atol_velocity : config_.atol_current);
  N_VConst(0.0, s.y);
  // Auto keeps the implicit integrator ready for a tick at which the plant is stiff.
  const Integrator sundials = config_.integrator == Integrator::Auto ? Integrator::ArkodeDirk : config_.integrator;
  const bool implicit = sundials == Integrator::ArkodeDirk || sundials == Integrator::CvodeBdf;
  if (implicit) {
    s.J = SUNDenseMatrix(kPlantStates, kPlantStates, s.ctx);
    s.LS = SUNLinSol_Dense(s.y, s.J, s.ctx);
    if (!s.J || !s.LS) throw std::runtime_error("SUNDenseMatrix / SUNLinSol_Dense failed");
  }
  if (sundials == Integrator::FixedRk4) {
    // no SUNDIALS integrator: advance() steps x_ itself
  } else if (sundials == Integrator::CvodeBdf) {
    s.cvode = CVodeCreate(CV_BDF, s.ctx);
    if (!s.cvode) throw std::runtime_error("CVodeCreate failed");
    check_flag(CVodeInit(s.cvode, &Impl::f, 0.0, s.y), "CVodeInit");
    check_flag(CVodeSetUserData(s.cvode, &s), "CVodeSetUserData");
    check_flag(CVodeSVtolerances(s.cvode, config_.rtol, s.abstol), "CVodeSVtolerances");
    check_flag(CVodeSetMaxNumSteps(s.cvode, config_.max_steps_per_tick), "CVodeSetMaxNumSteps");
    check_flag(CVodeSetLinearSolver(s.cvode, s.LS, s.J), "CVodeSetLinearSolver");
    if (config_.analytic_jacobian) check_flag(CVodeSetJacFn(s.cvode, &Impl::jac), "CVodeSetJacFn");
  } else {
    s.arkode = implicit ? ARKStepCreate(nullptr, &Impl::f, 0.0, s.y, s.ctx)
                        : ARKStepCreate(&Impl::f, nullptr, 0.0, s.y, s.ctx);
    if (!s.arkode) throw std::runtime_error("ARKStepCreate failed");
    check_flag(ARKStepSetUserData(s.arkode, &s), "ARKStepSetUserData");
    check_flag(ARKStepSVtolerances(s.arkode, config_.rtol, s.abstol), "ARKStepSVtolerances");
    check_flag(ARKStepSetMaxNumSteps(s.arkode, config_.max_steps_per_tick), "ARKStepSetMaxNumSteps");
    if (implicit) {
      // ESDIRK 6-stage, order 4 (embedded 3), L-stable; measured against SDIRK_5_3_4,
      // ARK324/ARK436 DIRK, ESDIRK324/325: fewest steps and RHS calls per 50 µs tick.
      check_flag(ARKStepSetTableNum(s.arkode, ARKODE_ESDIRK436L2SA_6_3_4, ARKODE_ERK_NONE), "ARKStepSetTableNum");
      check_flag(ARKStepSetLinearSolver(s.arkode, s.LS, s.J), "ARKStepSetLinearSolver");
      if (config_.analytic_jacobian) check_flag(ARKStepSetJacFn(s.arkode, &Impl::jac), "ARKStepSetJacFn");
    } else if (sundials == Integrator::ArkodeRk4Fixed) {
      // Classical RK4: c = (0, 1/2, 1/2, 1), b = (1/6, 1/3, 1/3, 1/6), A row-major 4x4.
      const sunrealtype c[4] = {0.0, 0.5, 0.5, 1.0};
      const sunrealtype A[16] = {0, 0, 0, 0, 0.5, 0, 0, 0, 0, 0.5, 0, 0, 0, 0, 1.0, 0};
      const sunrealtype b[4] = {1.0 / 6.0, 1.0 / 3.0, 1.0 / 3.0, 1.0 / 6.0};
      s.rk4_table = ARKodeButcherTable_Create(4, 4, 0, const_cast<sunrealtype*>(c), const_cast<sunrealtype*>(A),
                                              const_cast<sunrealtype*>(b), nullptr);
      if (!s.rk4_table) throw std::runtime_error("ARKodeButcherTable_Create failed");
      check_flag(ARKStepSetTables(s.arkode, 4, 0, nullptr, s.rk4_table), "ARKStepSetTables");
      fixed_step_h_ = -1.0;  // set by the first advance() (ARKStepSetFixedStep needs the tick)
    } else {
      check_flag(ARKStepSetTableNum(s.arkode, ARKODE_DIRK_NONE, ARKODE_DORMAND_PRINCE_7_4_5), "ARKStepSetTableNum");
    }
  }
  // Stiffness check of Auto (Plant::spectral_radius).
  const auto& j1 = model_.params().joints[1];
  for (int g = 0; g <= 8; ++g) {
    const double th = j1.position_min + (j1.position_max - j1.position_min) * g / 8.0;
    const Eigen::VectorXcd ev = linearize(JointVec<>(0.0, th), true).A.eigenvalues();
    spectral_radius_ = std::max(spectral_radius_, ev.cwiseAbs().maxCoeff());
  }
  reset(JointVec<>::Zero());
}

Integrator Plant::integrator_for(double dt) const noexcept {
  if (config_.integrator != Integrator::Auto) return config_.integrator;
  const double h = dt / config_.fixed_substeps;
  return h * spectral_radius_ <= kFixedStepStiffnessLimit ? Integrator::FixedRk4 : Integrator::ArkodeDirk;
}

Plant::~Plant() = default;

void Plant::reset(const JointVec<>& q_link) {
  PlantState x = PlantState::Zero();
  x(I::kRotor0) = x(I::kLink0) = q_link(0);
  x(I::kRotor1) = x(I::kLink1) = q_link(1);
  set_state(x, 0.0);
  rng_.seed(config_.noise_seed);
  noise_.reset();
  stats_ = PlantStats{};
  impl_->last_steps = impl_->last_rhs = impl_->last_jac = 0;
  impl_->accumulate(&stats_);  // take the current counters as the base
  stats_ = PlantStats{};
}

void Plant::set_state(const PlantState& x, double t) {
  x_ = x;
  // Keep slaved coordinates consistent.
  if (!config_.joints[0].compliant) {
    x_(I::kRotor0) = x_(I::kLink0);
    x_(I::kVel + I::kRotor0) = x_(I::kVel + I::kLink0);
  }
  if (!config_.joints[1].compliant) {
    x_(I::kRotor1) = x_(I::kLink1);
    x_(I::kVel + I::kRotor1) = x_(I::kVel + I::kLink1);
  }
  if (!config_.base.enabled) x_(I::kBase) = x_(I::kVel + I::kBase) = 0.0;
  t_ = t;
  Eigen::Map<PlantState>(N_VGetArrayPointer(impl_->y)) = x_;
  impl_->restart(t_);
  sundials_stale_ = false;
}

SimStatus Plant::advance(const JointVec<>& voltage, double dt) {
  if (!voltage.allFinite() || !external_torque_.allFinite() || !std::isfinite(dt)) return SimStatus::NonFiniteInput;
  if (!(dt > 0.0)) return SimStatus::Ok;
  voltage_ = voltage;
  Impl& s = *impl_;
  const double t_end = t_ + dt;
  Eigen::Map<PlantState> y(N_VGetArrayPointer(s.y));
  if (integrator_for(dt) == Integrator::FixedRk4) {
    // Classical RK4 (fixed step, voltage held): x' = f(x, v, τ_ext) from the same right-hand side.
    const int n = config_.fixed_substeps;
    const double h = dt / n;
    PlantState x = x_;
    for (int i = 0; i < n; ++i) {
      const PlantState k1 = rhs<double>(s.k, x, voltage_, external_torque_);
      const PlantState k2 = rhs<double>(s.k, PlantState(x + (0.5 * h) * k1), voltage_, external_torque_);
      const PlantState k3 = rhs<double>(s.k, PlantState(x + (0.5 * h) * k2), voltage_, external_torque_);
      const PlantState k4 = rhs<double>(s.k, PlantState(x + h * k3), voltage_, external_torque_);
      x += (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4);
    }
    ++stats_.ticks;
    stats_.steps += n;
    stats_.rhs_evals += 4L * n;
    if (!x.allFinite()) {
      ++stats_.failures;
      return SimStatus::RhsFailure;  // state left at the last good one
    }
    x_ = x;
    t_ = t_end;
    sundials_stale_ = true;
    return SimStatus::Ok;
  }
  if (config_.reinit_every_tick || sundials_stale_) {
    y = x_;
    s.restart(t_);
    sundials_stale_ = false;
  }
  if (config_.integrator == Integrator::ArkodeRk4Fixed && dt / config_.fixed_substeps != fixed_step_h_) {
    fixed_step_h_ = dt / config_.fixed_substeps;
    ARKStepSetFixedStep(s.arkode, fixed_step_h_);
  }
  s.nonfinite_rhs = false;
  sunrealtype tret = t_;
  int flag = 0;
  SimStatus status = SimStatus::Ok;
  if (s.cvode) {
    CVodeSetStopTime(s.cvode, t_end);
    flag = CVode(s.cvode, t_end, s.y, &tret, CV_NORMAL);
    status = map_cvode_flag(flag, s.nonfinite_rhs);
  } else {
    ARKStepSetStopTime(s.arkode, t_end);
    flag = ARKStepEvolve(s.arkode, t_end, s.y, &tret, ARK_NORMAL);
    status = map_arkode_flag(flag, s.nonfinite_rhs);
  }
  ++stats_.ticks;
  s.accumulate(&stats_);
  if (status == SimStatus::Ok && !y.allFinite()) status = SimStatus::RhsFailure;
  if (status != SimStatus::Ok) {
    // Keep the last good state; restart the integrator from it.
    ++stats_.failures;
    y = x_;
    s.restart(t_);
    return status;
  }
  x_ = y;
  t_ = t_end;
  return SimStatus::Ok;
}

PlantMeasurement Plant::measure() {
  PlantMeasurement m;
  const JointVec<> qm = motor_position();
  for (int j = 0; j < 2; ++j) {
    const double q_motor = model_.ratio()(j) * qm(j);  // motor shaft angle [rad]
    const double cpr = static_cast<double>(config_.encoder_counts_per_rev[static_cast<std::size_t>(j)]);
    m.encoder_counts[static_cast<std::size_t>(j)] = static_cast<std::int64_t>(std::floor(q_motor / kTwoPi * cpr));
    double i = x_(I::kCurrent + j) + config_.current_offset(j);
    if (config_.current_noise_std > 0.0) i += config_.current_noise_std * noise_(rng_);
    m.current(j) = i;
  }
  return m;
}

JointVec<> Plant::motor_position() const noexcept {
  return JointVec<>(x_(I::kRotor0) - x_(I::kBase), x_(I::kRotor1));
}
JointVec<> Plant::motor_velocity() const noexcept {
  return JointVec<>(x_(I::kVel + I::kRotor0) - x_(I::kVel + I::kBase), x_(I::kVel + I::kRotor1));
}
JointVec<> Plant::link_position() const noexcept {
  return JointVec<>(x_(I::kLink0) - x_(I::kBase), x_(I::kLink1));
}
JointVec<> Plant::link_velocity() const noexcept {
  return JointVec<>(x_(I::kVel + I::kLink0) - x_(I::kVel + I::kBase), x_(I::kVel + I::kLink1));
}
JointVec<> Plant::current() const noexcept { return JointVec<>(x_(I::kCurrent), x_(I::kCurrent + 1)); }

PlantState Plant::derivative(const PlantState& x, const JointVec<>& voltage, const JointVec<>& tau) const {
  return rhs<double>(impl_->k, x, voltage, tau);
}

PlantMatrix Plant::jacobian(const PlantState& x, const JointVec<>& voltage) const {
  return ad_jacobian(impl_->k, x, voltage, external_torque_);
}

double Plant::energy(const PlantState& x) const {
  const RhsConstants& k = impl_->k;
  JointVec<> qa(x(I::kLink0), x(I::kLink1)), va(x(I::kVel + I::kLink0), x(I::kVel + I::kLink1));
  JointMat<> M = mass_matrix<double>(model_, qa);
  if (!k.compliant[0]) M(0, 0) += k.Jm[0];
  if (!k.compliant[1]) M(1, 1) += k.Jm[1];
  M(0, 0) -= k.dJ[0];
  M(1, 1) -= k.dJ[1];
  double E = 0.5 * va.dot(M * va);
  if (k.compliant[0]) {
    E += 0.5 * k.Jm[0] * std::pow(x(I::kVel + I::kRotor0), 2) + 0.5 * k.K[0] * std::pow(x(I::kRotor0) - x(I::kLink0), 2);
  }
  if (k.compliant[1]) {
    E += 0.5 * k.Jm[1] * std::pow(x(I::kVel + I::kRotor1), 2) + 0.5 * k.K[1] * std::pow(x(I::kRotor1) - x(I::kLink1), 2);
  }
  if (k.base) E += 0.5 * k.JB * std::pow(x(I::kVel + I::kBase), 2) + 0.5 * k.KB * std::pow(x(I::kBase), 2);
  for (int j = 0; j < 2; ++j) E += 0.5 * k.L[j] * std::pow(x(I::kCurrent + j), 2);
  return E;
}

double Plant::dissipation(const PlantState& x) const {
  const RhsConstants& k = impl_->k;
  const double wb = k.base ? x(I::kVel + I::kBase) : 0.0;
  const double r0 = k.compliant[0] ? x(I::kVel + I::kRotor0) : x(I::kVel + I::kLink0);
  const double r1 = k.compliant[1] ? x(I::kVel + I::kRotor1) : x(I::kVel + I::kLink1);
  const JointVec<> rel(r0 - wb, r1);
  const JointVec<> fr = friction_torque<double>(model_, rel, k.width);
  double P = 0.0;
  for (int j = 0; j < 2; ++j) {
    P += k.R[j] * std::pow(x(I::kCurrent + j), 2);
    P += k.N[j] * fr(j) * rel(j);
  }
  if (k.compliant[0]) P += k.D[0] * std::pow(x(I::kVel + I::kRotor0) - x(I::kVel + I::kLink0), 2);
  if (k.compliant[1]) P += k.D[1] * std::pow(x(I::kVel + I::kRotor1) - x(I::kVel + I::kLink1), 2);
  P += k.DB * wb * wb;
  return P;
}

PlantLinearization Plant::linearize(const JointVec<>& q_link, bool include_coulomb) const {
  PlantState x = PlantState::Zero();
  x(I::kRotor0) = x(I::kLink0) = q_link(0);
  x(I::kRotor1) = x(I::kLink1) = q_link(1);
  PlantLinearization lin;
  RobotParams no_coulomb = model_.params();
  for (auto& j : no_coulomb.joints) j.coulomb = 0.0;
  const ScaraModel lin_model(no_coulomb);
  RhsConstants k = impl_->k;
  if (!include_coulomb) k.model = &lin_model;
  lin.A = ad_jacobian(k, x, JointVec<>::Zero(), JointVec<>::Zero());
  for (int j = 0; j < 2; ++j) lin.B(I::kCurrent + j, j) = 1.0 / inductance_(j);
  // Undamped modes: acceleration = -Kp p  ->  ω² = eigenvalues of Kp (mechanical block only).
  const Eigen::Matrix<double, 5, 5> Kp = -lin.A.block<5, 5>(I::kVel, 0);
  const Eigen::VectorXcd ev = Kp.eigenvalues();
  std::vector<double> f;
  for (int i = 0; i < ev.size(); ++i) {
    const double w2 = ev(i).real();
    if (w2 > std::pow(kTwoPi * 0.1, 2)) f.push_back(std::sqrt(w2) / kTwoPi);
  }
  std::sort(f.begin(), f.end());
  lin.mode_frequencies = Eigen::Map<Eigen::VectorXd>(f.data(), static_cast<Eigen::Index>(f.size()));
  return lin;
}

}  // namespace ddscara::sim
