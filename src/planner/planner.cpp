// Ipopt TNLP for the Hermite-Simpson minimum-copper-loss problem, and the Planner around it.
#include <ddscara/planner/planner.hpp>

#include <ddscara/core/copper_loss.hpp>
#include <ddscara/core/dynamics.hpp>
#include <ddscara/core/kinematics.hpp>
#include <ddscara/core/scurve.hpp>
#include <ddscara/planner/hermite_simpson.hpp>

#include <Eigen/LU>

#include <dmumps_c.h>

#include <IpIpoptApplication.hpp>
#include <IpJournalist.hpp>
#include <IpSolveStatistics.hpp>
#include <IpTNLP.hpp>

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cmath>
#include <mutex>
#include <optional>
#include <sstream>

namespace ddscara::planner {
namespace {

constexpr int kV = HermiteSimpson::kVarsPerPoint;

[[noreturn]] void fail(const std::string& field, double value, const std::string& limit) {
  std::ostringstream m;
  m.precision(12);
  m << "planner: " << field << " = " << value << " is invalid: must be " << limit;
  throw ConfigError(m.str());
}

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

// Debian's sequential MUMPS (behind Ipopt 3.11) keeps global Fortran state: two MUMPS calls in two
// threads crash (dmumps_reorder_tree_). Every call that can reach MUMPS - Ipopt's OptimizeTNLP /
// ReOptimizeTNLP (which create, analyse, factor and free MUMPS instances), the release of an
// IpoptApplication (its MUMPS instance is freed then) and the inertia check of the Newton-KKT path -
// runs under this one process-wide lock. Everything else (problem setup, the banded Newton-KKT
// iterations, result assembly) runs in parallel.
std::mutex& mumps_mutex() {
  static std::mutex m;
  return m;
}

std::string fmt(double v) {
  std::ostringstream o;
  o.precision(6);
  o << v;
  return o.str();
}

// ---- the TNLP --------------------------------------------------------------------------------
class PtpNlp final : public Ipopt::TNLP {
 public:
  using Index = Ipopt::Index;
  using Number = Ipopt::Number;

  std::optional<HermiteSimpson> tr;
  std::vector<double> x_l, x_u, z0, zl0, zu0, lam0;
  bool warm{false};
  // Final iterate.
  std::vector<double> z, zl, zu, lam;
  double obj{0.0};
  bool finalized{false};

