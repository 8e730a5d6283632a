#pragma once
// Private to src/planner: the linear algebra of the Newton-KKT path and the certificate - a banded
// LU with partial pivoting for the time-ordered KKT matrix, and the inertia of the KKT matrix from
// a banded symmetric indefinite LDLᵀ (band_ldlt.hpp), MUMPS' where that one is undecided.

#include "planner_detail.hpp"

#include <vector>

namespace ddscara::planner::detail {

// Banded LU with partial pivoting, in LAPACK's dgbtrf storage (column j holds rows j - kl - ku .. j + kl
// at ab[kl + ku + i - j + ldab j], ldab = 2 kl + ku + 1, the top kl rows for fill-in; ipiv 0-based).
// Written out instead of calling LAPACK: at this bandwidth (~25) dgbtrf runs its unblocked dgbtf2,
// whose per-column BLAS calls (dger, idamax, dswap) cost more than the arithmetic (perf: 40 % of a warm
// re-solve). Returns false for an exactly singular pivot.
bool band_lu(int n, int kl, int ku, double* ab, int ldab, int* ipiv) noexcept;
//! Solves A x = b in place with band_lu's factors.
void band_solve(int n, int kl, int ku, const double* ab, int ldab, const int* ipiv, double* b) noexcept;

//! The time-interleaved (banded) layout of the KKT matrix [H Jᵀ; J 0]: point 2k, point 2k+1, the 8 rows of
//! segment k, point 2k+2, ... pos_var[j] / pos_con[i] become each free variable's / defect row's position
//! (-1: fixed variable, or a limit row, not in the system); fixed variables get their bound value in z.
//! Returns the system's dimension. pos_var and pos_con are resized (no allocation once they have the size).
int place_banded(const HermiteSimpson& tr, const Bounds& bounds, std::vector<double>& z, std::vector<int>& pos_var,
                 std::vector<int>& pos_con);

//! Half-bandwidth of the KKT matrix over the variables and rows placed by pos_var / pos_con (entries < 0 are
//! not in the system), from the actual Jacobian and Hessian patterns held by `buf` (KktBuffers::load).
int kkt_bandwidth(const KktBuffers& buf, int nnzj, int nnzh, const std::vector<int>& pos_var,
                  const std::vector<int>& pos_con) noexcept;

//! How the certificate's inertia is computed. Auto: the banded LDLᵀ of band_ldlt.hpp (Bunch-Kaufman, after a
//! reverse Cuthill-McKee ordering; no lock), and MUMPS when it is undecided (band wider than 64 after the
//! ordering, e.g. an active RMS row; an interchange fallback; a pivot within 1e-10 of the largest entry).
//! Band / Mumps: only that one (tests; Band reports an undecided case as not a minimum).
enum class InertiaMethod { Auto, Band, Mumps };
enum class InertiaVerdict { Minimum, NotMinimum, Undecided };

//! Second-order sufficiency at a KKT point: the KKT matrix [H Jᵀ; J 0] (H the Hessian of the
//! Lagrangian at (z, λ)) over the variables with pos_var[j] >= 0 and the rows at pos_con must have
//! exactly as many negative eigenvalues as rows in the system (those with pos_con >= 0: the defects; the limit
//! rows are not in it) and positive ones for the rest (reduced Hessian positive definite, J full
//! rank). Inertia as `method` says (MUMPS: INFOG(12), under mumps_mutex()); decided_by (if not null) says which
//! one decided (Auto: Band undecided). `buf` must hold tr's sparsity (KktBuffers::load); its values are overwritten.
bool inertia_is_minimum(HermiteSimpson& tr, KktBuffers& buf, const std::vector<double>& z,
                        const std::vector<double>& lam, const std::vector<int>& pos_var,
                        const std::vector<int>& pos_con, int dim, InertiaMethod method = InertiaMethod::Auto,
                        InertiaMethod* decided_by = nullptr);

}  // namespace ddscara::planner::detail
