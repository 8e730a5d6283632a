// The banded LDLᵀ (src/planner/band_ldlt.hpp) and its MA27 protocol (ma27_band.hpp) against dense
// references: inertia from Eigen's SelfAdjointEigenSolver (eigenvalue signs), solutions by their residual.
#include "planner/band_ldlt.hpp"
#include "planner/ma27_band.hpp"

#include <Eigen/Dense>
#include <gtest/gtest.h>

#include <algorithm>
#include <numeric>
#include <random>
#include <vector>

using ddscara::planner::detail::band_ldlt_factor;
using ddscara::planner::detail::band_ldlt_solve;
using ddscara::planner::detail::band_width;
using ddscara::planner::detail::BandLdltInfo;
using ddscara::planner::detail::rcm_order;

namespace {

struct Inertia {
  int pos, neg, zero;
};

// Eigenvalue signs, |λ| <= tol counted as zero (the test matrices have a wide gap around tol).
Inertia dense_inertia(const Eigen::MatrixXd& A, double tol) {
  const Eigen::VectorXd ev = Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(A).eigenvalues();
  Inertia r{0, 0, 0};
  for (double v : ev) (v > tol ? r.pos : v < -tol ? r.neg : r.zero) += 1;
  return r;
}

struct Factored {
  int n, wide;
  std::vector<double> ab;
  std::vector<int> swap, kind, extent;
  BandLdltInfo info;
};

// Packs the lower band of A (half-bandwidth <= m) into storage `wide` >= m and factorizes.
Factored factor(const Eigen::MatrixXd& A, int wide, double alpha, double zero_tol) {
  const int n = static_cast<int>(A.rows());
  Factored f{n, wide, std::vector<double>(static_cast<std::size_t>(n) * (wide + 1), 0.0), std::vector<int>(n),
             std::vector<int>(n), std::vector<int>(n), {}};
  for (int j = 0; j < n; ++j)
    for (int i = j; i < n; ++i) {
      if (A(i, j) == 0.0) continue;
      EXPECT_LE(i - j, wide) << "test matrix wider than the storage";
      f.ab[static_cast<std::size_t>(j) * (wide + 1) + (i - j)] = A(i, j);
    }
  f.info = band_ldlt_factor(n, wide, f.ab.data(), f.swap.data(), f.kind.data(), f.extent.data(), alpha, zero_tol);
  return f;
}

Eigen::VectorXd solve(const Factored& f, const Eigen::VectorXd& b) {
  Eigen::VectorXd x = b;
  band_ldlt_solve(f.n, f.wide, f.ab.data(), f.swap.data(), f.kind.data(), f.extent.data(), x.data());
  return x;
}

Eigen::MatrixXd random_band(int n, int m, std::mt19937& rng, double diag_scale) {
  std::normal_distribution<double> N01(0.0, 1.0);
  Eigen::MatrixXd A = Eigen::MatrixXd::Zero(n, n);
  for (int j = 0; j < n; ++j)
    for (int i = j; i <= std::min(n - 1, j + m); ++i) A(i, j) = A(j, i) = (i == j ? diag_scale : 1.0) * N01(rng);
  return A;
}

// [H Jᵀ; J 0] of a chain of nv-variable blocks with nc constraints per block coupling neighbours, interleaved
// (block k's constraints, then its variables): banded, with zero diagonals on the constraint rows that come
// first, so the factorization must pivot.
// Expected inertia (n_var, n_con, 0) when H is positive definite and J has full row rank.
Eigen::MatrixXd kkt_chain(int blocks, int nv, int nc, std::mt19937& rng, std::vector<int>* con_rows = nullptr) {
  std::normal_distribution<double> N01(0.0, 1.0);
  const int s = nv + nc, n = blocks * s;
  Eigen::MatrixXd A = Eigen::MatrixXd::Zero(n, n);
  for (int k = 0; k < blocks; ++k) {
    const int c0 = k * s, v0 = c0 + nc;
    // H block: SPD nv x nv (indefinite H would also do, but then the expected inertia needs the reduced Hessian).
    Eigen::MatrixXd B = Eigen::MatrixXd::NullaryExpr(nv, nv, [&] { return N01(rng); });
    A.block(v0, v0, nv, nv) = B * B.transpose() + 0.1 * Eigen::MatrixXd::Identity(nv, nv);
    for (int r = 0; r < nc; ++r) {
      if (con_rows) con_rows->push_back(c0 + r);
      for (int j = 0; j < nv; ++j) {
        A(c0 + r, v0 + j) = A(v0 + j, c0 + r) = N01(rng);
        if (k + 1 < blocks) A(c0 + r, v0 + s + j) = A(v0 + s + j, c0 + r) = N01(rng);
      }
    }
  }
  return A;
}

int half_bandwidth(const Eigen::MatrixXd& A) {
  int m = 0;
  for (int j = 0; j < A.cols(); ++j)
    for (int i = j; i < A.rows(); ++i)
      if (A(i, j) != 0.0) m = std::max(m, i - j);
  return m;
}

}  // namespace