  bool get_nlp_info(Index& n, Index& m, Index& nnz_jac_g, Index& nnz_h_lag, IndexStyleEnum& index_style) override {
    n = tr->num_vars();
    m = tr->num_constraints();
    nnz_jac_g = tr->jacobian_nnz();
    nnz_h_lag = tr->hessian_nnz();
    index_style = TNLP::C_STYLE;
    return true;
  }
  bool get_bounds_info(Index n, Number* xl, Number* xu, Index m, Number* gl, Number* gu) override {
    std::copy(x_l.begin(), x_l.begin() + n, xl);
    std::copy(x_u.begin(), x_u.begin() + n, xu);
    (void)m;
    tr->constraint_bounds(gl, gu);  // defects = 0; limit rows (current rate, RMS) as inequalities
    return true;
  }
  bool get_starting_point(Index n, bool init_x, Number* x, bool init_z, Number* z_L, Number* z_U, Index m,
                          bool init_lambda, Number* lambda) override {
    if (init_x) std::copy(z0.begin(), z0.begin() + n, x);
    if (init_z) {
      if (!warm || zl0.size() != static_cast<std::size_t>(n)) return false;
      std::copy(zl0.begin(), zl0.end(), z_L);
      std::copy(zu0.begin(), zu0.end(), z_U);
    }
    if (init_lambda) {
      if (!warm || lam0.size() != static_cast<std::size_t>(m)) return false;
      std::copy(lam0.begin(), lam0.end(), lambda);
    }
    return true;
  }
  bool eval_f(Index, const Number* x, bool, Number& f) override {
    f = tr->objective(x);
    return std::isfinite(f);
  }
  bool eval_grad_f(Index, const Number* x, bool, Number* g) override {
    tr->objective_gradient(x, g);
    return true;
  }
  bool eval_g(Index, const Number* x, bool, Index, Number* g) override {
    tr->constraints(x, g);
    return true;
  }
  bool eval_jac_g(Index, const Number* x, bool, Index, Index, Index* iRow, Index* jCol, Number* values) override {
    if (values == nullptr) {
      tr->jacobian_structure(iRow, jCol);
    } else {
      tr->jacobian_values(x, values);
    }
    return true;
  }
  bool eval_h(Index, const Number* x, bool, Number obj_factor, Index, const Number* lambda, bool, Index,
              Index* iRow, Index* jCol, Number* values) override {
    if (values == nullptr) {
      tr->hessian_structure(iRow, jCol);
    } else {
      tr->hessian_values(x, obj_factor, lambda, values);
    }
    return true;
  }
  void finalize_solution(Ipopt::SolverReturn, Index n, const Number* x, const Number* z_L, const Number* z_U,
                         Index m, const Number*, const Number* lambda, Number obj_value, const Ipopt::IpoptData*,
                         Ipopt::IpoptCalculatedQuantities*) override {
    z.assign(x, x + n);
    zl.assign(z_L, z_L + n);
    zu.assign(z_U, z_U + n);
    lam.assign(lambda, lambda + m);
    obj = obj_value;
    finalized = true;
  }
};

PlanStatus map_status(Ipopt::ApplicationReturnStatus s) {
  using A = Ipopt::ApplicationReturnStatus;
  switch (s) {
    case A::Solve_Succeeded: return PlanStatus::Solved;
    case A::Solved_To_Acceptable_Level: return PlanStatus::SolvedAcceptable;
    case A::Infeasible_Problem_Detected: return PlanStatus::Infeasible;
    case A::Maximum_Iterations_Exceeded: return PlanStatus::MaxIterations;
    case A::Maximum_CpuTime_Exceeded: return PlanStatus::Timeout;
    case A::Search_Direction_Becomes_Too_Small:
    case A::Diverging_Iterates:
    case A::Restoration_Failed:
    case A::Error_In_Step_Computation: return PlanStatus::NumericalFailure;
    case A::Invalid_Number_Detected: return PlanStatus::NanDetected;
    case A::Invalid_Option: return PlanStatus::InvalidOption;
    default: return PlanStatus::InternalError;
  }
}

const char* ipopt_name(Ipopt::ApplicationReturnStatus s) {
  using A = Ipopt::ApplicationReturnStatus;
  switch (s) {
    case A::Solve_Succeeded: return "Solve_Succeeded";
    case A::Solved_To_Acceptable_Level: return "Solved_To_Acceptable_Level";
    case A::Infeasible_Problem_Detected: return "Infeasible_Problem_Detected";
    case A::Search_Direction_Becomes_Too_Small: return "Search_Direction_Becomes_Too_Small";
    case A::Diverging_Iterates: return "Diverging_Iterates";
    case A::User_Requested_Stop: return "User_Requested_Stop";
    case A::Feasible_Point_Found: return "Feasible_Point_Found";
    case A::Maximum_Iterations_Exceeded: return "Maximum_Iterations_Exceeded";
    case A::Restoration_Failed: return "Restoration_Failed";
    case A::Error_In_Step_Computation: return "Error_In_Step_Computation";
    case A::Maximum_CpuTime_Exceeded: return "Maximum_CpuTime_Exceeded";
    case A::Not_Enough_Degrees_Of_Freedom: return "Not_Enough_Degrees_Of_Freedom";
    case A::Invalid_Problem_Definition: return "Invalid_Problem_Definition";
    case A::Invalid_Option: return "Invalid_Option";
    case A::Invalid_Number_Detected: return "Invalid_Number_Detected";
    case A::Unrecoverable_Exception: return "Unrecoverable_Exception";
    case A::NonIpopt_Exception_Thrown: return "NonIpopt_Exception_Thrown";
    case A::Insufficient_Memory: return "Insufficient_Memory";
    case A::Internal_Error: return "Internal_Error";
  }
  return "unknown";
}

CollocationPoints points_from_z(const std::vector<double>& z, int n) {
  CollocationPoints P;
  P.x_knot.resize(n + 1, 4);
  P.u_knot.resize(n + 1, 2);
  P.x_mid.resize(n, 4);
  P.u_mid.resize(n, 2);
  for (int p = 0; p < 2 * n + 1; ++p) {
    const double* x = z.data() + kV * p;
    const int k = p / 2;
    if (p % 2 == 0) {
      for (int j = 0; j < 4; ++j) P.x_knot(k, j) = x[j];
      for (int j = 0; j < 2; ++j) P.u_knot(k, j) = x[4 + j];
    } else {
      for (int j = 0; j < 4; ++j) P.x_mid(k, j) = x[j];
      for (int j = 0; j < 2; ++j) P.u_mid(k, j) = x[4 + j];
    }
  }
  return P;
}

std::vector<double> z_from_points(const CollocationPoints& P) {
  const int n = P.segments();
  std::vector<double> z(static_cast<std::size_t>(kV * (2 * n + 1)));
  for (int p = 0; p < 2 * n + 1; ++p) {
    double* x = z.data() + kV * p;
    const int k = p / 2;
    for (int j = 0; j < 4; ++j) x[j] = p % 2 == 0 ? P.x_knot(k, j) : P.x_mid(k, j);
    for (int j = 0; j < 2; ++j) x[4 + j] = p % 2 == 0 ? P.u_knot(k, j) : P.u_mid(k, j);
  }
  return z;
}

// Banded LU with partial pivoting, in LAPACK's dgbtrf storage (column j holds rows j - kl - ku .. j + kl
// at ab[kl + ku + i - j + ldab j], ldab = 2 kl + ku + 1, the top kl rows for fill-in; ipiv 0-based).
// Written out instead of calling LAPACK: at this bandwidth (~25) dgbtrf runs its unblocked dgbtf2,
// whose per-column BLAS calls (dger, idamax, dswap) cost more than the arithmetic (perf: 40 % of a warm
// re-solve). Returns false for an exactly singular pivot.
bool band_lu(int n, int kl, int ku, double* ab, int ldab, int* ipiv) noexcept {
  const int kv = kl + ku;
  auto at = [&](int i, int j) -> double& {
    return ab[static_cast<std::size_t>(kv + i - j) + static_cast<std::size_t>(ldab) * static_cast<std::size_t>(j)];
  };
  int ju = 0;  // last column touched by the row interchanges so far
  for (int j = 0; j < n; ++j) {
    const int km = std::min(kl, n - 1 - j);
    int p = j;
    double best = std::abs(at(j, j));
    for (int i = j + 1; i <= j + km; ++i)
      if (std::abs(at(i, j)) > best) {
        best = std::abs(at(i, j));
        p = i;
      }
    ipiv[j] = p;
    if (best == 0.0) return false;
    ju = std::max(ju, std::min(p + ku, n - 1));
    if (p != j)
      for (int c = j; c <= ju; ++c) std::swap(at(p, c), at(j, c));
    const double inv = 1.0 / at(j, j);
    double* lcol = &at(j + 1, j);  // contiguous: rows j+1 .. j+km of column j
    for (int i = 0; i < km; ++i) lcol[i] *= inv;
    for (int c = j + 1; c <= ju; ++c) {
      const double t = at(j, c);
      if (t == 0.0) continue;
      double* col = &at(j + 1, c);
      for (int i = 0; i < km; ++i) col[i] -= lcol[i] * t;
    }
  }
  return true;
}

// Solves A x = b in place with band_lu's factors.
void band_solve(int n, int kl, int ku, const double* ab, int ldab, const int* ipiv, double* b) noexcept {
  const int kv = kl + ku;
  auto at = [&](int i, int j) {
    return ab[static_cast<std::size_t>(kv + i - j) + static_cast<std::size_t>(ldab) * static_cast<std::size_t>(j)];
  };
  for (int j = 0; j < n; ++j) {
    const int km = std::min(kl, n - 1 - j);
    if (ipiv[j] != j) std::swap(b[j], b[ipiv[j]]);
    const double t = b[j];
    if (t != 0.0)
      for (int i = j + 1; i <= j + km; ++i) b[i] -= at(i, j) * t;
  }
  for (int j = n - 1; j >= 0; --j) {
    b[j] /= at(j, j);
    const double t = b[j];
    if (t != 0.0)
      for (int i = std::max(0, j - kv); i < j; ++i) b[i] -= at(i, j) * t;
  }
}

// A plan for a longer (or shorter) time stretched to tm_new: the same path at the same fraction of
// the move, rates x s, accelerations x s² (s = plan.tm / tm_new), torques from the inverse dynamics
// (eqs. 21-22). The continuation of the second start and the min_motion_time search start from it.
std::vector<double> stretched(const ScaraModel& model, const PlanResult& plan, double tm_new, double width) {
  const double s = plan.tm / tm_new;
  std::vector<double> z = z_from_points(plan.points);
  for (std::size_t p = 0; p < z.size() / kV; ++p) {
    double* zp = z.data() + kV * p;
    const JointVec<> q(zp[0], zp[1]), v(zp[2], zp[3]), tau(zp[4], zp[5]);
    const JointVec<> a = forward_dynamics<double>(model, q, v, tau, width);
    const JointVec<> v2 = s * v;
    const JointVec<> tau2 = motor_torque<double>(model, q, v2, JointVec<>(s * s * a), width);
    for (int i = 0; i < 2; ++i) {
      zp[2 + i] = v2(i);
      zp[4 + i] = tau2(i);
    }
  }
  return z;
}

}  // namespace

// ---- options ---------------------------------------------------------------------------------
void PlanOptions::validate() const {
  if (segments < 2) fail("segments", segments, ">= 2");
  if (segments > 100000) fail("segments", segments, "<= 100000");
  if (!(std::isfinite(coulomb_width) && coulomb_width > 0.0))
    fail("coulomb_width", coulomb_width, "> 0 rad/s (motor side)");
  if (!(std::isfinite(state_box_factor) && state_box_factor >= 1.0))
    fail("state_box_factor", state_box_factor, ">= 1 (eq. 31 uses 2)");
  if (!(std::isfinite(tol) && tol > 0.0)) fail("tol", tol, "> 0");
  if (!(std::isfinite(constr_viol_tol) && constr_viol_tol > 0.0)) fail("constr_viol_tol", constr_viol_tol, "> 0");
  if (max_iter < 0) fail("max_iter", max_iter, ">= 0");
  if (!(max_cpu_time > 0.0)) fail("max_cpu_time", max_cpu_time, "> 0 s");
  if (print_level < 0 || print_level > 12) fail("print_level", print_level, "in [0, 12]");
  // Ipopt compares option values case-insensitively ("MA97" selects ma97, which aborts the process):
  // compare the same way, against the one solver this build has.
  if (lower(linear_solver) != "mumps")
    throw ConfigError("planner: linear_solver = \"" + linear_solver +
                      "\" is invalid: must be \"mumps\" (the only linear solver in this Ipopt build)");
  if (hessian_approximation != "exact" && hessian_approximation != "limited-memory")
    throw ConfigError("planner: hessian_approximation = \"" + hessian_approximation +
                      "\" is invalid: must be \"exact\" or \"limited-memory\"");
  if (derivative_test != "none" && derivative_test != "first-order" && derivative_test != "second-order" &&
      derivative_test != "only-second-order")
    throw ConfigError("planner: derivative_test = \"" + derivative_test +
                      "\" is invalid: must be none, first-order, second-order or only-second-order");
  if (cold_newton_max_iter < 1 || cold_newton_max_iter > 50)
    fail("cold_newton_max_iter", cold_newton_max_iter, "in [1, 50]");
  if (warm_newton_max_iter < 1 || warm_newton_max_iter > 50)
    fail("warm_newton_max_iter", warm_newton_max_iter, "in [1, 50]");
  if (!(std::isfinite(infeasible_precheck_factor) && infeasible_precheck_factor >= 0.0 &&
        infeasible_precheck_factor <= 1.0))
    fail("infeasible_precheck_factor", infeasible_precheck_factor, "in [0, 1] (0 disables the pre-check)");
  if (std::isnan(max_current_rate) || max_current_rate < 0.0)
    fail("max_current_rate", max_current_rate, ">= 0 A/s (0 or inf: off)");
  if (!(std::isfinite(duty_cycle_rest) && duty_cycle_rest >= 0.0 && duty_cycle_rest <= 3600.0))
    fail("duty_cycle_rest", duty_cycle_rest, "in [0, 3600] s");
  for (const auto& [k, v] : ipopt_string_options) {
    if (lower(k) == "linear_solver" && lower(v) != "mumps")
      throw ConfigError("planner: ipopt_string_options[linear_solver] = \"" + v +
                        "\" is invalid: must be \"mumps\" (the only linear solver in this Ipopt build)");
  }
  for (const auto& [k, v] : ipopt_num_options)
    if (!std::isfinite(v)) fail("ipopt_num_options[" + k + "]", v, "finite");
}

// ---- results ---------------------------------------------------------------------------------
std::vector<double> PlanResult::times() const {
  std::vector<double> t(static_cast<std::size_t>(2 * segments + 1));
  for (std::size_t p = 0; p < t.size(); ++p) t[p] = 0.5 * tm / segments * static_cast<double>(p);
  return t;
}

CollocationTrajectory PlanResult::trajectory(const ScaraModel& model) const {
  const int n = points.segments();
  CollocationTrajectory::ControlMatrix a(n + 1, 2);
  for (int k = 0; k <= n; ++k) {
    const JointVec<> q = points.x_knot.row(k).head<2>().transpose();
    const JointVec<> v = points.x_knot.row(k).tail<2>().transpose();
    const JointVec<> u = points.u_knot.row(k).transpose();
    a.row(k) = forward_dynamics<double>(model, q, v, u, coulomb_width).transpose();
  }
  return CollocationTrajectory(tm, points.x_knot, a, points.u_knot, points.u_mid);
}

double estimate_min_motion_time(const ScaraModel& model, const JointVec<>& q_start, const JointVec<>& q_end) {
  for (int i = 0; i < 2; ++i) {
    if (!std::isfinite(q_start(i))) fail("q_start[" + std::to_string(i) + "]", q_start(i), "finite");
    if (!std::isfinite(q_end(i))) fail("q_end[" + std::to_string(i) + "]", q_end(i), "finite");
  }
  const JointVec<> d = (q_end - q_start).cwiseAbs();
  JointVec<> amax = JointVec<>::Constant(std::numeric_limits<double>::infinity());
  // a_max,i(θ2) = Σ_j |(A^-1)_ij N_j| τmax_j; take the largest over a grid of θ2 between the ends
  // (optimistic: the estimate must not exceed the true minimum by much).
  JointVec<> best = JointVec<>::Zero();
  const int samples = 16;
  for (int s = 0; s <= samples; ++s) {
    const double th2 = q_start(1) + (q_end(1) - q_start(1)) * s / samples;
    const JointMat<> A = reflected_mass_matrix<double>(model, JointVec<>(0.0, th2));
    const JointMat<> Ai = A.inverse();
    for (int i = 0; i < 2; ++i) {
      double a = 0.0;
      for (int j = 0; j < 2; ++j) a += std::abs(Ai(i, j) * model.ratio()(j)) * model.torque_limit()(j);
      best(i) = std::max(best(i), a);
    }
  }
  amax = best;
  double t = 0.0;
  for (int i = 0; i < 2; ++i) t = std::max(t, 2.0 * std::sqrt(d(i) / amax(i)));
  return t;
}

// ---- planner ---------------------------------------------------------------------------------
struct Planner::Impl {
  ScaraModel model;
  PlanOptions opt;
  Ipopt::SmartPtr<Ipopt::IpoptApplication> app;
  Ipopt::SmartPtr<PtpNlp> nlp;
  std::ostringstream journal_text;
  bool optimized_once{false};
  std::vector<char> fixed_signature;  // which variables were fixed in the last solve
  bool last_warm{false};

