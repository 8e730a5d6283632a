// The Ipopt TNLP of the Hermite-Simpson minimum-copper-loss problem and one Ipopt solve of it.
#include "ipopt_solver.hpp"

#include "ma27_band.hpp"

#include <IpJournalist.hpp>
#include <IpSolveStatistics.hpp>
#include <IpTNLP.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>

namespace ddscara::planner::detail {

// ---- the TNLP: a view of the transcription and its bounds during one solve ---------------------
class PtpNlp final : public Ipopt::TNLP {
 public:
  using Index = Ipopt::Index;
  using Number = Ipopt::Number;

  HermiteSimpson* tr{nullptr};
  const Bounds* bounds{nullptr};
  std::vector<double> z0, zl0, zu0, lam0;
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
    std::copy(bounds->x_l.begin(), bounds->x_l.begin() + n, xl);
    std::copy(bounds->x_u.begin(), bounds->x_u.begin() + n, xu);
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

namespace {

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

}  // namespace

// ---- options ---------------------------------------------------------------------------------
IpoptSolver::IpoptSolver(const PlanOptions& opt)
    : derivative_test_(opt.derivative_test != "none"),
      // The RMS rows (rms_current_limit) couple every point: Ipopt keeps them in its KKT matrix whether
      // active or not, so no ordering makes it banded (RCM leaves m ~ n: a dense n² band, 7x MUMPS' time at
      // N = 50, 90x at N = 150). MUMPS solves those transcriptions.
      band_(lower(opt.linear_solver) == "band" && !opt.rms_current_limit),
      max_iter_(opt.max_iter) {
  app_ = IpoptApplicationFactory();
  auto& O = *app_->Options();
  O.SetStringValue("sb", "yes");
  O.SetIntegerValue("print_level", opt.print_level);
  O.SetNumericValue("tol", opt.tol);
  O.SetNumericValue("constr_viol_tol", opt.constr_viol_tol);
  O.SetIntegerValue("max_iter", opt.max_iter);
  O.SetNumericValue("max_cpu_time", opt.max_cpu_time);
  if (band_) {
    // Our banded LDLᵀ (band_ldlt.hpp) through Ipopt's MA27 interface (ma27_band.hpp); no MC19 scaling
    // (an HSL routine this build does not have).
    if (!register_band_ma27())
      throw ConfigError("planner: linear_solver = \"band\" is unavailable: Ipopt already has an MA27 (an HSL "
                        "library was loaded before the planner), which is not overridden");
    O.SetStringValue("linear_solver", "ma27");
    O.SetStringValue("linear_system_scaling", "none");
    // MA27's workspace factors (5 by default) would only reserve memory band_ldlt never touches: its
    // INFO(5) / INFO(6) are exact.
    O.SetNumericValue("ma27_la_init_factor", 1.0);
    O.SetNumericValue("ma27_liw_init_factor", 1.0);
  } else {
    O.SetStringValue("linear_solver", "mumps");
  }
  O.SetStringValue("hessian_approximation", opt.hessian_approximation);
  // MUMPS workspace relaxation: Ipopt's default 1000 % makes MUMPS allocate (and the kernel fault in)
  // 11x its estimate at every factorization; 10 % suffices for this narrow-banded KKT system, and
  // Ipopt 3.11 reallocates when MUMPS reports it short (INFO(1) = -8/-9). Only the memory changes:
  // iterates, iterations and optima are identical (docs/planner.md, "Ipopt path"). Overridable
  // through ipopt_int_options.
  O.SetIntegerValue("mumps_mem_percent", 10);
  if (derivative_test_) {
    O.SetStringValue("derivative_test", opt.derivative_test);
    O.SetNumericValue("derivative_test_perturbation", 1e-7);
    O.SetNumericValue("derivative_test_tol", 1e-5);
    // The checker's verdict is only printed: capture the journal to read it back (solve()).
    Ipopt::SmartPtr<Ipopt::StreamJournal> j = new Ipopt::StreamJournal("ddscara_capture", Ipopt::J_WARNING);
    j->SetOutputStream(&journal_text_);
    j->SetPrintLevel(Ipopt::J_DBG, Ipopt::J_NONE);
    app_->Jnlst()->AddJournal(Ipopt::GetRawPtr(j));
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
  const Ipopt::ApplicationReturnStatus s = app_->Initialize();
  if (s != Ipopt::Solve_Succeeded)
    throw ConfigError(std::string("planner: Ipopt rejected the options (") + ipopt_name(s) + ")");
  // The effective solver (ipopt_string_options["linear_solver"] = "mumps" wins over "band"): only MA27 (ours)
  // runs without the MUMPS lock.
  std::string solver;
  O.GetStringValue("linear_solver", solver, "");
  band_ = lower(solver) == "ma27";
  // The effective limit (ipopt_int_options["max_iter"] wins over PlanOptions::max_iter): solve()
  // restores it after a capped solve.
  O.GetIntegerValue("max_iter", max_iter_, "");
  nlp_ = new PtpNlp();
}

IpoptSolver::~IpoptSolver() {
  std::unique_lock<std::mutex> lock(mumps_mutex(), std::defer_lock);
  if (!band_) lock.lock();
  app_ = nullptr;
}

// ---- one solve -------------------------------------------------------------------------------
IpoptOutcome IpoptSolver::solve(HermiteSimpson& tr, const Bounds& bounds, const std::vector<double>& z0, bool warm,
                                const PlanResult* previous, int max_iter) {
  PtpNlp& nlp = *nlp_;
  nlp.tr = &tr;
  nlp.bounds = &bounds;
  nlp.z0 = z0;
  nlp.warm = warm;
  if (warm && previous) {
    nlp.zl0 = previous->z_lower;
    nlp.zu0 = previous->z_upper;
    nlp.lam0 = previous->lambda;
  }
  nlp.finalized = false;

  auto& O = *app_->Options();
  O.SetIntegerValue("max_iter", max_iter >= 0 ? std::min(max_iter, max_iter_) : max_iter_);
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
  std::vector<char> sig(bounds.x_l.size());
  for (std::size_t i = 0; i < sig.size(); ++i) sig[i] = bounds.fixed(i);
  journal_text_.str("");
  const auto t_ip = std::chrono::steady_clock::now();
  Ipopt::ApplicationReturnStatus s;
  {
    std::unique_lock<std::mutex> lock(mumps_mutex(), std::defer_lock);
    if (!band_) lock.lock();  // "band" never reaches MUMPS
    s = optimized_once_ && sig == fixed_signature_ ? app_->ReOptimizeTNLP(nlp_) : app_->OptimizeTNLP(nlp_);
  }
  IpoptOutcome out;
  out.ipopt_time = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_ip).count();
  optimized_once_ = true;
  fixed_signature_ = std::move(sig);
  out.status = map_status(s);
  out.return_name = ipopt_name(s);
  if (Ipopt::IsValid(app_->Statistics())) out.iterations = app_->Statistics()->IterationCount();
  if (derivative_test_) {
    const std::string text = journal_text_.str();
    if (text.find("No errors detected by derivative checker") != std::string::npos) {
      out.derivative_check_errors = 0;
    } else {
      const auto pos = text.rfind("Derivative checker detected ");
      if (pos != std::string::npos) out.derivative_check_errors = std::stoi(text.substr(pos + 28));
    }
  }
  out.finalized = nlp.finalized;
  if (nlp.finalized) {
    out.z = nlp.z;
    out.z_lower = nlp.zl;
    out.z_upper = nlp.zu;
    out.lambda = nlp.lam;
  }
  return out;
}

}  // namespace ddscara::planner::detail
