// The transcription's exact derivatives against central finite differences of its own values
// (an independent path: values use double dynamics, derivatives the jet), at random points.
#include <ddscara/core/dynamics.hpp>
#include <ddscara/core/presets.hpp>
#include <ddscara/planner/collocation_trajectory.hpp>
#include <ddscara/planner/hermite_simpson.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <vector>

using ddscara::planner::HermiteSimpson;

namespace {

std::vector<double> random_z(const HermiteSimpson& tr, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> U(-1.0, 1.0);
  std::vector<double> z(static_cast<std::size_t>(tr.num_vars()));
  for (int p = 0; p < tr.num_points(); ++p) {
    double* x = z.data() + 6 * p;
    x[0] = U(rng);
    x[1] = 1.0 + U(rng);
    x[2] = 0.5 * U(rng);  // rates within a few Coulomb widths: the tanh term is exercised
    x[3] = 0.5 * U(rng);
    x[4] = 5.0 * U(rng);
    x[5] = 2.0 * U(rng);
  }
  return z;
}

// Dense Jacobian from the sparse triplets.
std::vector<double> dense_jac(HermiteSimpson& tr, const std::vector<double>& z) {
  const int n = tr.num_vars(), m = tr.num_constraints(), nnz = tr.jacobian_nnz();
  std::vector<int> r(static_cast<std::size_t>(nnz)), c(static_cast<std::size_t>(nnz));
  std::vector<double> v(static_cast<std::size_t>(nnz));
  tr.jacobian_structure(r.data(), c.data());
  tr.jacobian_values(z.data(), v.data());
  std::vector<double> J(static_cast<std::size_t>(n * m), 0.0);
  for (int k = 0; k < nnz; ++k) J[static_cast<std::size_t>(r[k] * n + c[k])] += v[static_cast<std::size_t>(k)];
  return J;
}

}  // namespace

class PlannerHermiteSimpsonDerivs : public ::testing::TestWithParam<int> {};

TEST_P(PlannerHermiteSimpsonDerivs, JacobianAndHessianMatchFiniteDifferences) {
  // Params 2, 3: the same with the current-rate and RMS rows (issues 13 / 14) appended.
  const ddscara::ScaraModel model(GetParam() % 2 == 0 ? ddscara::paper_ddscara() : ddscara::paper_reducer(100.0));
  ddscara::planner::TranscriptionLimits lim;
  if (GetParam() >= 2) {
    lim.max_current_rate = 500.0;
    lim.rms_rows = true;
    lim.rms_current = ddscara::JointVec<>(15.0, 2.0);
    lim.rms_rest = 0.1;
  }
  HermiteSimpson tr(model, 4, 0.4, 0.5, lim);
  if (GetParam() >= 2) {
    ASSERT_EQ(tr.num_constraints(), 8 * 4 + 4 * 4 + 2);
  }
  const int n = tr.num_vars(), m = tr.num_constraints();
  for (unsigned seed = 1; seed <= 3; ++seed) {
    std::vector<double> z = random_z(tr, seed);
    const std::vector<double> J = dense_jac(tr, z);
    // Jacobian: central differences of the constraint values.
    std::vector<double> gp(static_cast<std::size_t>(m)), gm(static_cast<std::size_t>(m));
    const double eps = 1e-6;
    double worst = 0.0;
    for (int j = 0; j < n; ++j) {
      std::vector<double> zp = z, zm = z;
      zp[static_cast<std::size_t>(j)] += eps;
      zm[static_cast<std::size_t>(j)] -= eps;
      tr.constraints(zp.data(), gp.data());
      tr.constraints(zm.data(), gm.data());
      for (int i = 0; i < m; ++i) {
        const double fd = (gp[static_cast<std::size_t>(i)] - gm[static_cast<std::size_t>(i)]) / (2 * eps);
        worst = std::max(worst, std::abs(fd - J[static_cast<std::size_t>(i * n + j)]) / (1.0 + std::abs(fd)));
      }
    }
    EXPECT_LT(worst, 1e-6) << "Jacobian, seed " << seed;

    // Hessian of L = sigma f + lambda^T g: central differences of its gradient.
    std::mt19937 rng(100 + seed);
    std::uniform_real_distribution<double> U(-1.0, 1.0);
    std::vector<double> lam(static_cast<std::size_t>(m));
    for (double& l : lam) l = U(rng);
    const double sigma = 0.7;
    auto grad_L = [&](std::vector<double> zz) {
      std::vector<double> g(static_cast<std::size_t>(n));
      tr.objective_gradient(zz.data(), g.data());
      const std::vector<double> Jz = dense_jac(tr, zz);
      for (int j = 0; j < n; ++j) {
        double s = sigma * g[static_cast<std::size_t>(j)];
        for (int i = 0; i < m; ++i) s += lam[static_cast<std::size_t>(i)] * Jz[static_cast<std::size_t>(i * n + j)];
        g[static_cast<std::size_t>(j)] = s;
      }
      return g;
    };
    const int nh = tr.hessian_nnz();
    std::vector<int> hr(static_cast<std::size_t>(nh)), hc(static_cast<std::size_t>(nh));
    std::vector<double> hv(static_cast<std::size_t>(nh));
    tr.hessian_structure(hr.data(), hc.data());
    tr.hessian_values(z.data(), sigma, lam.data(), hv.data());
    std::vector<double> H(static_cast<std::size_t>(n * n), 0.0);
    for (int k = 0; k < nh; ++k) {
      ASSERT_GE(hr[k], hc[k]) << "lower triangle only";
      H[static_cast<std::size_t>(hr[k] * n + hc[k])] += hv[static_cast<std::size_t>(k)];
      if (hr[k] != hc[k]) H[static_cast<std::size_t>(hc[k] * n + hr[k])] += hv[static_cast<std::size_t>(k)];
    }
    double worst_h = 0.0;
    const double e2 = 1e-5;
    for (int j = 0; j < n; ++j) {
      std::vector<double> zp = z, zm = z;
      zp[static_cast<std::size_t>(j)] += e2;
      zm[static_cast<std::size_t>(j)] -= e2;
      const std::vector<double> a = grad_L(zp), b = grad_L(zm);
      for (int i = 0; i < n; ++i) {
        const double fd = (a[static_cast<std::size_t>(i)] - b[static_cast<std::size_t>(i)]) / (2 * e2);
        worst_h = std::max(worst_h, std::abs(fd - H[static_cast<std::size_t>(i * n + j)]) / (1.0 + std::abs(fd)));
      }
    }
    EXPECT_LT(worst_h, 1e-5) << "Hessian, seed " << seed;
  }
}