  // The application owns a MUMPS instance once it has solved: free it under the lock.
  ~Impl() {
    const std::lock_guard<std::mutex> lock(mumps_mutex());
    app = nullptr;
  }
  Impl(const Impl&) = delete;
  Impl& operator=(const Impl&) = delete;

  Impl(const ScaraModel& m, PlanOptions o) : model(m), opt(std::move(o)) {
    opt.validate();
    app = IpoptApplicationFactory();
    auto& O = *app->Options();
    O.SetStringValue("sb", "yes");
    O.SetIntegerValue("print_level", opt.print_level);
    O.SetNumericValue("tol", opt.tol);
    O.SetNumericValue("constr_viol_tol", opt.constr_viol_tol);
    O.SetIntegerValue("max_iter", opt.max_iter);
    O.SetNumericValue("max_cpu_time", opt.max_cpu_time);
    O.SetStringValue("linear_solver", opt.linear_solver);
    O.SetStringValue("hessian_approximation", opt.hessian_approximation);
    if (opt.derivative_test != "none") {
      O.SetStringValue("derivative_test", opt.derivative_test);
      O.SetNumericValue("derivative_test_perturbation", 1e-7);
      O.SetNumericValue("derivative_test_tol", 1e-5);
      Ipopt::SmartPtr<Ipopt::StreamJournal> j = new Ipopt::StreamJournal("ddscara_capture", Ipopt::J_WARNING);
      j->SetOutputStream(&journal_text);
      j->SetPrintLevel(Ipopt::J_DBG, Ipopt::J_NONE);
      app->Jnlst()->AddJournal(Ipopt::GetRawPtr(j));
    }
    // Ipopt returns false for an unknown option or a value out of its range: say which one.
    for (const auto& [k, v] : opt.ipopt_string_options)
      if (!O.SetStringValue(k, v, true, true))
        throw ConfigError("planner: ipopt_string_options[" + k + "] = \"" + v +
                          "\" is invalid: not an option of this Ipopt build or not one of its values");
    for (const auto& [k, v] : opt.ipopt_int_options)
      if (!O.SetIntegerValue(k, v, true, true))
        fail("ipopt_int_options[" + k + "]", v, "an integer option of this Ipopt build, within its range");
    for (const auto& [k, v] : opt.ipopt_num_options)
      if (!O.SetNumericValue(k, v, true, true))
        fail("ipopt_num_options[" + k + "]", v, "a numeric option of this Ipopt build, within its range");
    const Ipopt::ApplicationReturnStatus s = app->Initialize();
    if (s != Ipopt::Solve_Succeeded)
      throw ConfigError(std::string("planner: Ipopt rejected the options (") + ipopt_name(s) + ")");
    nlp = new PtpNlp();
  }

  void check_endpoints(const JointVec<>& q0, const JointVec<>& q1, double tm) const {
    if (!(std::isfinite(tm) && tm > 0.0)) fail("tm", tm, "> 0 s and finite");
    for (int i = 0; i < 2; ++i) {
      const JointParams& j = model.params().joints[static_cast<std::size_t>(i)];
      const std::string lim = "in the joint limits [" + fmt(j.position_min) + ", " + fmt(j.position_max) + "] rad";
      if (!std::isfinite(q0(i))) fail("q_start[" + std::to_string(i) + "]", q0(i), "finite");
      if (!std::isfinite(q1(i))) fail("q_end[" + std::to_string(i) + "]", q1(i), "finite");
      if (opt.joint_limits && (q0(i) < j.position_min || q0(i) > j.position_max))
        fail("q_start[" + std::to_string(i) + "]", q0(i), lim);
      if (opt.joint_limits && (q1(i) < j.position_min || q1(i) > j.position_max))
        fail("q_end[" + std::to_string(i) + "]", q1(i), lim);
    }
  }

