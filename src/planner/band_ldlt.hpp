#pragma once
// Private to src/planner: a symmetric indefinite LDLᵀ of a banded matrix with Bunch-Kaufman 1x1 / 2x2
// pivots and its inertia (Sylvester's law of inertia: A = P L D Lᵀ Pᵀ has the inertia of D), plus the
// reverse Cuthill-McKee ordering that makes a sparse symmetric pattern banded. The linear solver behind
// Ipopt's `linear_solver ma27` hook (ma27_band.cpp) and its tests use it; all state lives in the caller's
// arrays (no allocation in band_ldlt_factor / band_ldlt_solve).

#include <vector>

namespace ddscara::planner::detail {

//! Storage: the lower triangle of the n x n matrix within `wide` sub-diagonals, column-major with leading
//! dimension wide + 1: element (i, j), j <= i <= j + wide, at ab[j (wide + 1) + i - j]. The input matrix
//! must have half-bandwidth m <= wide (entries below that are zero, including the unused tail of the last
//! columns); wide > m leaves room for the fill of symmetric interchanges (wide = 2 m in ma27_band.cpp).
struct BandLdltInfo {
  int positive{0};   //!< n+: positive eigenvalues of D (= of A)
  int negative{0};   //!< n-
  int zero{0};       //!< n0: pivots with |eigenvalue of the block| <= zero_tol (solved as 0, see below)
  int two_by_two{0}; //!< number of 2x2 pivots taken
  int interchanges{0};  //!< symmetric interchanges performed
  //! Steps at which the Bunch-Kaufman choice needed an interchange whose fill would leave the storage band
  //! (the candidate's column reaches below row k + wide). The fallback: among the candidates r whose
  //! interchange fits, the one with the largest |a_rk| (λ_e); the diagonal a_kk as a 1x1 pivot if
  //! |a_kk| >= alpha λ_e, else the 2x2 pivot (k, r) if λ_e > zero_tol, else a_kk if nonzero, else a zero
  //! pivot. No growth bound holds for these steps; the inertia is exact (Sylvester) unless a zero pivot is
  //! taken: that step discards its column (and a singular 2x2 block its two), so the rest of the inertia is
  //! not exact either - the factorization is then reported singular (zero > 0), as MA27 does. The count lets a
  //! caller widen the band. A 2x2 pivot needs wide >= m + 1 (room for column k+1's fill in column k).
  int fallbacks{0};
  int max_extent{0};  //!< largest row distance below the diagonal the factor L reached (<= wide)
};

//! Bunch-Kaufman's threshold (1 + √17) / 8: the largest alpha band_ldlt_factor takes, the one with bounded
//! element growth.
inline constexpr double kBunchKaufmanAlpha = 0.6403882032022076;

//! The storage band for a matrix of half-bandwidth m (n x n): 2 m sub-diagonals, room for the fill of
//! the symmetric interchanges, at most n - 1.
inline int band_storage_width(int n, int m) noexcept { return 2L * m < n - 1 ? 2 * m : n - 1; }

//! Factorizes in place. alpha: the Bunch-Kaufman threshold in (0, 0.6404] (BK's optimum (1 + √17) / 8;
//! smaller accepts smaller diagonal pivots: fewer interchanges, larger growth; MA27's CNTL(1)); values
//! outside are clamped. zero_tol >= 0: a pivot block eigenvalue of modulus <= zero_tol counts as zero
//! (the step then eliminates nothing: A is reported singular, and the solve returns 0 in those components).
//! Output arrays (n ints each): swap[k] the index interchanged with k at step k (LAPACK's sequential
//! convention, swap[k] >= k), kind[k] = 1 (1x1 pivot), 2 (first row of a 2x2 pivot), 0 (its second row),
//! extent[k] the last row of L's column k. noexcept, no allocation.
BandLdltInfo band_ldlt_factor(int n, int wide, double* ab, int* swap, int* kind, int* extent, double alpha,
                              double zero_tol) noexcept;

//! Solves A x = b in place with band_ldlt_factor's output (zero pivots give 0 in their components).
void band_ldlt_solve(int n, int wide, const double* ab, const int* swap, const int* kind, const int* extent,
                     double* b) noexcept;

//! Reverse Cuthill-McKee ordering of the graph of a symmetric pattern given as 0-based (row, col) pairs
//! (either triangle, duplicates and diagonal entries allowed): perm[new] = old. Each connected component
//! starts from a pseudo-peripheral node (George-Liu: repeated breadth-first search from a node of
//! minimum degree in the last level until the eccentricity stops growing); neighbours are visited by
//! increasing degree. Configuration-time (allocates).
std::vector<int> rcm_order(int n, const int* rows, const int* cols, long nnz);

//! Half-bandwidth max |iperm[r] - iperm[c]| of the pattern under the ordering (iperm[old] = new).
int band_width(const int* rows, const int* cols, long nnz, const int* iperm) noexcept;

}  // namespace ddscara::planner::detail