INSTANTIATE_TEST_SUITE_P(Robots, PlannerHermiteSimpsonDerivs, ::testing::Values(0, 1, 2, 3));

// The rate rows are the one-sided end slopes of the quadratic torque interpolant (divided by Kt):
// compared with central differences of CollocationTrajectory::torque just inside each segment end,
// and the interpolant's slope anywhere inside a segment lies between the two end slopes (it is
// linear in t), so bounding the rows bounds |di/dt| on the whole interpolant.
TEST(PlannerHermiteSimpson, RateRowsAreTheInterpolantsEndSlopes) {
  const ddscara::ScaraModel model(ddscara::paper_ddscara());
  ddscara::planner::TranscriptionLimits lim;
  lim.max_current_rate = 100.0;
  const int N = 5;
  const double tm = 0.5;
  HermiteSimpson tr(model, N, tm, 0.1, lim);
  ASSERT_EQ(tr.num_rate_rows(), 4 * N);
  std::vector<double> z = random_z(tr, 7);
  std::vector<double> g(static_cast<std::size_t>(tr.num_constraints()));
  tr.constraints(z.data(), g.data());
  using CT = ddscara::planner::CollocationTrajectory;
  CT::StateMatrix xk = CT::StateMatrix::Zero(N + 1, 4);
  CT::ControlMatrix ak = CT::ControlMatrix::Zero(N + 1, 2), uk(N + 1, 2), um(N, 2);
  for (int p = 0; p < tr.num_points(); ++p)
    for (int i = 0; i < 2; ++i) (p % 2 == 0 ? uk(p / 2, i) : um(p / 2, i)) = z[static_cast<std::size_t>(6 * p + 4 + i)];
  const CT traj(tm, xk, ak, uk, um);
  const double h = tm / N, d = 1e-7;
  for (int k = 0; k < N; ++k)
    for (int i = 0; i < 2; ++i) {
      const double kt = model.torque_constant()(i);
      auto slope = [&](double t) { return (traj.torque(t + d)(i) - traj.torque(t - d)(i)) / (2 * d) / kt; };
      const double s0 = g[static_cast<std::size_t>(tr.first_rate_row() + 4 * k + 2 * i)];
      const double s1 = g[static_cast<std::size_t>(tr.first_rate_row() + 4 * k + 2 * i + 1)];
      EXPECT_NEAR(slope(k * h + 2 * d), s0, 1e-4 * (1 + std::abs(s0))) << "segment " << k << " axis " << i;
      EXPECT_NEAR(slope((k + 1) * h - 2 * d), s1, 1e-4 * (1 + std::abs(s1)));
      for (double f : {0.1, 0.37, 0.5, 0.9}) {
        const double s = slope((k + f) * h);
        EXPECT_LE(s, std::max(s0, s1) + 1e-4 * (1 + std::abs(s)));
        EXPECT_GE(s, std::min(s0, s1) - 1e-4 * (1 + std::abs(s)));
      }
    }
  std::vector<double> gl(g.size()), gu(g.size());
  tr.constraint_bounds(gl.data(), gu.data());
  EXPECT_EQ(gl[0], 0.0);
  EXPECT_EQ(gu[static_cast<std::size_t>(tr.first_rate_row())], 100.0);
  EXPECT_EQ(gl[static_cast<std::size_t>(tr.first_rate_row())], -100.0);
}

