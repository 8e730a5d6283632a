#pragma once
// Private to src/planner: MA27's Fortran calling protocol (MA27ID / MA27AD / MA27BD / MA27CD, as Ipopt 3.11's
// Ma27TSolverInterface calls them through the HSL loader, HSLLoader.h) implemented by the banded LDLᵀ of
// band_ldlt.hpp, and its one-time registration with Ipopt (LSL_setMA27). Selected by
// PlanOptions::linear_solver = "band" (Ipopt `linear_solver ma27`, `linear_system_scaling none`).
//
// What each call keeps where (all state in the caller's arrays: re-entrant, thread-safe):
// - ma27ad (analysis): reverse Cuthill-McKee ordering of the pattern (1-based triplets, either triangle,
//   duplicates summed later); IKEEP (3 N) = perm (new -> old), inverse perm, then [2N] the storage band
//   `wide` = min(N - 1, 2 m) and [2N+1] the half-bandwidth m. NSTEPS = 1. INFO(5) = NZ + N (wide + 1) (LA
//   needed), INFO(6) = 8 + 4 N (LIW needed). IW, IW1: unused (Ipopt reallocates IW after this call).
//   IFLAG is ignored (the ordering is always computed).
// - ma27bd (factorization): sums the triplet values A(1..NZ) into the band at the end of A, factorizes
//   there with alpha = CNTL(1) (Bunch-Kaufman threshold; Ipopt's ma27_pivtol) and zero_tol = CNTL(3)
//   (absolute; a pivot eigenvalue of modulus <= CNTL(3) is a zero eigenvalue); IW = [N, wide, offset of the
//   band in A, magic, 0, 0, 0, 0, perm, swap, kind, extent]. MAXFRT = N (MA27CD's W then holds N values).
//   INFO(1): 0, 3 (singular: INFO(2) = rank), -3 (LIW too small: INFO(2) = needed), -4 (LA too small:
//   INFO(2) = needed), -1 (IKEEP not from ma27ad, or an entry outside the analysed pattern's band).
//   INFO(15) = negative eigenvalues (Ipopt's inertia); INFO(16) fallbacks, INFO(17) interchanges,
//   INFO(18) 2x2 pivots, INFO(19) zero eigenvalues, INFO(20) largest extent of L below the diagonal
//   (ours: MA27 leaves them unused). INFO(12), INFO(13) (compressions) are 0.
// - ma27cd (solve): needs only A, IW and W (N values); RHS is overwritten by the solution.
// - ma27id: ICNTL(1..30) = 0 but ICNTL(1) = ICNTL(2) = 6 (unused streams), CNTL(1) = 0.64 (Bunch-Kaufman),
//   CNTL(2) = 1, CNTL(3) = 0, CNTL(4..5) = 0.

namespace ddscara::planner::detail {

extern "C" {
void ddscara_ma27id(int* icntl, double* cntl);
void ddscara_ma27ad(int* n, int* nz, const int* irn, const int* icn, int* iw, int* liw, int* ikeep, int* iw1,
                    int* nsteps, int* iflag, int* icntl, double* cntl, int* info, double* ops);
void ddscara_ma27bd(int* n, int* nz, const int* irn, const int* icn, double* a, int* la, int* iw, int* liw,
                    int* ikeep, int* nsteps, int* maxfrt, int* iw1, int* icntl, double* cntl, int* info);
void ddscara_ma27cd(int* n, double* a, int* la, int* iw, int* liw, double* w, int* maxfrt, double* rhs, int* iw1,
                    int* nsteps, int* icntl, double* cntl);
}

//! Installs the four functions above as Ipopt's MA27 (LSL_setMA27), once per process (std::call_once).
//! Returns false, and installs nothing, if Ipopt already had an MA27 (a real HSL library loaded before the
//! first call): then "band" would not be ours, and the planner rejects it (ConfigError).
bool register_band_ma27();

}  // namespace ddscara::planner::detail