  // Bounds: eq. (30) by fixing the end states, (31) box (∩ joint limits), (32) torque box.
  void set_bounds(const JointVec<>& q0, const JointVec<>& q1) {
    const int n = nlp->tr->num_vars();
    const int np = nlp->tr->num_points();
    nlp->x_l.assign(static_cast<std::size_t>(n), 0.0);
    nlp->x_u.assign(static_cast<std::size_t>(n), 0.0);
    const double inf = 1e20;  // Ipopt's nlp_upper_bound_inf default
    for (int p = 0; p < np; ++p) {
      double* lo = nlp->x_l.data() + kV * p;
      double* hi = nlp->x_u.data() + kV * p;
      for (int i = 0; i < 2; ++i) {
        const double D = std::abs(q1(i) - q0(i));
        double l = q0(i) - opt.state_box_factor * D, u = q0(i) + opt.state_box_factor * D;  // eq. (31)
        if (opt.joint_limits) {
          const JointParams& j = model.params().joints[static_cast<std::size_t>(i)];
          l = std::max(l, j.position_min);
          u = std::min(u, j.position_max);
        }
        // The box must contain both end points (eq. 31 centred on the start does, for b >= 1).
        lo[i] = std::min({l, q0(i), q1(i)});
        hi[i] = std::max({u, q0(i), q1(i)});
        lo[2 + i] = -inf;
        hi[2 + i] = inf;
        double tmax = model.torque_limit()(i);  // eq. (32)
        if (opt.peak_current_limit)  // and |i| <= peak_current
          tmax = std::min(tmax, model.torque_constant()(i) *
                                    model.params().joints[static_cast<std::size_t>(i)].peak_current);
        lo[4 + i] = -tmax;
        hi[4 + i] = tmax;
      }
    }
    // eq. (30): rest to rest.
    for (int i = 0; i < 2; ++i) {
      nlp->x_l[static_cast<std::size_t>(i)] = nlp->x_u[static_cast<std::size_t>(i)] = q0(i);
      nlp->x_l[static_cast<std::size_t>(2 + i)] = nlp->x_u[static_cast<std::size_t>(2 + i)] = 0.0;
      const auto e = static_cast<std::size_t>(kV * (np - 1));
      nlp->x_l[e + static_cast<std::size_t>(i)] = nlp->x_u[e + static_cast<std::size_t>(i)] = q1(i);
      nlp->x_l[e + 2 + static_cast<std::size_t>(i)] = nlp->x_u[e + 2 + static_cast<std::size_t>(i)] = 0.0;
      if (opt.zero_boundary_current) {  // smooth boundaries (issue 13): τ(0) = τ(tm) = 0
        nlp->x_l[4 + static_cast<std::size_t>(i)] = nlp->x_u[4 + static_cast<std::size_t>(i)] = 0.0;
        nlp->x_l[e + 4 + static_cast<std::size_t>(i)] = nlp->x_u[e + 4 + static_cast<std::size_t>(i)] = 0.0;
      }
    }
  }

  //! A result carrying the problem's description (filled by every solve path).
  PlanResult new_result(const JointVec<>& q0, const JointVec<>& q1, double tm) const {
    PlanResult r;
    r.tm = tm;
    r.segments = opt.segments;
    r.q_start = q0;
    r.q_end = q1;
    r.coulomb_width = opt.coulomb_width;
    return r;
  }

  //! Clips z into the variable bounds (Ipopt would push it there anyway).
  void clip_to_bounds(std::vector<double>* z) const {
    for (std::size_t i = 0; i < z->size(); ++i) (*z)[i] = std::clamp((*z)[i], nlp->x_l[i], nlp->x_u[i]);
  }

  // eq. (33): linear positions, zero rates and torques.
  std::vector<double> default_guess(const JointVec<>& q0, const JointVec<>& q1) const {
    const HermiteSimpson& tr = *nlp->tr;
    std::vector<double> z(static_cast<std::size_t>(tr.num_vars()), 0.0);
    for (int p = 0; p < tr.num_points(); ++p) {
      const double s = tr.time(p) / tr.tm();
      for (int i = 0; i < 2; ++i) z[static_cast<std::size_t>(kV * p + i)] = q0(i) + s * (q1(i) - q0(i));
    }
    return z;
  }

  PlanResult run(const JointVec<>& q0, const JointVec<>& q1, double tm, std::vector<double> z0, bool warm,
                 const PlanResult* prev, std::chrono::steady_clock::time_point t_start) {
    PlanResult r = new_result(q0, q1, tm);
    const HermiteSimpson& tr = *nlp->tr;
    clip_to_bounds(&z0);
    nlp->z0 = z0;
    nlp->warm = warm;
    if (warm && prev) {
      nlp->zl0 = prev->z_lower;
      nlp->zu0 = prev->z_upper;
      nlp->lam0 = prev->lambda;
    }
    nlp->finalized = false;

    const double est = estimate_min_motion_time(model, q0, q1);
    if (opt.infeasible_precheck_factor > 0.0 && tm < opt.infeasible_precheck_factor * est) {
      r.status = PlanStatus::Infeasible;
      r.estimated_min_tm = est;
      r.path = "precheck";
      r.message = "tm = " + fmt(tm) + " s is far below the estimated shortest motion time " + fmt(est) +
                  " s for the torque limits (bang-bang estimate); Ipopt not run";
      finish(r, z0, t_start);
      return r;
    }

    auto& O = *app->Options();
    O.SetStringValue("warm_start_init_point", warm ? "yes" : "no");
    if (warm) {
      O.SetNumericValue("warm_start_bound_push", 1e-9);
      O.SetNumericValue("warm_start_bound_frac", 1e-9);
      O.SetNumericValue("warm_start_slack_bound_push", 1e-9);
      O.SetNumericValue("warm_start_slack_bound_frac", 1e-9);
      O.SetNumericValue("warm_start_mult_bound_push", 1e-9);
      O.SetNumericValue("mu_init", 1e-6);
    } else {
      O.SetNumericValue("mu_init", 0.1);
    }
    std::vector<char> sig(nlp->x_l.size());
    for (std::size_t i = 0; i < sig.size(); ++i) sig[i] = nlp->x_l[i] == nlp->x_u[i];
    journal_text.str("");
    const auto t_ip = std::chrono::steady_clock::now();
    Ipopt::ApplicationReturnStatus s;
    {
      const std::lock_guard<std::mutex> lock(mumps_mutex());
      s = optimized_once && sig == fixed_signature ? app->ReOptimizeTNLP(nlp) : app->OptimizeTNLP(nlp);
    }
    r.ipopt_time = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_ip).count();
    optimized_once = true;
    fixed_signature = sig;
    r.status = map_status(s);
    r.message = std::string("Ipopt: ") + ipopt_name(s);
    r.path = warm ? "ipopt_warm" : "ipopt";
    if (Ipopt::IsValid(app->Statistics())) r.iterations = app->Statistics()->IterationCount();
    if (opt.derivative_test != "none") {
      const std::string text = journal_text.str();
      if (text.find("No errors detected by derivative checker") != std::string::npos) {
        r.derivative_check_errors = 0;
      } else {
        const auto pos = text.rfind("Derivative checker detected ");
        if (pos != std::string::npos) r.derivative_check_errors = std::stoi(text.substr(pos + 28));
      }
    }
    if (nlp->finalized) {
      r.z = nlp->z;
      r.z_lower = nlp->zl;
      r.z_upper = nlp->zu;
      r.lambda = nlp->lam;
    }
    if (r.status == PlanStatus::Infeasible) {
      r.estimated_min_tm = est;
      r.message += ": no trajectory meets the dynamics, boundary states and torque limits in tm = " + fmt(tm) +
                   " s (estimated shortest tm " + fmt(est) + " s, bang-bang estimate)";
    }
    (void)tr;
    finish(r, nlp->finalized ? nlp->z : z0, t_start);
    return r;
  }