TEST(BandLdlt, RandomBandedMatricesInertiaAndSolve) {
  std::mt19937 rng(3);
  int two_by_two = 0, interchanges = 0;
  for (int trial = 0; trial < 30; ++trial) {
    const int n = 20 + trial * 3, m = 1 + trial % 7;
    // Small diagonals for some trials: pivoting is needed.
    const Eigen::MatrixXd A = random_band(n, m, rng, trial % 3 == 0 ? 1e-3 : 1.0);
    for (double alpha : {0.6403882032022076, 0.1, 1e-8}) {
      const Factored f = factor(A, 2 * m, alpha, 0.0);
      const Inertia ref = dense_inertia(A, 0.0);
      EXPECT_EQ(f.info.positive, ref.pos) << trial << " " << alpha;
      EXPECT_EQ(f.info.negative, ref.neg) << trial << " " << alpha;
      EXPECT_EQ(f.info.zero, 0);
      EXPECT_LE(f.info.max_extent, 2 * m);
      const Eigen::VectorXd b = Eigen::VectorXd::NullaryExpr(n, [&] { return std::normal_distribution<>()(rng); });
      const Eigen::VectorXd x = solve(f, b);
      const double scale = A.norm() * x.norm() + b.norm();
      // The BK threshold bounds growth; 1e-8 accepts tiny pivots (Ipopt's default ma27_pivtol): looser.
      EXPECT_LT((A * x - b).norm() / scale, alpha > 0.05 ? 1e-12 : 1e-6) << trial << " " << alpha;
      if (alpha > 0.5) {
        two_by_two += f.info.two_by_two;
        interchanges += f.info.interchanges;
      }
    }
  }
  EXPECT_GT(two_by_two, 0);  // both pivot kinds and interchanges were exercised
  EXPECT_GT(interchanges, 0);
}

TEST(BandLdlt, KktMatricesWithZeroDiagonalsNeed2x2Pivots) {
  std::mt19937 rng(5);
  for (int trial = 0; trial < 10; ++trial) {
    const int nv = 2 + trial % 4, nc = 1 + trial % 2, blocks = 10 + trial;
    const Eigen::MatrixXd A = kkt_chain(blocks, nv, nc, rng);
    const int m = half_bandwidth(A), n = static_cast<int>(A.rows());
    const Inertia ref = dense_inertia(A, 1e-10);
    ASSERT_EQ(ref.pos, blocks * nv);  // the construction's inertia, cross-checked by the eigenvalues
    ASSERT_EQ(ref.neg, blocks * nc);
    for (double alpha : {0.6403882032022076, 1e-8}) {
      const Factored f = factor(A, 2 * m, alpha, 0.0);
      EXPECT_EQ(f.info.positive, ref.pos) << trial;
      EXPECT_EQ(f.info.negative, ref.neg) << trial;
      EXPECT_EQ(f.info.zero, 0) << trial;
      EXPECT_GT(f.info.two_by_two + f.info.interchanges, 0) << trial;
      const Eigen::VectorXd b = Eigen::VectorXd::LinSpaced(n, -1.0, 2.0);
      const Eigen::VectorXd x = solve(f, b);
      EXPECT_LT((A * x - b).norm() / (A.norm() * x.norm()), 1e-11) << trial << " " << alpha;
    }
  }
}

