// Banded LU of the KKT matrix and its inertia by the banded LDLᵀ or MUMPS (see kkt_linear_algebra.hpp).
#include "kkt_linear_algebra.hpp"

#include "band_ldlt.hpp"

#include <dmumps_c.h>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <utility>

namespace ddscara::planner::detail {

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

namespace {

// The certificate's inertia by the banded LDLᵀ of band_ldlt.hpp after a reverse Cuthill-McKee ordering of
// the pattern. Undecided (MUMPS decides) when the ordered matrix is wider than kMaxCertificateBand (an
// active RMS row couples every point: the band would be dense), when a Bunch-Kaufman interchange had to
// fall back (no growth bound), or when a pivot block eigenvalue is within kZeroPivot of the largest entry
// (its sign is not trustworthy).
constexpr int kMaxCertificateBand = 64;
constexpr double kZeroPivot = 1e-10;

InertiaVerdict band_verdict(int dim, const std::vector<int>& rows, const std::vector<int>& cols,
                            const std::vector<double>& a, int rows_in) {
  if (dim == 0) return rows_in == 0 ? InertiaVerdict::Minimum : InertiaVerdict::NotMinimum;
  const long nnz = static_cast<long>(a.size());
  const std::vector<int> perm = rcm_order(dim, rows.data(), cols.data(), nnz);
  std::vector<int> iperm(static_cast<std::size_t>(dim));
  for (int k = 0; k < dim; ++k) iperm[static_cast<std::size_t>(perm[static_cast<std::size_t>(k)])] = k;
  const int m = band_width(rows.data(), cols.data(), nnz, iperm.data());
  if (m > kMaxCertificateBand) return InertiaVerdict::Undecided;
  const int wide = band_storage_width(dim, m);
  const auto ld = static_cast<std::size_t>(wide + 1);
  std::vector<double> ab(ld * static_cast<std::size_t>(dim), 0.0);
  double scale = 0.0;
  for (std::size_t t = 0; t < a.size(); ++t) {
    const int p = iperm[static_cast<std::size_t>(rows[t])], q = iperm[static_cast<std::size_t>(cols[t])];
    const int r = std::max(p, q), c = std::min(p, q);
    ab[static_cast<std::size_t>(c) * ld + static_cast<std::size_t>(r - c)] += a[t];
  }
  for (double v : ab) scale = std::max(scale, std::abs(v));
  if (!std::isfinite(scale)) return InertiaVerdict::Undecided;
  std::vector<int> swap(static_cast<std::size_t>(dim)), kind(swap.size()), extent(swap.size());
  const BandLdltInfo info = band_ldlt_factor(dim, wide, ab.data(), swap.data(), kind.data(), extent.data(),
                                             kBunchKaufmanAlpha, kZeroPivot * scale);
  if (info.fallbacks > 0 || info.zero > 0) return InertiaVerdict::Undecided;
  return info.negative == rows_in && info.positive == dim - rows_in ? InertiaVerdict::Minimum
                                                                    : InertiaVerdict::NotMinimum;
}

// MUMPS' symmetric indefinite LDLᵀ (INFOG(12) negative pivots), under mumps_mutex(); 0-based triplets.
bool mumps_verdict(int dim, const std::vector<int>& rows, const std::vector<int>& cols, std::vector<double> a,
                   int rows_in) {
  std::vector<int> irn(rows.size()), jcn(cols.size());
  for (std::size_t t = 0; t < rows.size(); ++t) {
    irn[t] = rows[t] + 1;
    jcn[t] = cols[t] + 1;
  }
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

}  // namespace

bool inertia_is_minimum(HermiteSimpson& tr, KktBuffers& buf, const std::vector<double>& z,
                        const std::vector<double>& lam, const std::vector<int>& pos_var,
                        const std::vector<int>& pos_con, int dim, InertiaMethod method, InertiaMethod* decided_by) {
  const int nnzj = tr.jacobian_nnz(), nnzh = tr.hessian_nnz(), m = tr.num_constraints();
  tr.jacobian_values(z.data(), buf.jv.data());
  tr.hessian_values(z.data(), 1.0, lam.data(), buf.hv.data());
  std::vector<int> rows, cols;
  std::vector<double> a;
  rows.reserve(static_cast<std::size_t>(nnzh + nnzj + dim));
  cols.reserve(rows.capacity());
  a.reserve(rows.capacity());
  auto push = [&](int i, int j, double v) {  // 0-based, any triangle, duplicates summed
    rows.push_back(i);
    cols.push_back(j);
    a.push_back(v);
  };
  for (int k = 0; k < nnzh; ++k) {
    const auto sk = static_cast<std::size_t>(k);
    const int i = pos_var[static_cast<std::size_t>(buf.hr[sk])], j = pos_var[static_cast<std::size_t>(buf.hc[sk])];
    if (i >= 0 && j >= 0) push(i, j, buf.hv[sk]);
  }
  int rows_in = 0;  // constraint rows in the system (limit rows left out have pos_con < 0)
  for (int i = 0; i < m; ++i) rows_in += pos_con[static_cast<std::size_t>(i)] >= 0 ? 1 : 0;
  for (int k = 0; k < nnzj; ++k) {
    const auto sk = static_cast<std::size_t>(k);
    const int c = pos_var[static_cast<std::size_t>(buf.jc[sk])];
    const int row = pos_con[static_cast<std::size_t>(buf.jr[sk])];
    if (c >= 0 && row >= 0) push(row, c, buf.jv[sk]);
  }
  for (int i = 0; i < dim; ++i) push(i, i, 0.0);
  if (method != InertiaMethod::Mumps) {
    const InertiaVerdict v = band_verdict(dim, rows, cols, a, rows_in);
    if (v != InertiaVerdict::Undecided || method == InertiaMethod::Band) {
      if (decided_by != nullptr) *decided_by = v == InertiaVerdict::Undecided ? InertiaMethod::Auto : InertiaMethod::Band;
      return v == InertiaVerdict::Minimum;
    }
  }
  if (decided_by != nullptr) *decided_by = InertiaMethod::Mumps;
  return mumps_verdict(dim, rows, cols, std::move(a), rows_in);
}

int kkt_bandwidth(const KktBuffers& buf, int nnzj, int nnzh, const std::vector<int>& pos_var,
                  const std::vector<int>& pos_con) noexcept {
  int kl = 0;
  for (int k = 0; k < nnzj; ++k) {
    const int c = pos_var[static_cast<std::size_t>(buf.jc[static_cast<std::size_t>(k)])];
    const int row = pos_con[static_cast<std::size_t>(buf.jr[static_cast<std::size_t>(k)])];
    if (c >= 0 && row >= 0) kl = std::max(kl, std::abs(row - c));
  }
  for (int k = 0; k < nnzh; ++k) {
    const int a = pos_var[static_cast<std::size_t>(buf.hr[static_cast<std::size_t>(k)])];
    const int b = pos_var[static_cast<std::size_t>(buf.hc[static_cast<std::size_t>(k)])];
    if (a >= 0 && b >= 0) kl = std::max(kl, std::abs(a - b));
  }
  return kl;
}

int place_banded(const HermiteSimpson& tr, const Bounds& bounds, std::vector<double>& z, std::vector<int>& pos_var,
                 std::vector<int>& pos_con) {
  pos_var.assign(static_cast<std::size_t>(tr.num_vars()), -1);
  pos_con.assign(static_cast<std::size_t>(tr.num_constraints()), -1);
  int dim = 0;
  auto place_point = [&](int p) {
    for (int j = kV * p; j < kV * (p + 1); ++j) {
      const auto sj = static_cast<std::size_t>(j);
      if (bounds.fixed(sj)) {
        z[sj] = bounds.x_l[sj];  // fixed: the (new) boundary value
      } else {
        pos_var[sj] = dim++;
      }
    }
  };
  place_point(0);
  for (int k = 0; k < tr.segments(); ++k) {
    place_point(2 * k + 1);
    for (int i = 0; i < HermiteSimpson::kConsPerSegment; ++i)
      pos_con[static_cast<std::size_t>(HermiteSimpson::kConsPerSegment * k + i)] = dim++;
    place_point(2 * k + 2);
  }
  return dim;
}

}  // namespace ddscara::planner::detail