  // Largest violation of the limit rows (after the defects) at constraint values g.
  static double limit_violation(const HermiteSimpson& tr, const std::vector<double>& g) {
    std::vector<double> gl(g.size()), gu(g.size());
    tr.constraint_bounds(gl.data(), gu.data());
    double v = 0.0;
    for (std::size_t i = static_cast<std::size_t>(tr.num_defects()); i < g.size(); ++i)
      v = std::max({v, gl[i] - g[i], g[i] - gu[i]});
    return v;
  }

  // The certificate of PlanResult (kkt_residual, inertia_certified), the same for every path.
  void certify(PlanResult& r, bool inertia) {
    HermiteSimpson& tr = *nlp->tr;
    const int n = tr.num_vars(), m = tr.num_constraints();
    const auto un = static_cast<std::size_t>(n);
    if (!r.ok() || r.z.size() != un || r.lambda.size() != static_cast<std::size_t>(m)) return;
    const int nnzj = tr.jacobian_nnz();
    load_sparsity(tr);
    tr.jacobian_values(r.z.data(), jv.data());
    std::vector<double> g(un);
    tr.objective_gradient(r.z.data(), g.data());
    for (int k = 0; k < nnzj; ++k) {
      const auto sk = static_cast<std::size_t>(k);
      g[static_cast<std::size_t>(jc[sk])] += jv[sk] * r.lambda[static_cast<std::size_t>(jr[sk])];
    }
    const bool have_z = r.z_lower.size() == un && r.z_upper.size() == un;
    std::vector<int> pos_var(un, -1), pos_con(static_cast<std::size_t>(m), -1);
    int dim = 0;
    double residual = 0.0;
    for (std::size_t j = 0; j < un; ++j) {
      if (nlp->x_l[j] == nlp->x_u[j]) continue;  // fixed (eq. 30): a parameter
      const double zl = have_z ? r.z_lower[j] : 0.0, zu = have_z ? r.z_upper[j] : 0.0;
      residual = std::max(residual, std::abs(g[j] - zl + zu));
      if (!(zl > 1e-6 || zu > 1e-6)) pos_var[j] = dim++;  // active bounds are removed
    }
    // Defect rows always; a limit row only when active (multiplier > 1e-6), like the bounds.
    for (int i = 0; i < m; ++i)
      if (i < tr.num_defects() || std::abs(r.lambda[static_cast<std::size_t>(i)]) > 1e-6)
        pos_con[static_cast<std::size_t>(i)] = dim++;
    r.kkt_residual = residual;
    if (inertia) r.inertia_certified = inertia_is_minimum(r.z, r.lambda, pos_var, pos_con, dim);
  }

  void finish(PlanResult& r, const std::vector<double>& z, std::chrono::steady_clock::time_point t_start) {
    HermiteSimpson& tr = *nlp->tr;
    r.points = points_from_z(z, opt.segments);
    if (r.z.empty()) r.z = z;
    r.loss_per_axis = tr.loss_per_axis(z.data());
    r.objective = r.loss_per_axis.sum();
    std::vector<double> defects(static_cast<std::size_t>(tr.num_constraints()));
    tr.constraints(z.data(), defects.data());
    r.max_defect = 0.0;
    for (int i = 0; i < tr.num_defects(); ++i) r.max_defect = std::max(r.max_defect, std::abs(defects[static_cast<std::size_t>(i)]));
    r.max_limit_violation = limit_violation(tr, defects);
    r.max_bound_violation = 0.0;
    for (std::size_t i = 0; i < z.size(); ++i)
      r.max_bound_violation = std::max({r.max_bound_violation, nlp->x_l[i] - z[i], z[i] - nlp->x_u[i]});
    certify(r, !(r.newton_kkt && (r.inertia_certified || r.path == "newton_warm")));
    r.solve_time = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  }

  // ---- warm Newton-KKT path ----
  // The KKT matrix [H Jᵀ; J 0] over the free variables is banded when unknowns are ordered in time
  // (point 2k, point 2k+1, the 8 rows of segment k, point 2k+2, ...): a banded LU with partial
  // pivoting (band_lu / band_solve) solves it in O(N).
  std::vector<int> jr, jc, hr, hc, ipiv;
  std::vector<double> jv, hv, grad, g_val, res, ab;

  // Sizes the Jacobian/Hessian triplet buffers (jr, jc, jv; hr, hc, hv) for `tr` and fills their
  // sparsity pattern; the values are the caller's.
  void load_sparsity(const HermiteSimpson& tr) {
    const auto nnzj = static_cast<std::size_t>(tr.jacobian_nnz()), nnzh = static_cast<std::size_t>(tr.hessian_nnz());
    jr.resize(nnzj);
    jc.resize(nnzj);
    jv.resize(nnzj);
    hr.resize(nnzh);
    hc.resize(nnzh);
    hv.resize(nnzh);
    tr.jacobian_structure(jr.data(), jc.data());
    tr.hessian_structure(hr.data(), hc.data());
  }

