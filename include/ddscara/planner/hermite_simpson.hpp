#pragma once
//! Not real-time: allocates (the transcription's std::vector variables and sparsity patterns); offline.
//! Separated Hermite-Simpson transcription of the minimum-copper-loss PTP problem
//! (Liu et al. 2024, Section IV, eqs. 28-32; Kelly, "An Introduction to Trajectory Optimization",
//! SIAM Review 2017, Sec. 4 / Appendix B "Hermite-Simpson (separated)").
//!
//! Grid: N uniform segments of h = tm / N. Decision vector z: 2N+1 collocation points in time order
//! (knot 0, midpoint 0, knot 1, ..., knot N); point p occupies z[6p .. 6p+5] =
//! (θ1, θ2, θ̇1, θ̇2, τ1, τ2) — the state x of eq. (28) and the two motor torques.
//! Dynamics f(x, τ) = (θ̇, forward_dynamics(θ, θ̇, τ)) (eqs. 21-22 solved for θ̈, i.e. eqs. 26-27 for
//! any N with the friction they drop; Coulomb term smoothed by tanh(N θ̇ / width), see coulomb_sign).
//! Constraints, segment k (8 rows, rows 8k..8k+7):
//!   interpolation  x_m - (x_k + x_{k+1}) / 2 - h/8 (f_k - f_{k+1}) = 0            (rows 8k..8k+3)
//!   collocation    x_{k+1} - x_k - h/6 (f_k + 4 f_m + f_{k+1}) = 0               (rows 8k+4..8k+7)
//! Objective, eq. (29) by Simpson's rule on the same grid (the quadrature Hermite-Simpson implies):
//!   J = sum_k h/6 (L_k + 4 L_m + L_{k+1}),  L = k_phase * sum_i R_i (τ_i / Kt_i)².
//! Boundary conditions (30), state box (31) and torque limits (32) are variable bounds (see Planner).
//!
//! Optional inequality rows (TranscriptionLimits), appended after the 8N defect rows:
//!   current rate (issue 13): on segment k the torque interpolant is the quadratic through τ_k, τ_m,
//!     τ_{k+1} (collocation_trajectory.hpp), so dτ/dt is linear in t on the segment and its extremes
//!     are the one-sided end slopes (-3 τ_k + 4 τ_m - τ_{k+1}) / h and (τ_k - 4 τ_m + 3 τ_{k+1}) / h.
//!     Rows 8N + 4k + 2i + e (axis i, e = 0 start / 1 end of the segment) hold these slopes divided by
//!     Kt_i [A/s], bounded by ±max_current_rate: then |di/dt| <= max_current_rate holds on the whole
//!     interpolant (one-sided at the knots), not only at the points. Linear rows: no Hessian term.
//!   RMS current (issue 14): one row per axis, the Simpson sum Σ_p w_p (τ_i,p / Kt_i)² [A²·s] (the same
//!     quadrature as eq. 29's objective), bounded above by rms_current_i² (tm + rms_rest). Quadratic:
//!     its Hessian 2 w_p / Kt_i² λ_r falls on the τ_i diagonal entries the objective already has.
//!
//! Derivatives are exact: the accelerations, their gradient and Hessian at every point come from
//! the core's templated forward_dynamics evaluated on a second-order jet (detail/jet.hpp).
//! Sparsity: Jacobian 72 nonzeros per segment; Hessian of the Lagrangian block diagonal, one dense
//! 5x5 block (lower triangle, 15 nonzeros) per point over (θ2, θ̇1, θ̇2, τ1, τ2) — θ1 never enters f.

#include <ddscara/core/scara_model.hpp>
#include <ddscara/core/types.hpp>

#include <Eigen/Core>

#include <vector>

namespace ddscara::planner {

//! Optional inequality rows of the transcription (see the header comment). Default: none.
struct TranscriptionLimits {
  //! |di_i/dt| bound on the torque interpolant's current τ_i / Kt_i [A/s]; 0 or +inf: no rows.
  double max_current_rate{0.0};
  //! Per-axis continuous current Ic_i [A] of the RMS rows ∫ i_i² dt <= Ic_i² (tm + rms_rest); false: no rows.
  bool rms_rows{false};
  JointVec<> rms_current{JointVec<>::Zero()};
  double rms_rest{0.0};  ///< Rest [s] after the move that belongs to its duty cycle (zero current).
};

class HermiteSimpson {
 public:
  static constexpr int kVarsPerPoint = 6;    ///< θ1, θ2, θ̇1, θ̇2, τ1, τ2.
  static constexpr int kActive = 5;          ///< Variables that enter f: θ2, θ̇1, θ̇2, τ1, τ2.
  static constexpr int kConsPerSegment = 8;  ///< 4 interpolation + 4 collocation rows.
  static constexpr int kJacPerSegment = 72;
  static constexpr int kHessPerPoint = 15;