TEST(BandLdlt, LittleRoomForFillUsesTheDocumentedFallbackAndStaysExact) {
  // Storage band = half-bandwidth + 1: most interchanges' fill would leave it and are refused. The fallback
  // (band_ldlt.hpp: the largest candidate that fits) has no growth bound, but the inertia (Sylvester) and
  // the solve must still be right on these well-conditioned matrices: KKT chains and zero-diagonal bands.
  std::mt19937 rng(11);
  int fallbacks = 0;
  for (int trial = 0; trial < 20; ++trial) {
    const Eigen::MatrixXd A = trial % 2 == 0 ? kkt_chain(12, 3, 2, rng) : random_band(40, 1 + trial % 5, rng, 0.0);
    const int m = half_bandwidth(A), n = static_cast<int>(A.rows());
    const Factored f = factor(A, m + 1, 0.6403882032022076, 0.0);
    const Inertia ref = dense_inertia(A, 1e-10);
    ASSERT_EQ(ref.zero, 0);
    EXPECT_EQ(f.info.positive, ref.pos) << trial;
    EXPECT_EQ(f.info.negative, ref.neg) << trial;
    EXPECT_EQ(f.info.zero, 0) << trial;
    fallbacks += f.info.fallbacks;
    const Eigen::VectorXd b = Eigen::VectorXd::Ones(n);
    const Eigen::VectorXd x = solve(f, b);
    EXPECT_LT((A * x - b).norm() / (A.norm() * x.norm()), 1e-8) << trial;
  }
  EXPECT_GT(fallbacks, 0);
}

TEST(BandLdlt, SingularMatricesReportZeroEigenvalues) {
  std::mt19937 rng(7);
  // (a) zero rows/columns: exact zero pivots.
  for (int trial = 0; trial < 5; ++trial) {
    Eigen::MatrixXd A = random_band(30, 3, rng, 1.0);
    const int zeros = 1 + trial;
    for (int z = 0; z < zeros; ++z) {
      const int i = 3 + 5 * z;
      A.row(i).setZero();
      A.col(i).setZero();
    }
    const Factored f = factor(A, 6, 0.6403882032022076, 0.0);
    const Inertia ref = dense_inertia(A, 1e-12);
    EXPECT_EQ(f.info.zero, zeros);
    EXPECT_EQ(ref.zero, zeros);
    EXPECT_EQ(f.info.positive, ref.pos);
    EXPECT_EQ(f.info.negative, ref.neg);
  }
  // (b) a KKT matrix with two identical constraint rows (rank-deficient J): one zero eigenvalue, found
  // with a zero tolerance between rounding (~1e-15) and the smallest true eigenvalue (> 1e-3 here).
  for (int trial = 0; trial < 5; ++trial) {
    std::vector<int> con;
    Eigen::MatrixXd A = kkt_chain(8, 3, 2, rng, &con);
    const int c0 = con[4], c1 = con[5];  // the two constraints of block 2
    A.row(c1) = A.row(c0);
    A.col(c1) = A.col(c0);
    A(c1, c1) = A(c0, c0) = A(c0, c1) = A(c1, c0) = 0.0;
    const int m = half_bandwidth(A);
    const Inertia ref = dense_inertia(A, 1e-9);
    ASSERT_EQ(ref.zero, 1);
    const Factored f = factor(A, 2 * m, 0.6403882032022076, 1e-9);
    EXPECT_EQ(f.info.zero, 1) << trial;
    EXPECT_EQ(f.info.positive, ref.pos) << trial;
    EXPECT_EQ(f.info.negative, ref.neg) << trial;
  }
}

TEST(BandLdlt, ZeroDiagonalIsNeverAPivotWhateverTheThreshold) {
  // [0 1; 1 0] has eigenvalues +1 and -1. With alpha = 0 the threshold test alone (|a_kk| < alpha λ) would
  // accept the zero diagonal: it must take the 2x2 pivot instead (and so for tiny alphas).
  Eigen::MatrixXd A(2, 2);
  A << 0.0, 1.0, 1.0, 0.0;
  for (const double alpha : {0.0, 1e-300, 1e-8, 0.64}) {
    const Factored f = factor(A, 1, alpha, 0.0);
    EXPECT_EQ(f.info.positive, 1) << alpha;
    EXPECT_EQ(f.info.negative, 1) << alpha;
    EXPECT_EQ(f.info.zero, 0) << alpha;
    const Eigen::VectorXd b = Eigen::Vector2d(1.0, 2.0);
    EXPECT_LT((A * solve(f, b) - b).norm(), 1e-15) << alpha;
  }
}