  // Newton on the KKT system from (z, λ). Returns true (and fills r) when it converged without
  // touching a bound and, if certify, the KKT matrix has the inertia of a strict local minimum.
  bool newton(std::vector<double> z, std::vector<double> lam, int max_iter, bool certify, bool iterates_inside,
              const char* what, PlanResult& r, std::chrono::steady_clock::time_point t_start) {
    HermiteSimpson& tr = *nlp->tr;
    const int n = tr.num_vars(), m = tr.num_constraints(), np = tr.num_points();
    const auto un = static_cast<std::size_t>(n);
    if (lam.size() != static_cast<std::size_t>(m)) return false;
    // Time-interleaved positions of the free variables (pos_var) and constraint rows (pos_con).
    std::vector<int> pos_var(un, -1), pos_con(static_cast<std::size_t>(m), -1);
    int dim = 0;
    auto place_point = [&](int p) {
      for (int j = kV * p; j < kV * (p + 1); ++j) {
        const auto sj = static_cast<std::size_t>(j);
        if (nlp->x_l[sj] == nlp->x_u[sj]) {
          z[sj] = nlp->x_l[sj];  // fixed: the new boundary value
        } else {
          pos_var[sj] = dim++;
        }
      }
    };
    place_point(0);
    for (int k = 0; k < tr.segments(); ++k) {
      place_point(2 * k + 1);
      for (int i = 0; i < HermiteSimpson::kConsPerSegment; ++i) pos_con[static_cast<std::size_t>(8 * k + i)] = dim++;
      place_point(2 * k + 2);
    }
    (void)np;
    for (std::size_t j = 0; j < un && iterates_inside; ++j)
      if (pos_var[j] >= 0 && !(z[j] > nlp->x_l[j] && z[j] < nlp->x_u[j])) return false;
    const int nnzj = tr.jacobian_nnz(), nnzh = tr.hessian_nnz();
    // Limit rows (current rate, RMS) are not in the Newton system: their multipliers stay 0, and the
    // result is accepted only if each lies strictly inside its bounds (inactive), checked below.
    for (std::size_t i = static_cast<std::size_t>(tr.num_defects()); i < lam.size(); ++i) lam[i] = 0.0;
    load_sparsity(tr);
    grad.resize(un);
    g_val.resize(static_cast<std::size_t>(m));
    res.resize(static_cast<std::size_t>(dim));
    // Bandwidth from the actual pattern.
    int kl = 0;
    for (int k = 0; k < nnzj; ++k) {
      const int c = pos_var[static_cast<std::size_t>(jc[static_cast<std::size_t>(k)])];
      const int row = pos_con[static_cast<std::size_t>(jr[static_cast<std::size_t>(k)])];
      if (c >= 0 && row >= 0) kl = std::max(kl, std::abs(row - c));
    }
    for (int k = 0; k < nnzh; ++k) {
      const int a = pos_var[static_cast<std::size_t>(hr[static_cast<std::size_t>(k)])];
      const int b = pos_var[static_cast<std::size_t>(hc[static_cast<std::size_t>(k)])];
      if (a >= 0 && b >= 0) kl = std::max(kl, std::abs(a - b));
    }
    const int ku = kl, ldab = 2 * kl + ku + 1;
    ab.resize(static_cast<std::size_t>(ldab) * static_cast<std::size_t>(dim));
    ipiv.resize(static_cast<std::size_t>(dim));
    auto add = [&](int i, int j, double v) {
      ab[static_cast<std::size_t>(kl + ku + i - j) + static_cast<std::size_t>(ldab) * static_cast<std::size_t>(j)] += v;
    };
    int it = 0;
    bool converged = false, have_factor = false;
    for (; it <= max_iter; ++it) {
      tr.constraints(z.data(), g_val.data());
      tr.objective_gradient(z.data(), grad.data());
      tr.jacobian_values(z.data(), jv.data());
      // Residuals: stationarity ∇f + Jᵀλ over the free variables, feasibility g.
      std::fill(res.begin(), res.end(), 0.0);
      for (std::size_t j = 0; j < un; ++j)
        if (pos_var[j] >= 0) res[static_cast<std::size_t>(pos_var[j])] = grad[j];
      for (int k = 0; k < nnzj; ++k) {
        const auto sk = static_cast<std::size_t>(k);
        const int c = pos_var[static_cast<std::size_t>(jc[sk])];
        if (c >= 0) res[static_cast<std::size_t>(c)] += jv[sk] * lam[static_cast<std::size_t>(jr[sk])];
      }
      double dual = 0.0, primal = 0.0, lam_sum = 0.0;
      for (std::size_t j = 0; j < un; ++j)
        if (pos_var[j] >= 0) dual = std::max(dual, std::abs(res[static_cast<std::size_t>(pos_var[j])]));
      for (int i = 0; i < tr.num_defects(); ++i) {
        const auto si = static_cast<std::size_t>(i);
        res[static_cast<std::size_t>(pos_con[si])] = g_val[si];
        primal = std::max(primal, std::abs(g_val[si]));
        lam_sum += std::abs(lam[si]);
      }
      // Ipopt's dual-infeasibility scaling s_d = max(100, mean |λ|) / 100; same tolerances.
      const double s_d = std::max(100.0, lam_sum / std::max(1, tr.num_defects())) / 100.0;
      if (primal <= opt.constr_viol_tol && dual / s_d <= opt.tol) {
        converged = true;
        break;
      }
      if (it == max_iter) break;
      // Near convergence a chord step (the previous factorization) suffices: the error then
      // contracts like the step size, and the Hessian and factorization are skipped.
      const bool chord = have_factor && primal < 1e-7 && dual / s_d < 1e-6;
      if (!chord) {
      tr.hessian_values(z.data(), 1.0, lam.data(), hv.data());
      std::fill(ab.begin(), ab.end(), 0.0);
      for (int k = 0; k < nnzh; ++k) {
        const auto sk = static_cast<std::size_t>(k);
        const int a = pos_var[static_cast<std::size_t>(hr[sk])];
        const int b = pos_var[static_cast<std::size_t>(hc[sk])];
        if (a < 0 || b < 0) continue;
        add(a, b, hv[sk]);
        if (a != b) add(b, a, hv[sk]);
      }
      for (int k = 0; k < nnzj; ++k) {
        const auto sk = static_cast<std::size_t>(k);
        const int c = pos_var[static_cast<std::size_t>(jc[sk])];
        const int row = pos_con[static_cast<std::size_t>(jr[sk])];
        if (c < 0 || row < 0) continue;
        add(row, c, jv[sk]);
        add(c, row, jv[sk]);
      }
      if (!band_lu(dim, kl, ku, ab.data(), ldab, ipiv.data())) return false;  // singular KKT matrix: Ipopt's job
      have_factor = true;
      }
      for (double& v : res) v = -v;
      band_solve(dim, kl, ku, ab.data(), ldab, ipiv.data(), res.data());
      for (std::size_t j = 0; j < un; ++j) {
        if (pos_var[j] < 0) continue;
        const double d = res[static_cast<std::size_t>(pos_var[j])];
        if (!std::isfinite(d)) return false;
        z[j] += d;
        if (iterates_inside && !(z[j] > nlp->x_l[j] && z[j] < nlp->x_u[j])) return false;  // a bound would become active
      }
      for (int i = 0; i < tr.num_defects(); ++i) lam[static_cast<std::size_t>(i)] += res[static_cast<std::size_t>(pos_con[static_cast<std::size_t>(i)])];
    }
    if (!converged) return false;
    // The KKT point of the equality-constrained problem is one of the bounded NLP only if no bound is
    // active or violated there (inactive bounds then carry zero multipliers).
    for (std::size_t j = 0; j < un; ++j)
      if (pos_var[j] >= 0 && !(z[j] > nlp->x_l[j] && z[j] < nlp->x_u[j])) return false;
    if (tr.num_constraints() > tr.num_defects()) {  // limit rows: strictly inactive, or Ipopt's job
      tr.constraints(z.data(), g_val.data());
      std::vector<double> gl(g_val.size()), gu(g_val.size());
      tr.constraint_bounds(gl.data(), gu.data());
      for (std::size_t i = static_cast<std::size_t>(tr.num_defects()); i < g_val.size(); ++i)
        if (!(g_val[i] > gl[i] && g_val[i] < gu[i])) return false;
    }
    if (certify && !inertia_is_minimum(z, lam, pos_var, pos_con, dim)) return false;
    r.status = PlanStatus::Solved;
    r.iterations = it;
    r.newton_kkt = true;
    r.inertia_certified = certify;  // checked above
    r.path = std::string("newton_") + what;
    r.message = std::string(what) + " Newton-KKT solve (no active inequality" +
                (certify ? ", KKT inertia certified" : "") + "), " + std::to_string(it) + " steps";
    r.z = z;
    r.z_lower.assign(un, 0.0);
    r.z_upper.assign(un, 0.0);
    r.lambda = lam;
    finish(r, z, t_start);
    return true;
  }

  // Second-order sufficiency at a KKT point with no active bound: the KKT matrix [H Jᵀ; J 0] over the
  // free variables must have exactly m negative and dim - m positive eigenvalues (reduced Hessian
  // positive definite, J full rank). Inertia from MUMPS's symmetric indefinite LDLᵀ (INFOG(12)).
  bool inertia_is_minimum(const std::vector<double>& z, const std::vector<double>& lam, const std::vector<int>& pos_var,
                          const std::vector<int>& pos_con, int dim) {
    HermiteSimpson& tr = *nlp->tr;
    const int nnzj = tr.jacobian_nnz(), nnzh = tr.hessian_nnz(), m = tr.num_constraints();
    tr.jacobian_values(z.data(), jv.data());
    tr.hessian_values(z.data(), 1.0, lam.data(), hv.data());
    std::vector<int> irn, jcn;
    std::vector<double> a;
    irn.reserve(static_cast<std::size_t>(nnzh + nnzj + dim));
    jcn.reserve(irn.capacity());
    a.reserve(irn.capacity());
    auto push = [&](int i, int j, double v) {  // 1-based, any triangle (MUMPS sums duplicates)
      irn.push_back(i + 1);
      jcn.push_back(j + 1);
      a.push_back(v);
    };
    for (int k = 0; k < nnzh; ++k) {
      const auto sk = static_cast<std::size_t>(k);
      const int i = pos_var[static_cast<std::size_t>(hr[sk])], j = pos_var[static_cast<std::size_t>(hc[sk])];
      if (i >= 0 && j >= 0) push(i, j, hv[sk]);
    }
    int rows_in = 0;  // constraint rows in the system (inactive limit rows are left out: pos_con < 0)
    for (int i = 0; i < m; ++i) rows_in += pos_con[static_cast<std::size_t>(i)] >= 0 ? 1 : 0;
    for (int k = 0; k < nnzj; ++k) {
      const auto sk = static_cast<std::size_t>(k);
      const int c = pos_var[static_cast<std::size_t>(jc[sk])];
      const int row = pos_con[static_cast<std::size_t>(jr[sk])];
      if (c >= 0 && row >= 0) push(row, c, jv[sk]);
    }
    for (int i = 0; i < dim; ++i) push(i, i, 0.0);
    const std::lock_guard<std::mutex> lock(mumps_mutex());
    DMUMPS_STRUC_C id{};
    id.comm_fortran = -987654;  // USE_COMM_WORLD (sequential MUMPS)
    id.par = 1;
    id.sym = 2;  // general symmetric (indefinite)
    id.job = -1;
    dmumps_c(&id);
    id.icntl[0] = -1;  // no output
    id.icntl[1] = -1;
    id.icntl[2] = -1;
    id.icntl[3] = 0;
    id.icntl[13] = 1000;  // ICNTL(14): workspace relaxation [%] (as Ipopt's mumps_mem_percent)
    id.n = dim;
    id.nnz = static_cast<MUMPS_INT8>(a.size());
    id.irn = irn.data();
    id.jcn = jcn.data();
    id.a = a.data();
    id.job = 4;  // analysis + factorization
    dmumps_c(&id);
    const bool ok = id.infog[0] >= 0 && id.infog[11] == rows_in;
    id.job = -2;
    dmumps_c(&id);
    return ok;
  }

