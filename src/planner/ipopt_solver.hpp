#pragma once
// Private to src/planner: the Ipopt side of the planner - the TNLP adapter of the Hermite-Simpson
// transcription, Ipopt's options from PlanOptions, one solve and what it returns. Knows nothing of
// guesses, retries or the Newton-KKT path (planner.cpp drives; plan_result.cpp assembles).

#include "planner_detail.hpp"

#include <IpIpoptApplication.hpp>

#include <sstream>
#include <string>
#include <vector>

namespace ddscara::planner::detail {

class PtpNlp;

//! What one Ipopt solve returned.
struct IpoptOutcome {
  PlanStatus status{PlanStatus::InternalError};
  std::string return_name;  ///< Ipopt's return code by name.
  int iterations{0};
  double ipopt_time{0.0};  ///< Wall time inside OptimizeTNLP / ReOptimizeTNLP [s].
  int derivative_check_errors{-1};  ///< From Ipopt's journal when PlanOptions::derivative_test is on.
  bool finalized{false};   ///< finalize_solution ran: the iterate and multipliers below are set.
  std::vector<double> z, z_lower, z_upper, lambda;
};

class IpoptSolver {
 public:
  //! Sets Ipopt's options from `opt` (validated by the caller) and initializes the application.
  //! Throws ConfigError naming an option Ipopt rejects.
  explicit IpoptSolver(const PlanOptions& opt);
  //! The application owns a MUMPS instance once it has solved: freed under mumps_mutex() (not taken
  //! with linear_solver "band", which never reaches MUMPS).
  ~IpoptSolver();
  IpoptSolver(const IpoptSolver&) = delete;
  IpoptSolver& operator=(const IpoptSolver&) = delete;

  //! Solves the NLP of `tr` within `bounds` from z0 (already inside the bounds). warm: Ipopt's warm
  //! start from `previous`'s multipliers (z_lower, z_upper, lambda). Re-uses Ipopt's structures
  //! (ReOptimizeTNLP) when the fixed variables are those of the previous solve. max_iter >= 0 caps
  //! the effective max_iter (PlanOptions::max_iter, or ipopt_int_options["max_iter"]) for this solve only.
  IpoptOutcome solve(HermiteSimpson& tr, const Bounds& bounds, const std::vector<double>& z0, bool warm,
                     const PlanResult* previous, int max_iter = -1);
  //! Ipopt's linear systems go to our banded LDLᵀ (linear_solver "band", not overridden, no RMS rows):
  //! an Ipopt solve then costs about what the interior point's does (docs/planner.md).
  bool uses_band() const noexcept { return band_; }

 private:
  bool derivative_test_;
  bool band_{false};  // Ipopt runs our MA27 (linear_solver "band", not overridden): no MUMPS lock
  int max_iter_;  // the effective max_iter: PlanOptions::max_iter or ipopt_int_options["max_iter"]
  Ipopt::SmartPtr<Ipopt::IpoptApplication> app_;
  Ipopt::SmartPtr<PtpNlp> nlp_;
  std::ostringstream journal_text_;
  bool optimized_once_{false};
  std::vector<char> fixed_signature_;  // which variables were fixed in the last solve
};

}  // namespace ddscara::planner::detail
