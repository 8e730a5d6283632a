// Banded symmetric indefinite LDLᵀ (Bunch-Kaufman pivoting restricted to the storage band) and the
// reverse Cuthill-McKee ordering. See band_ldlt.hpp.
#include "band_ldlt.hpp"

#include <algorithm>
#include <cmath>
#include <utility>

namespace ddscara::planner::detail {

namespace {


// Element (i, j), j <= i <= j + wide, of the lower band.
inline double& el(double* ab, long ld, int i, int j) noexcept { return ab[j * ld + (i - j)]; }
inline const double& el(const double* ab, long ld, int i, int j) noexcept { return ab[j * ld + (i - j)]; }

// Symmetric interchange of rows/columns p < q of the active matrix (rows and columns >= k, k <= p), the
// lower triangle only. extent[] is kept an upper bound of each active column's last nonzero row; the
// caller has checked that the fill stays in the band (extent[q] <= k + wide).
void interchange(double* ab, long ld, int k, int p, int q, int* extent) noexcept {
  for (int c = k; c < p; ++c) std::swap(el(ab, ld, p, c), el(ab, ld, q, c));
  std::swap(el(ab, ld, p, p), el(ab, ld, q, q));
  for (int i = p + 1; i < q; ++i) {
    std::swap(el(ab, ld, i, p), el(ab, ld, q, i));
    if (el(ab, ld, q, i) != 0.0) extent[i] = std::max(extent[i], q);
  }
  const int lim = std::max(extent[p], extent[q]);
  for (int i = q + 1; i <= lim; ++i) std::swap(el(ab, ld, i, p), el(ab, ld, i, q));
  const int ep = std::max(extent[q], q), eq = std::max(extent[p], q);
  extent[p] = ep;
  extent[q] = eq;
}

void count(double lambda, double zero_tol, BandLdltInfo& info) noexcept {
  if (lambda > zero_tol)
    ++info.positive;
  else if (lambda < -zero_tol)
    ++info.negative;
  else
    ++info.zero;
}

// A zero pivot at k: nothing is eliminated (column below the diagonal cleared, D = 0).
void zero_pivot(double* ab, long ld, int k, int* extent, BandLdltInfo& info) noexcept {
  double* col = &el(ab, ld, k, k);
  for (int i = 0; i <= extent[k] - k; ++i) col[i] = 0.0;
  extent[k] = k;
  ++info.zero;
}

void eliminate_1x1(double* ab, long ld, int k, int* extent) noexcept {
  double* col = &el(ab, ld, k, k);
  const double d = col[0], inv = 1.0 / d;
  const int e = extent[k];
  for (int i = 1; i <= e - k; ++i) col[i] *= inv;
  for (int j = k + 1; j <= e; ++j) {
    const double lj = col[j - k];
    if (lj == 0.0) continue;
    const double c = lj * d;
    double* cj = &el(ab, ld, j, j);
    const double* li = col + (j - k);
    for (int i = 0; i <= e - j; ++i) cj[i] -= li[i] * c;
    extent[j] = std::max(extent[j], e);
  }
}

// 2x2 pivot on rows k, k+1 (D = [a b; b c], det != 0); both L columns reach e = max extent (<= k + wide).
void eliminate_2x2(double* ab, long ld, int k, int* extent) noexcept {
  double* c0 = &el(ab, ld, k, k);
  double* c1 = &el(ab, ld, k + 1, k + 1);
  const double a = c0[0], b = c0[1], c = c1[0], det = a * c - b * b;
  const int e = std::max(extent[k], extent[k + 1]);
  for (int i = k + 2; i <= e; ++i) {
    const double w1 = c0[i - k], w2 = c1[i - k - 1];
    c0[i - k] = (c * w1 - b * w2) / det;
    c1[i - k - 1] = (a * w2 - b * w1) / det;
  }
  for (int j = k + 2; j <= e; ++j) {
    const double l1 = c0[j - k], l2 = c1[j - k - 1];
    const double w1 = a * l1 + b * l2, w2 = b * l1 + c * l2;
    if (w1 == 0.0 && w2 == 0.0) continue;
    double* cj = &el(ab, ld, j, j);
    const double* m1 = c0 + (j - k);
    const double* m2 = c1 + (j - k - 1);
    for (int i = 0; i <= e - j; ++i) cj[i] -= m1[i] * w1 + m2[i] * w2;
    extent[j] = std::max(extent[j], e);
  }
  extent[k] = extent[k + 1] = e;
}

// Eigenvalues of [a b; b c].
std::pair<double, double> eig2(double a, double b, double c) noexcept {
  const double h = 0.5 * (a + c), r = std::hypot(0.5 * (a - c), b);
  return {h + r, h - r};
}

}  // namespace

BandLdltInfo band_ldlt_factor(int n, int wide, double* ab, int* swap, int* kind, int* extent, double alpha,
                              double zero_tol) noexcept {
  BandLdltInfo info;
  const long ld = wide + 1L;
  alpha = std::clamp(std::isnan(alpha) ? kBunchKaufmanAlpha : alpha, 0.0, kBunchKaufmanAlpha);
  for (int j = 0; j < n; ++j) {
    int e = std::min(n - 1, j + wide);
    while (e > j && el(ab, ld, e, j) == 0.0) --e;
    extent[j] = e;
  }
  int k = 0;
  while (k < n) {
    swap[k] = k;
    kind[k] = 1;
    const double akk = std::abs(el(ab, ld, k, k));
    double lambda = 0.0;
    int r = k;
    for (int i = k + 1; i <= extent[k]; ++i) {
      const double v = std::abs(el(ab, ld, i, k));
      if (v > lambda) {
        lambda = v;
        r = i;
      }
    }
    if (std::max(akk, lambda) <= zero_tol) {
      zero_pivot(ab, ld, k, extent, info);
      ++k;
      continue;
    }
    enum class Choice { kDiag, kSwap1, kTwo } choice = Choice::kDiag;
    if (akk < alpha * lambda || akk == 0.0) {  // a zero diagonal is never a pivot (also with alpha = 0)
      double sigma = 0.0;
      for (int c = k; c < r; ++c) sigma = std::max(sigma, std::abs(el(ab, ld, r, c)));
      for (int i = r + 1; i <= extent[r]; ++i) sigma = std::max(sigma, std::abs(el(ab, ld, i, r)));
      const double arr = std::abs(el(ab, ld, r, r));
      if (akk > 0.0 && akk * sigma >= alpha * lambda * lambda)
        choice = Choice::kDiag;
      else if (arr > 0.0 && arr >= alpha * sigma)
        choice = Choice::kSwap1;
      else
        choice = Choice::kTwo;
      if (choice != Choice::kDiag && extent[r] > k + wide) {  // the interchange's fill leaves the band
        ++info.fallbacks;
        // Among the candidates whose interchange fits (extent <= k + wide; k + 1 always does when
        // extent[k+1] <= k + wide), the largest |a_rk|.
        double lam_e = 0.0;
        int re = k;
        for (int i = k + 1; i <= extent[k]; ++i) {
          const double v = std::abs(el(ab, ld, i, k));
          if (v > lam_e && extent[i] <= k + wide) {
            lam_e = v;
            re = i;
          }
        }
        if (akk > zero_tol && akk >= alpha * lam_e) {
          choice = Choice::kDiag;
        } else if (lam_e > zero_tol) {
          choice = Choice::kTwo;
          r = re;
        } else if (akk > zero_tol) {
          choice = Choice::kDiag;
        } else {
          zero_pivot(ab, ld, k, extent, info);
          ++k;
          continue;
        }
      }
    }
    if (choice == Choice::kTwo) {
      if (r != k + 1) {
        interchange(ab, ld, k, k + 1, r, extent);
        ++info.interchanges;
      }
      swap[k + 1] = r;
      kind[k] = 2;
      kind[k + 1] = 0;
      const double a = el(ab, ld, k, k), b = el(ab, ld, k + 1, k), c = el(ab, ld, k + 1, k + 1);
      const auto [l1, l2] = eig2(a, b, c);
      ++info.two_by_two;
      if (a * c - b * b == 0.0) {  // exactly singular block (fallback only): eliminate nothing
        // Rank <= 1: one eigenvalue is 0 whatever eig2's rounding gives (the step eliminates nothing, so
        // the rest of the inertia is not exact either: reported as singular, as MA27 would).
        const double big = std::abs(l1) >= std::abs(l2) ? l1 : l2;
        count(big, zero_tol, info);
        ++info.zero;
        for (int i = 0; i <= 1; ++i) {
          double* col = &el(ab, ld, k + i, k + i);
          for (int t = 0; t <= extent[k + i] - k - i; ++t) col[t] = 0.0;
          extent[k + i] = k + i;
        }
        el(ab, ld, k, k) = a;
        el(ab, ld, k + 1, k) = b;
        el(ab, ld, k + 1, k + 1) = c;
        extent[k] = k + 1;
      } else {
        count(l1, zero_tol, info);
        count(l2, zero_tol, info);
        eliminate_2x2(ab, ld, k, extent);
      }
      info.max_extent = std::max(info.max_extent, extent[k] - k);
      k += 2;
      continue;
    }
    if (choice == Choice::kSwap1) {
      interchange(ab, ld, k, k, r, extent);
      swap[k] = r;
      ++info.interchanges;
    }
    const double d = el(ab, ld, k, k);
    if (std::abs(d) <= zero_tol) {
      zero_pivot(ab, ld, k, extent, info);
    } else {
      count(d, zero_tol, info);
      eliminate_1x1(ab, ld, k, extent);
      info.max_extent = std::max(info.max_extent, extent[k] - k);
    }
    ++k;
  }
  return info;
}

void band_ldlt_solve(int n, int wide, const double* ab, const int* swap, const int* kind, const int* extent,
                     double* b) noexcept {
  const long ld = wide + 1L;
  // L: the sequence P_k L_k (LAPACK's convention: the interchange of step k acts on the rows not yet
  // eliminated only).
  for (int k = 0; k < n;) {
    const double* c0 = &el(ab, ld, k, k);
    if (kind[k] == 1) {
      if (swap[k] != k) std::swap(b[k], b[swap[k]]);
      const double bk = b[k];
      if (bk != 0.0)
        for (int i = k + 1; i <= extent[k]; ++i) b[i] -= c0[i - k] * bk;
      ++k;
    } else {
      if (swap[k + 1] != k + 1) std::swap(b[k + 1], b[swap[k + 1]]);
      const double* c1 = &el(ab, ld, k + 1, k + 1);
      const double b1 = b[k], b2 = b[k + 1];
      for (int i = k + 2; i <= extent[k]; ++i) b[i] -= c0[i - k] * b1 + c1[i - k - 1] * b2;
      k += 2;
    }
  }
  // D
  for (int k = 0; k < n;) {
    if (kind[k] == 1) {
      const double d = el(ab, ld, k, k);
      b[k] = d != 0.0 ? b[k] / d : 0.0;
      ++k;
    } else {
      const double a = el(ab, ld, k, k), s = el(ab, ld, k + 1, k), c = el(ab, ld, k + 1, k + 1);
      const double det = a * c - s * s, b1 = b[k], b2 = b[k + 1];
      b[k] = det != 0.0 ? (c * b1 - s * b2) / det : 0.0;
      b[k + 1] = det != 0.0 ? (a * b2 - s * b1) / det : 0.0;
      k += 2;
    }
  }
  // Lᵀ, then the interchanges back in reverse order.
  for (int k = n - 1; k >= 0;) {
    if (kind[k] == 0) {  // 2x2 block (k-1, k)
      const int f = k - 1;
      const double* c0 = &el(ab, ld, f, f);
      const double* c1 = &el(ab, ld, k, k);
      double s1 = b[f], s2 = b[k];
      for (int i = k + 1; i <= extent[f]; ++i) {
        s1 -= c0[i - f] * b[i];
        s2 -= c1[i - k] * b[i];
      }
      b[f] = s1;
      b[k] = s2;
      if (swap[k] != k) std::swap(b[k], b[swap[k]]);
      k -= 2;
    } else {
      const double* c0 = &el(ab, ld, k, k);
      double s = b[k];
      for (int i = k + 1; i <= extent[k]; ++i) s -= c0[i - k] * b[i];
      b[k] = s;
      if (swap[k] != k) std::swap(b[k], b[swap[k]]);
      --k;
    }
  }
}

std::vector<int> rcm_order(int n, const int* rows, const int* cols, long nnz) {
  // Adjacency (CSR) without the diagonal and duplicates.
  std::vector<int> deg(n + 1, 0);
  for (long t = 0; t < nnz; ++t)
    if (rows[t] != cols[t]) {
      ++deg[rows[t]];
      ++deg[cols[t]];
    }
  std::vector<long> start(n + 1, 0);
  for (int i = 0; i < n; ++i) start[i + 1] = start[i] + deg[i];
  std::vector<int> adj(start[n]);
  std::vector<long> fill(start.begin(), start.end() - 1);
  for (long t = 0; t < nnz; ++t)
    if (rows[t] != cols[t]) {
      adj[fill[rows[t]]++] = cols[t];
      adj[fill[cols[t]]++] = rows[t];
    }
  for (int i = 0; i < n; ++i) {
    auto b = adj.begin() + start[i], e = adj.begin() + start[i + 1];
    std::sort(b, e);
    deg[i] = static_cast<int>(std::unique(b, e) - b);
  }
  std::vector<int> level(n, -1), order, queue;
  order.reserve(n);
  queue.reserve(n);
  std::vector<char> done(n, 0);
  // Breadth-first levels from s over the nodes not yet ordered; returns (eccentricity, a minimum-degree
  // node of the last level); fills `queue` with the component.
  auto bfs = [&](int s) {
    for (int v : queue) level[v] = -1;
    queue.clear();
    queue.push_back(s);
    level[s] = 0;
    for (std::size_t h = 0; h < queue.size(); ++h) {
      const int v = queue[h];
      for (long t = start[v]; t < start[v] + deg[v]; ++t) {
        const int w = adj[t];
        if (!done[w] && level[w] < 0) {
          level[w] = level[v] + 1;
          queue.push_back(w);
        }
      }
    }
    const int ecc = level[queue.back()];
    int best = queue.back();
    for (int v : queue)
      if (level[v] == ecc && deg[v] < deg[best]) best = v;
    return std::pair<int, int>{ecc, best};
  };
  std::vector<int> nbr;
  for (int seed = 0; seed < n; ++seed) {
    if (done[seed]) continue;
    // The component's minimum-degree node, then George-Liu's pseudo-peripheral search.
    bfs(seed);
    int s = seed;
    for (int v : queue)
      if (deg[v] < deg[s]) s = v;
    auto [ecc, far] = bfs(s);
    for (int it = 0; it < 50; ++it) {
      auto [ecc2, far2] = bfs(far);
      if (ecc2 <= ecc) {
        s = far;
        break;
      }
      s = far;
      ecc = ecc2;
      far = far2;
    }
    for (int v : queue) level[v] = -1;
    queue.clear();
    // Cuthill-McKee from s.
    const std::size_t first = order.size();
    order.push_back(s);
    done[s] = 1;
    for (std::size_t h = first; h < order.size(); ++h) {
      const int v = order[h];
      nbr.clear();
      for (long t = start[v]; t < start[v] + deg[v]; ++t)
        if (!done[adj[t]]) nbr.push_back(adj[t]);
      std::stable_sort(nbr.begin(), nbr.end(), [&](int x, int y) { return deg[x] < deg[y]; });
      for (int w : nbr) {
        done[w] = 1;
        order.push_back(w);
      }
    }
  }
  std::reverse(order.begin(), order.end());
  return order;
}

int band_width(const int* rows, const int* cols, long nnz, const int* iperm) noexcept {
  int m = 0;
  for (long t = 0; t < nnz; ++t) m = std::max(m, std::abs(iperm[rows[t]] - iperm[cols[t]]));
  return m;
}

}  // namespace ddscara::planner::detail