  // Second guess: the S-curve move (Table 5, α = β = 0.2) at the collocation points, its motor
  // torques from the inverse dynamics (eqs. 21-22), clipped into eq. (32) by run().
  std::vector<double> scurve_guess(const JointVec<>& q0, const JointVec<>& q1) const {
    const HermiteSimpson& tr = *nlp->tr;
    const ScurveTrajectory s(q0, q1, tr.tm(), 0.2, 0.2);
    std::vector<double> z(static_cast<std::size_t>(tr.num_vars()), 0.0);
    for (int p = 0; p < tr.num_points(); ++p) {
      const TrajectorySample x = s.sample(tr.time(p));
      const JointVec<> tau = motor_torque<double>(model, x.q, x.v, x.a, opt.coulomb_width);
      double* zp = z.data() + kV * p;
      for (int i = 0; i < 2; ++i) {
        zp[i] = x.q(i);
        zp[2 + i] = x.v(i);
        zp[4 + i] = tau(i);
      }
    }
    return z;
  }

  double elapsed(std::chrono::steady_clock::time_point t0) const {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  }

  // The second start and the continuation of PlanOptions::second_start, after a cold first result.
  PlanResult second_start(const JointVec<>& q0, const JointVec<>& q1, double tm, PlanResult first,
                          std::chrono::steady_clock::time_point t0) {
    if (!opt.second_start || opt.derivative_test != "none" || first.path == "precheck" ||
        first.status == PlanStatus::InvalidOption || first.status == PlanStatus::Timeout)
      return first;
    std::vector<double> zs = scurve_guess(q0, q1);
    clip_to_bounds(&zs);
    const double j_scurve = nlp->tr->objective(zs.data());
    const bool poor = first.ok() && first.objective > j_scurve;
    const bool always = first.ok() && opt.best_of_two_starts && !first.newton_kkt;
    if (first.ok() && !poor && !always) return first;
    PlanResult second = run(q0, q1, tm, zs, false, nullptr, t0);
    // Kept only if clearly better (the same optimum reached from both starts differs by round-off).
    if (second.ok() && (!first.ok() || second.objective < first.objective - 1e-9 * std::abs(first.objective))) {
      second.path = "ipopt_scurve_start";
      second.message += " (second start from the S-curve: the first start " +
                        (first.ok() ? "reached J = " + fmt(first.objective) + " J" +
                                          (poor ? ", above the S-curve guess's " + fmt(j_scurve) + " J" : "")
                                    : "ended " + std::string(to_string(first.status))) +
                        ")";
      return second;
    }
    if (first.ok()) {
      first.message += "; a second start from the S-curve " +
                       (second.ok() ? "reached J = " + fmt(second.objective) + " J" : std::string("failed")) +
                       ", the first result is kept";
      first.solve_time = elapsed(t0);
      return first;
    }
    // Continuation: a longer tm first, then back down to tm in steps.
    constexpr double kStretch = 1.3;
    constexpr int kUp = 4, kDown = 3;
    double tm_hi = tm;
    PlanResult cur;
    for (int k = 0; k < kUp && !cur.ok(); ++k) {
      tm_hi *= kStretch;
      prepare(q0, q1, tm_hi);
      cur = run(q0, q1, tm_hi, default_guess(q0, q1), false, nullptr, t0);
    }
    for (int j = 1; j <= kDown && cur.ok() && cur.tm != tm; ++j) {
      const double tj = j == kDown ? tm : tm_hi * std::pow(tm / tm_hi, static_cast<double>(j) / kDown);
      prepare(q0, q1, tj);
      PlanResult next = run(q0, q1, tj, stretched(model, cur, tj, opt.coulomb_width), false, nullptr, t0);
      if (!next.ok()) break;
      cur = std::move(next);
    }
    if (cur.ok() && cur.tm == tm) {
      cur.path = "ipopt_continuation";
      cur.message += " (continuation in tm from " + fmt(tm_hi) + " s; eq. (33) and the S-curve starts ended " +
                     std::string(to_string(first.status)) + ")";
      return cur;
    }
    prepare(q0, q1, tm);
    first.message += "; also from the S-curve guess and by continuation from tm = " + fmt(tm_hi) + " s";
    first.solve_time = elapsed(t0);
    return first;
  }

  // PlanOptions' limit rows for the transcription (issues 13 / 14).
  TranscriptionLimits limits() const {
    TranscriptionLimits l;
    l.max_current_rate = opt.max_current_rate;
    l.rms_rows = opt.rms_current_limit;
    for (int i = 0; i < 2; ++i) l.rms_current(i) = model.params().joints[static_cast<std::size_t>(i)].continuous_current;
    l.rms_rest = opt.duty_cycle_rest;
    return l;
  }

  void prepare(const JointVec<>& q0, const JointVec<>& q1, double tm) {
    check_endpoints(q0, q1, tm);
    if (!nlp->tr || nlp->tr->tm() != tm) nlp->tr.emplace(model, opt.segments, tm, opt.coulomb_width, limits());
    set_bounds(q0, q1);
  }
};

Planner::Planner(const ScaraModel& model, PlanOptions options)
    : impl_(std::make_unique<Impl>(model, std::move(options))) {}
Planner::~Planner() = default;
Planner::Planner(Planner&&) noexcept = default;
Planner& Planner::operator=(Planner&&) noexcept = default;
const ScaraModel& Planner::model() const noexcept { return impl_->model; }
const PlanOptions& Planner::options() const noexcept { return impl_->opt; }

PlanResult Planner::solve(const JointVec<>& q_start, const JointVec<>& q_end, double tm) {
  const auto t0 = std::chrono::steady_clock::now();
  impl_->prepare(q_start, q_end, tm);
  std::vector<double> z = impl_->default_guess(q_start, q_end);
  const PlanOptions& o = impl_->opt;
  if (o.cold_newton && o.derivative_test == "none" &&
      !(o.infeasible_precheck_factor > 0.0 &&
        tm < o.infeasible_precheck_factor * estimate_min_motion_time(impl_->model, q_start, q_end))) {
    PlanResult r = impl_->new_result(q_start, q_end, tm);
    std::vector<double> zc = z;
    impl_->clip_to_bounds(&zc);
    if (impl_->newton(zc, std::vector<double>(static_cast<std::size_t>(impl_->nlp->tr->num_constraints()), 0.0),
                      o.cold_newton_max_iter, true, false, "cold", r, t0))
      return impl_->second_start(q_start, q_end, tm, std::move(r), t0);
    // From eq. (33)'s zero torques the linearization of the tanh Coulomb term is poor and Newton
    // often diverges; the S-curve guess (inverse-dynamics torques) is nearly feasible: try it too.
    std::vector<double> zs = impl_->scurve_guess(q_start, q_end);
    impl_->clip_to_bounds(&zs);
    if (impl_->newton(zs, std::vector<double>(static_cast<std::size_t>(impl_->nlp->tr->num_constraints()), 0.0),
                      o.cold_newton_max_iter, true, false, "cold", r, t0)) {
      r.message += " from the S-curve guess";
      return impl_->second_start(q_start, q_end, tm, std::move(r), t0);
    }
  }
  return impl_->second_start(q_start, q_end, tm, impl_->run(q_start, q_end, tm, std::move(z), false, nullptr, t0),
                             t0);
}