  //! model: the arm; segments N >= 1; tm [s] > 0; coulomb_width [rad/s, motor side] > 0.
  //! Throws ConfigError for bad arguments.
  //! limits: optional inequality rows (max_current_rate >= 0, rms_current > 0 and rms_rest >= 0, finite).
  HermiteSimpson(const ScaraModel& model, int segments, double tm, double coulomb_width,
                 const TranscriptionLimits& limits = {});

  int segments() const noexcept { return n_; }
  int num_points() const noexcept { return 2 * n_ + 1; }
  int num_vars() const noexcept { return kVarsPerPoint * num_points(); }
  //! All rows: the 8N defects, then the current-rate rows, then the RMS rows.
  int num_constraints() const noexcept { return num_defects() + num_rate_rows() + num_rms_rows(); }
  int num_defects() const noexcept { return kConsPerSegment * n_; }  ///< Equality rows (= 0).
  int num_rate_rows() const noexcept { return rate_on_ ? 4 * n_ : 0; }  ///< 2 per segment and axis.
  int num_rms_rows() const noexcept { return limits_.rms_rows ? 2 : 0; }  ///< 1 per axis.
  int first_rate_row() const noexcept { return num_defects(); }
  int first_rms_row() const noexcept { return num_defects() + num_rate_rows(); }
  int jacobian_nnz() const noexcept { return kJacPerSegment * n_ + 3 * num_rate_rows() + num_rms_rows() * num_points(); }
  //! Row bounds g_l <= g(z) <= g_u (defects 0; rate ±max_current_rate; RMS -inf .. Ic² (tm + rest)).
  //! inf is the value used for a missing bound (Ipopt's 1e20 by default).
  void constraint_bounds(double* gl, double* gu, double inf = 1e20) const noexcept;
  //! Upper bound of the RMS row of axis i: Ic_i² (tm + rest) [A²·s] (0 when the rows are off).
  double rms_budget(int axis) const noexcept;
  const TranscriptionLimits& limits() const noexcept { return limits_; }
  int hessian_nnz() const noexcept { return kHessPerPoint * num_points(); }
  double tm() const noexcept { return tm_; }  ///< [s]
  double h() const noexcept { return h_; }    ///< Segment length [s].
  double coulomb_width() const noexcept { return width_; }
  const ScaraModel& model() const noexcept { return model_; }
  //! Simpson weight of point p in J = sum_p w_p L_p [s].
  double weight(int p) const noexcept { return w_[static_cast<std::size_t>(p)]; }
  //! Time of point p [s] (p even: knot p/2, odd: midpoint).
  double time(int p) const noexcept { return 0.5 * h_ * p; }

  //! Loss per axis [J] of z (the Simpson sum of eq. 29).
  JointVec<> loss_per_axis(const double* z) const noexcept;
  double objective(const double* z) const noexcept;
  void objective_gradient(const double* z, double* grad) const noexcept;
  //! The constraint values at z: the 8N defects, then the limit rows.
  void constraints(const double* z, double* g) noexcept;
  //! Jacobian of the constraints: structure (rows, cols; zero-based) or values, same order.
  void jacobian_structure(int* rows, int* cols) const noexcept;
  void jacobian_values(const double* z, double* values) noexcept;
  //! Lower triangle of σ ∇²J + Σ λ_r ∇²g_r: structure or values, same order.
  void hessian_structure(int* rows, int* cols) const noexcept;
  void hessian_values(const double* z, double sigma, const double* lambda, double* values) noexcept;

  //! Accelerations θ̈ [rad/s²] at point p of z (double evaluation of the dynamics).
  JointVec<> acceleration(const double* z, int p) const noexcept;

 private:
  struct PointDerivs {
    double a[2]{0.0, 0.0};        // accelerations
    double ja[2][kActive]{};      // d a_i / d active_j
    double ha[2][kHessPerPoint]{};  // Hessian of a_i, packed upper triangle
  };
  void update_derivs(const double* z) noexcept;
  template <typename Emit>
  void jacobian_entries(const PointDerivs* d, Emit&& emit) const noexcept;
  template <typename Emit>
  void limit_entries(const double* z, Emit&& emit) const noexcept;
  void limit_rows(const double* z, double* g) const noexcept;

  ScaraModel model_;
  TranscriptionLimits limits_;
  bool rate_on_{false};
  int n_;
  double tm_, h_, width_;
  std::vector<double> w_;
  JointVec<> loss_coeff_;  // k_phase R_i / Kt_i²
  std::vector<PointDerivs> derivs_;
  std::vector<double> derivs_z_;  // z at which derivs_ were computed
  bool derivs_valid_{false};
};

}  // namespace ddscara::planner