TEST(BandLdlt, ReverseCuthillMcKeeRecoversABand) {
  // A banded pattern under a random symmetric permutation: RCM must bring the bandwidth back near m.
  std::mt19937 rng(13);
  for (int trial = 0; trial < 5; ++trial) {
    const int n = 200, m = 3 + trial;
    std::vector<int> p(n);
    std::iota(p.begin(), p.end(), 0);
    std::shuffle(p.begin(), p.end(), rng);
    std::vector<int> rows, cols;
    for (int j = 0; j < n; ++j)
      for (int i = j; i <= std::min(n - 1, j + m); ++i) {
        rows.push_back(p[i]);
        cols.push_back(p[j]);
      }
    std::vector<int> ident(n);
    std::iota(ident.begin(), ident.end(), 0);
    const int scrambled = band_width(rows.data(), cols.data(), static_cast<long>(rows.size()), ident.data());
    const std::vector<int> perm = rcm_order(n, rows.data(), cols.data(), static_cast<long>(rows.size()));
    std::vector<int> iperm(n, -1);
    for (int k = 0; k < n; ++k) iperm[perm[k]] = k;
    EXPECT_TRUE(std::none_of(iperm.begin(), iperm.end(), [](int v) { return v < 0; }));  // a permutation
    const int got = band_width(rows.data(), cols.data(), static_cast<long>(rows.size()), iperm.data());
    EXPECT_GT(scrambled, 10 * m);
    EXPECT_LE(got, m) << trial;  // a path-like band graph: RCM from an end node gives the band back
  }
}

namespace {
using namespace ddscara::planner::detail;  // NOLINT: test file

// Ipopt 3.11's Ma27TSolverInterface sequence: ID, AD (IW1 2N, IKEEP 3N), IW reallocated from INFO(6) x 5,
// A from max(NZ, INFO(5) x 5), values in A(1..NZ), BD, CD per right-hand side with W(MAXFRT), IW1(NSTEPS).
struct Ma27Run {
  int n, nz, nsteps{0}, maxfrt{0};
  std::vector<int> irn, icn, iw, ikeep, icntl = std::vector<int>(30);
  std::vector<double> a, cntl = std::vector<double>(5);
  int info[20]{};

  void analyse() {
    ddscara_ma27id(icntl.data(), cntl.data());
    int liw = 2 * (2 * nz + 3 * n + 1), iflag = 0;
    iw.assign(liw, 0);
    ikeep.assign(3 * n, 0);
    std::vector<int> iw1(2 * n);
    double ops = 0.0;
    ddscara_ma27ad(&n, &nz, irn.data(), icn.data(), iw.data(), &liw, ikeep.data(), iw1.data(), &nsteps, &iflag,
                   icntl.data(), cntl.data(), info, &ops);
    iw.assign(5 * info[5], -7);  // Ipopt's fresh IW: nothing from MA27AD survives in it
    a.assign(std::max(nz, 5 * info[4]), 0.0);
  }
  void factorize(const std::vector<double>& values) {
    std::copy(values.begin(), values.end(), a.begin());
    int la = static_cast<int>(a.size()), liw = static_cast<int>(iw.size());
    std::vector<int> iw1(2 * n);
    ddscara_ma27bd(&n, &nz, irn.data(), icn.data(), a.data(), &la, iw.data(), &liw, ikeep.data(), &nsteps, &maxfrt,
                   iw1.data(), icntl.data(), cntl.data(), info);
  }
  Eigen::VectorXd solve(Eigen::VectorXd b) {
    int la = static_cast<int>(a.size()), liw = static_cast<int>(iw.size());
    std::vector<double> w(maxfrt);
    std::vector<int> iw1(std::max(1, nsteps));
    ddscara_ma27cd(&n, a.data(), &la, iw.data(), &liw, w.data(), &maxfrt, b.data(), iw1.data(), &nsteps,
                   icntl.data(), cntl.data());
    return b;
  }
};
}  // namespace