PlanResult Planner::solve(const JointVec<>& q_start, const JointVec<>& q_end, double tm,
                          const CollocationPoints& guess) {
  const auto t0 = std::chrono::steady_clock::now();
  const int n = impl_->opt.segments;
  if (guess.segments() != n || guess.x_knot.rows() != n + 1 || guess.u_knot.rows() != n + 1 ||
      guess.u_mid.rows() != n)
    fail("guess.segments", guess.segments(), "= options.segments (" + std::to_string(n) + ") with N+1 knots");
  impl_->prepare(q_start, q_end, tm);
  std::vector<double> z = z_from_points(guess);
  for (double v : z)
    if (!std::isfinite(v)) fail("guess (an entry)", v, "finite");
  return impl_->run(q_start, q_end, tm, std::move(z), false, nullptr, t0);
}

PlanResult Planner::solve_warm(const JointVec<>& q_start, const JointVec<>& q_end, double tm,
                               const PlanResult& previous) {
  const auto t0 = std::chrono::steady_clock::now();
  const int n = impl_->opt.segments;
  if (previous.segments != n || previous.points.segments() != n)
    fail("warm_start.segments", previous.segments, "= options.segments (" + std::to_string(n) + ")");
  impl_->prepare(q_start, q_end, tm);
  std::vector<double> z = z_from_points(previous.points);
  const HermiteSimpson& tr = *impl_->nlp->tr;
  const JointVec<> d0 = q_start - previous.q_start, d1 = q_end - previous.q_end;
  for (int p = 0; p < tr.num_points(); ++p) {
    const double s = tr.time(p) / tr.tm();
    for (int i = 0; i < 2; ++i) z[static_cast<std::size_t>(kV * p + i)] += (1.0 - s) * d0(i) + s * d1(i);
  }
  const bool have_mult = previous.lambda.size() == static_cast<std::size_t>(tr.num_constraints()) &&
                         previous.z_lower.size() == z.size() && previous.z_upper.size() == z.size();
  if (impl_->opt.warm_newton && have_mult && previous.ok() && previous.tm == tm) {
    PlanResult r = impl_->new_result(q_start, q_end, tm);
    // Only when the previous plan had no active inequality (free variables; fixed ones are parameters).
    bool inactive = true;
    for (std::size_t j = 0; j < z.size() && inactive; ++j)
      if (impl_->nlp->x_l[j] != impl_->nlp->x_u[j] &&
          (std::abs(previous.z_lower[j]) > 1e-6 || std::abs(previous.z_upper[j]) > 1e-6))
        inactive = false;
    for (std::size_t i = static_cast<std::size_t>(tr.num_defects()); i < previous.lambda.size() && inactive; ++i)
      if (std::abs(previous.lambda[i]) > 1e-6) inactive = false;  // an active limit row (rate, RMS)
    if (inactive && impl_->newton(z, previous.lambda, impl_->opt.warm_newton_max_iter, impl_->opt.warm_newton_certify, true,
                                  "warm", r, t0))
      return r;
  }
  return impl_->run(q_start, q_end, tm, std::move(z), have_mult, &previous, t0);
}

PlanResult plan_ptp(const ScaraModel& model, const JointVec<>& q_start, const JointVec<>& q_end, double tm,
                    const PlanOptions& options, const PlanResult* warm_start) {
  Planner p(model, options);
  return warm_start ? p.solve_warm(q_start, q_end, tm, *warm_start) : p.solve(q_start, q_end, tm);
}

PlanResult plan_ptp_xy(const ScaraModel& model, const PlanarVec<>& p_start, const PlanarVec<>& p_end, double tm,
                       int elbow, const PlanOptions& options) {
  auto ik = [&](const PlanarVec<>& p, const char* name) {
    const IkSolution s = inverse_kinematics(model, p, elbow);
    if (!s.ok)  // joint limits included (inverse_kinematics applies them)
      throw ConfigError(std::string("planner: ") + name + ": " + describe_ik_failure(model, p, elbow, s));
    return s.q;
  };
  return plan_ptp(model, ik(p_start, "p_start"), ik(p_end, "p_end"), tm, options);
}

double min_motion_time(const ScaraModel& model, const JointVec<>& q_start, const JointVec<>& q_end,
                       const PlanOptions& options, double rel_tol) {
  if (!(rel_tol >= 1e-4 && rel_tol <= 0.5)) fail("rel_tol", rel_tol, "in [1e-4, 0.5]");
  const double est = estimate_min_motion_time(model, q_start, q_end);
  if (est == 0.0) return 0.0;
  PlanOptions o = options;
  o.second_start = false;  // the search is its own continuation
  Planner p(model, o);
  const auto from = [&](const PlanResult& feasible, double tm) {
    return p.solve(q_start, q_end, tm, points_from_z(stretched(model, feasible, tm, o.coulomb_width), o.segments));
  };
  double lo = 0.0, hi = est;
  PlanResult feasible = p.solve(q_start, q_end, hi);
  for (int k = 0; k < 12 && !feasible.ok(); ++k) {
    lo = hi;
    hi *= 1.5;
    feasible = p.solve(q_start, q_end, hi);
  }
  if (!feasible.ok()) return std::numeric_limits<double>::quiet_NaN();
  for (int k = 0; k < 12 && lo == 0.0; ++k) {  // the estimate was feasible: find an infeasible tm below
    const double t = hi / 1.25;
    PlanResult r = from(feasible, t);
    if (!r.ok()) r = p.solve(q_start, q_end, t);
    if (r.ok()) {
      hi = t;
      feasible = std::move(r);
    } else {
      lo = t;
    }
  }
  while (lo > 0.0 && hi / lo - 1.0 > rel_tol) {
    const double mid = std::sqrt(lo * hi);
    PlanResult r = from(feasible, mid);
    if (r.ok()) {
      hi = mid;
      feasible = std::move(r);
    } else {
      lo = mid;
    }
  }
  return hi;
}

SequencePlan plan_sequence(const ScaraModel& model, const std::vector<JointVec<>>& waypoints, double tm, double rest,
                           const PlanOptions& options, double scurve_alpha, double scurve_beta) {
  if (waypoints.size() < 2) fail("waypoints.size()", static_cast<double>(waypoints.size()), ">= 2");
  if (!(std::isfinite(rest) && rest >= 0.0)) fail("rest", rest, ">= 0 s");
  SequencePlan out;
  PlanOptions o = options;
  o.duty_cycle_rest = rest;  // RMS limit: each move's duty cycle is the move and the rest after it
  Planner planner(model, o);
  CopperLossOptions co;
  co.coulomb_width = options.coulomb_width;
  co.rtol = 1e-9;
  for (std::size_t k = 0; k + 1 < waypoints.size(); ++k) {
    PlanResult r = planner.solve(waypoints[k], waypoints[k + 1], tm);
    out.solve_time += r.solve_time;
    if (!r.ok() && out.ok()) out.status = r.status;
    out.loss_per_axis += r.loss_per_axis;
    out.trajectory.add_move(r.trajectory(model));
    if (rest > 0.0) out.trajectory.add_rest(rest);
    const ScurveTrajectory s(waypoints[k], waypoints[k + 1], tm, scurve_alpha, scurve_beta);
    const JointVec<> sl = copper_loss(model, s, co).per_axis;
    out.scurve_loss_per_move.push_back(sl);
    out.scurve_loss_per_axis += sl;
    out.scurve.add_move(s);
    if (rest > 0.0) out.scurve.add_rest(rest);
    out.moves.push_back(std::move(r));
  }
  return out;
}

}  // namespace ddscara::planner
