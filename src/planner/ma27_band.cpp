// MA27's calling protocol on the banded LDLᵀ, and its registration with Ipopt 3.11's HSL loader.
// See ma27_band.hpp for what each call keeps in which array.
#include "ma27_band.hpp"

#include "band_ldlt.hpp"

#include <HSLLoader.h>

#include <algorithm>
#include <climits>
#include <cstring>
#include <mutex>
#include <type_traits>
#include <vector>

namespace ddscara::planner::detail {

namespace {
static_assert(std::is_same_v<ipfint, int>, "Ipopt's Fortran integer must be int");
constexpr int kHeader = 8;
constexpr int kMagic = 0x0dd5ca7a;
}  // namespace

extern "C" {

void ddscara_ma27id(int* icntl, double* cntl) {
  for (int i = 0; i < 30; ++i) icntl[i] = 0;
  icntl[0] = icntl[1] = 6;
  cntl[0] = kBunchKaufmanAlpha;
  cntl[1] = 1.0;
  cntl[2] = cntl[3] = cntl[4] = 0.0;
}

void ddscara_ma27ad(int* n, int* nz, const int* irn, const int* icn, int* /*iw*/, int* /*liw*/, int* ikeep,
                    int* /*iw1*/, int* nsteps, int* /*iflag*/, int* /*icntl*/, double* /*cntl*/, int* info,
                    double* ops) {
  std::fill(info, info + 20, 0);
  const int N = *n, NZ = *nz;
  if (N < 1) {
    info[0] = -1;
    info[1] = N;
    return;
  }
  if (NZ < 0) {
    info[0] = -2;
    info[1] = NZ;
    return;
  }
  std::vector<int> r, c;
  r.reserve(NZ);
  c.reserve(NZ);
  int out = 0;
  for (int t = 0; t < NZ; ++t) {
    if (irn[t] < 1 || irn[t] > N || icn[t] < 1 || icn[t] > N) {
      ++out;
      continue;
    }
    r.push_back(irn[t] - 1);
    c.push_back(icn[t] - 1);
  }
  const std::vector<int> perm = rcm_order(N, r.data(), c.data(), static_cast<long>(r.size()));
  int* iperm = ikeep + N;
  for (int k = 0; k < N; ++k) {
    ikeep[k] = perm[k];
    iperm[perm[k]] = k;
  }
  const int m = band_width(r.data(), c.data(), static_cast<long>(r.size()), iperm);
  const int wide = band_storage_width(N, m);
  ikeep[2 * N] = wide;
  if (N > 1) ikeep[2 * N + 1] = m;
  *nsteps = 1;
  const long la = static_cast<long>(NZ) + static_cast<long>(N) * (wide + 1);
  const long liw = kHeader + 4L * N;
  if (la > INT_MAX / 8 || liw > INT_MAX / 8) {  // Ipopt multiplies by its init factors (5)
    info[0] = -4;
    info[1] = INT_MAX;
    return;
  }
  if (out > 0) {  // MA27's warning: out-of-range entries ignored
    info[0] = 1;
    info[1] = out;
  }
  info[4] = static_cast<int>(la);
  info[5] = static_cast<int>(liw);
  *ops = static_cast<double>(N) * (m + 1.0) * (m + 1.0);
}

void ddscara_ma27bd(int* n, int* nz, const int* irn, const int* icn, double* a, int* la, int* iw, int* liw,
                    int* ikeep, int* /*nsteps*/, int* maxfrt, int* /*iw1*/, int* /*icntl*/, double* cntl,
                    int* info) {
  std::fill(info, info + 20, 0);
  const int N = *n, NZ = *nz;
  const int wide = ikeep[2 * N];
  if (wide < 0 || wide > std::max(0, N - 1)) {
    info[0] = -1;
    return;
  }
  const long ld = wide + 1L;
  const long band = N * ld;
  const long need_a = NZ + band, need_iw = kHeader + 4L * N;
  if (*liw < need_iw) {
    info[0] = -3;
    info[1] = static_cast<int>(need_iw);
    return;
  }
  if (*la < need_a) {
    info[0] = -4;
    info[1] = static_cast<int>(need_a);
    return;
  }
  const long off = *la - band;
  double* ab = a + off;
  std::fill(ab, ab + band, 0.0);
  const int* perm = ikeep;
  const int* iperm = ikeep + N;
  for (int t = 0; t < NZ; ++t) {
    const int i = irn[t] - 1, j = icn[t] - 1;
    if (i < 0 || i >= N || j < 0 || j >= N) continue;  // ignored, as in the analysis
    const int p = iperm[i], q = iperm[j];
    const int row = std::max(p, q), col = std::min(p, q);
    if (row - col > wide) {
      info[0] = -1;
      return;
    }
    ab[col * ld + (row - col)] += a[t];
  }
  iw[0] = N;
  iw[1] = wide;
  iw[2] = static_cast<int>(off);
  iw[3] = kMagic;
  iw[4] = iw[5] = iw[6] = iw[7] = 0;
  int* p_perm = iw + kHeader;
  int* p_swap = p_perm + N;
  int* p_kind = p_swap + N;
  int* p_ext = p_kind + N;
  std::memcpy(p_perm, perm, sizeof(int) * N);
  const BandLdltInfo fi = band_ldlt_factor(N, wide, ab, p_swap, p_kind, p_ext, cntl[0], std::max(0.0, cntl[2]));
  *maxfrt = N;
  if (fi.zero > 0) {
    info[0] = 3;
    info[1] = N - fi.zero;
  }
  info[14] = fi.negative;
  info[15] = fi.fallbacks;
  info[16] = fi.interchanges;
  info[17] = fi.two_by_two;
  info[18] = fi.zero;
  info[19] = fi.max_extent;
}

void ddscara_ma27cd(int* n, double* a, int* /*la*/, int* iw, int* /*liw*/, double* w, int* maxfrt, double* rhs,
                    int* /*iw1*/, int* /*nsteps*/, int* /*icntl*/, double* /*cntl*/) {
  const int N = *n;
  if (iw[3] != kMagic || iw[0] != N || *maxfrt < N) return;  // not factorized by ddscara_ma27bd
  const int wide = iw[1];
  const double* ab = a + iw[2];
  const int* perm = iw + kHeader;
  const int* swap = perm + N;
  const int* kind = swap + N;
  const int* ext = kind + N;
  for (int k = 0; k < N; ++k) w[k] = rhs[perm[k]];
  band_ldlt_solve(N, wide, ab, swap, kind, ext, w);
  for (int k = 0; k < N; ++k) rhs[perm[k]] = w[k];
}

}  // extern "C"

bool register_band_ma27() {
  static std::once_flag once;
  static bool ours = false;
  std::call_once(once, [] {
    if (LSL_isMA27available()) return;  // a real MA27 (HSL library) is already loaded: leave it
    LSL_setMA27(&ddscara_ma27ad, &ddscara_ma27bd, &ddscara_ma27cd, &ddscara_ma27id);
    ours = LSL_isMA27available() != 0;
  });
  return ours;
}

}  // namespace ddscara::planner::detail