// The RMS row of an axis is Simpson's rule on i² = (τ / Kt)², i.e. loss_per_axis / (k R), and its
// bound is Ic² (tm + rest).
TEST(PlannerHermiteSimpson, RmsRowIsTheLossOverResistanceAndItsBoundTheDutyCycle) {
  const ddscara::ScaraModel model(ddscara::paper_ddscara());
  ddscara::planner::TranscriptionLimits lim;
  lim.rms_rows = true;
  lim.rms_current = ddscara::JointVec<>(15.0, 12.0);
  lim.rms_rest = 0.25;
  HermiteSimpson tr(model, 6, 0.4, 0.1, lim);
  ASSERT_EQ(tr.num_rms_rows(), 2);
  std::vector<double> z = random_z(tr, 3);
  std::vector<double> g(static_cast<std::size_t>(tr.num_constraints())), gl(g.size()), gu(g.size());
  tr.constraints(z.data(), g.data());
  tr.constraint_bounds(gl.data(), gu.data(), 1e20);
  const auto L = tr.loss_per_axis(z.data());
  const double kp = model.params().copper_loss_phase_factor;
  for (int i = 0; i < 2; ++i) {
    const auto r = static_cast<std::size_t>(tr.first_rms_row() + i);
    EXPECT_NEAR(g[r], L(i) / (kp * model.resistance()(i)), 1e-12 * L(i));
    EXPECT_DOUBLE_EQ(gu[r], lim.rms_current(i) * lim.rms_current(i) * (0.4 + 0.25));
    EXPECT_EQ(gl[r], -1e20);
  }
}

TEST(PlannerHermiteSimpson, SimpsonObjectiveHasTheKnownErrorForQuadraticTorques) {
  // τ(t) = c0 + c1 t + c2 t² on every point: Simpson's rule on τ² (degree 4) errs by exactly
  // ∫ - S = -(h^5 / 2880) f'''' per segment, f'''' = 24 c2²; compare with the closed-form integral.
  const ddscara::ScaraModel model(ddscara::paper_ddscara());
  const double tm = 0.4;
  HermiteSimpson tr(model, 8, tm, 0.1);
  std::vector<double> z(static_cast<std::size_t>(tr.num_vars()), 0.0);
  const double c0 = 1.0, c1 = -3.0, c2 = 5.0;
  for (int p = 0; p < tr.num_points(); ++p) {
    const double t = tr.time(p);
    z[static_cast<std::size_t>(6 * p + 4)] = c0 + c1 * t + c2 * t * t;
  }
  // ∫ (c0 + c1 t + c2 t²)² dt over [0, tm]
  auto F = [&](double t) {
    return c0 * c0 * t + c0 * c1 * t * t + (c1 * c1 + 2 * c0 * c2) * t * t * t / 3 + c1 * c2 * t * t * t * t / 2 +
           c2 * c2 * std::pow(t, 5) / 5;
  };
  const auto& p = model.params().joints[0];
  const double exact = p.resistance / (p.torque_constant * p.torque_constant) * F(tm);
  const double h = tm / 8;
  const double bound = 8 * std::pow(h, 5) / 2880 * 24 * c2 * c2 * p.resistance / (p.torque_constant * p.torque_constant);
  EXPECT_NEAR(tr.loss_per_axis(z.data())(0), exact + bound, 1e-12);
  EXPECT_DOUBLE_EQ(tr.loss_per_axis(z.data())(1), 0.0);
}

TEST(PlannerHermiteSimpson, RejectsBadArguments) {
  const ddscara::ScaraModel model(ddscara::paper_ddscara());
  EXPECT_THROW(HermiteSimpson(model, 0, 0.4, 0.1), ddscara::ConfigError);
  EXPECT_THROW(HermiteSimpson(model, 10, 0.0, 0.1), ddscara::ConfigError);
  EXPECT_THROW(HermiteSimpson(model, 10, std::nan(""), 0.1), ddscara::ConfigError);
  EXPECT_THROW(HermiteSimpson(model, 10, 0.4, 0.0), ddscara::ConfigError);
  ddscara::planner::TranscriptionLimits lim;
  lim.max_current_rate = -1.0;
  EXPECT_THROW(HermiteSimpson(model, 10, 0.4, 0.1, lim), ddscara::ConfigError);
  lim.max_current_rate = std::numeric_limits<double>::infinity();  // off, not an error
  EXPECT_EQ(HermiteSimpson(model, 10, 0.4, 0.1, lim).num_rate_rows(), 0);
  lim.rms_rows = true;
  lim.rms_current = ddscara::JointVec<>(15.0, 0.0);
  EXPECT_THROW(HermiteSimpson(model, 10, 0.4, 0.1, lim), ddscara::ConfigError);
}