TEST(BandMa27, ProtocolOnTripletsWithDuplicatesAndBothTriangles) {
  // A scrambled KKT chain as 1-based triplets: some entries given in the upper triangle, some split into
  // two duplicates (their sum is the entry), the diagonal always present (as Ipopt passes it).
  std::mt19937 rng(17);
  const Eigen::MatrixXd A = kkt_chain(9, 3, 2, rng);
  const int n = static_cast<int>(A.rows());
  std::vector<int> p(n);
  std::iota(p.begin(), p.end(), 0);
  std::shuffle(p.begin(), p.end(), rng);
  Eigen::MatrixXd S(n, n);  // S(p[i], p[j]) = A(i, j)
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) S(p[i], p[j]) = A(i, j);
  Ma27Run run;
  run.n = n;
  std::vector<double> vals;
  int t = 0;
  for (int j = 0; j < n; ++j)
    for (int i = j; i < n; ++i) {
      if (S(i, j) == 0.0 && i != j) continue;
      const bool upper = (t++ % 3) == 0, split = (t % 4) == 0;
      const int r = upper ? j : i, c = upper ? i : j;
      if (split) {
        run.irn.push_back(r + 1);
        run.icn.push_back(c + 1);
        vals.push_back(0.25 * S(i, j));
        run.irn.push_back(c + 1);  // the duplicate in the other triangle
        run.icn.push_back(r + 1);
        vals.push_back(0.75 * S(i, j));
      } else {
        run.irn.push_back(r + 1);
        run.icn.push_back(c + 1);
        vals.push_back(S(i, j));
      }
    }
  run.nz = static_cast<int>(vals.size());
  run.analyse();
  ASSERT_EQ(run.info[0], 0);
  EXPECT_LE(run.ikeep[2 * n + 1], 2 * half_bandwidth(A));  // RCM's band, not the scrambled one
  run.cntl[0] = 1e-8;  // Ipopt's ma27_pivtol
  run.factorize(vals);
  ASSERT_EQ(run.info[0], 0);
  const Inertia ref = dense_inertia(S, 1e-10);
  EXPECT_EQ(run.info[14], ref.neg);  // INFO(15): Ipopt's inertia
  EXPECT_EQ(run.info[14], 9 * 2);
  EXPECT_EQ(run.maxfrt, n);
  const Eigen::VectorXd b = Eigen::VectorXd::LinSpaced(n, 1.0, 3.0);
  const Eigen::VectorXd x = run.solve(b);
  EXPECT_LT((S * x - b).norm() / (S.norm() * x.norm()), 1e-10);
  // New values, same pattern (the next Ipopt iteration): refactorize in the same arrays, solve again.
  std::vector<double> v2 = vals;
  std::vector<char> shifted(n, 0);
  for (std::size_t k = 0; k < v2.size(); ++k)
    if (run.irn[k] == run.icn[k] && !shifted[run.irn[k] - 1]) {  // S + 0.5 I (once per diagonal entry)
      v2[k] += 0.5;
      shifted[run.irn[k] - 1] = 1;
    }
  run.factorize(v2);
  ASSERT_EQ(run.info[0], 0);
  const Eigen::MatrixXd S2 = S + 0.5 * Eigen::MatrixXd::Identity(n, n);
  EXPECT_EQ(run.info[14], dense_inertia(S2, 1e-10).neg);
  const Eigen::VectorXd x2 = run.solve(b);
  EXPECT_LT((S2 * x2 - b).norm() / (S2.norm() * x2.norm()), 1e-10);
}

TEST(BandMa27, WorkspaceTooSmallAndSingularCodes) {
  Ma27Run run;
  // 3x3: [[2, 1, 0], [1, 0, 0], [0, 0, 0]] - rank 2, one negative eigenvalue (2x2 block det = -1).
  run.n = 3;
  run.irn = {1, 2, 1, 3};
  run.icn = {1, 1, 2, 3};
  run.nz = 4;
  run.analyse();
  ASSERT_EQ(run.info[0], 0);
  const std::vector<double> vals{2.0, 0.5, 0.5, 0.0};  // the (2, 1) entry given twice: 0.5 + 0.5
  {
    Ma27Run small = run;
    small.a.resize(run.nz + 1);  // LA too small: -4 with the needed size in INFO(2)
    small.factorize(vals);
    EXPECT_EQ(small.info[0], -4);
    EXPECT_EQ(small.info[1], run.info[4]);
    Ma27Run short_iw = run;
    short_iw.iw.resize(4);  // LIW too small: -3
    short_iw.factorize(vals);
    EXPECT_EQ(short_iw.info[0], -3);
    EXPECT_EQ(short_iw.info[1], run.info[5]);
  }
  run.factorize(vals);
  EXPECT_EQ(run.info[0], 3);   // singular (MA27's warning)
  EXPECT_EQ(run.info[1], 2);   // rank
  EXPECT_EQ(run.info[14], 1);  // negative eigenvalues
  EXPECT_EQ(run.info[18], 1);  // zero eigenvalues (ours, INFO(19))
}
