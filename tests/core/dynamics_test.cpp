// Dynamics of eqs. (11)-(22), (26)-(27) against independent references: kinetic energy of the
// separate bodies, finite differences, energy balance, analytic limits, automatic differentiation.
#include <ddscara/core/dynamics.hpp>
#include <ddscara/core/feedforward.hpp>
#include <ddscara/core/presets.hpp>
#include <support/alloc_counter.hpp>
#include <support/random_states.hpp>

#include <gtest/gtest.h>
#include <Eigen/Eigenvalues>
#include <unsupported/Eigen/AutoDiff>

#include <cmath>
#include <limits>

namespace ddscara {
namespace {

using test::Randomizer;

// Kinetic energy of the arm computed body by body (bare links, elbow body and payload kept
// separate, no parallel-axis folding), at link rates v: an independent path to M(θ).
double kinetic_energy_bodies(const RobotParams& p, const JointVec<>& q, const JointVec<>& v) {
  const JointParams& j0 = p.joints[0];
  const JointParams& j1 = p.joints[1];
  const double L1 = j0.link_length, L2 = j1.link_length;
  const double w1 = v(0), w2 = v(0) + v(1);
  auto point_speed2 = [&](double r1, double r2) {
    // velocity of a point at distance r1 on link 0 (r2 = 0) or at L1 + r2 along link 1
    const double vx = -r1 * std::sin(q(0)) * w1 - r2 * std::sin(q(0) + q(1)) * w2;
    const double vy = r1 * std::cos(q(0)) * w1 + r2 * std::cos(q(0) + q(1)) * w2;
    return vx * vx + vy * vy;
  };
  double T = 0.0;
  T += 0.5 * j0.link_mass * point_speed2(j0.com_distance, 0.0) + 0.5 * j0.link_inertia * w1 * w1;
  T += 0.5 * p.elbow_body.mass * point_speed2(L1, 0.0) + 0.5 * p.elbow_body.inertia * w1 * w1;
  T += 0.5 * j1.link_mass * point_speed2(L1, j1.com_distance) + 0.5 * j1.link_inertia * w2 * w2;
  T += 0.5 * p.payload.mass * point_speed2(L1, L2) + 0.5 * p.payload.inertia * w2 * w2;
  return T;
}

TEST(Dynamics, MassMatrixMatchesBodyByBodyKineticEnergy) {
  Randomizer rnd;
  for (int k = 0; k < test::sample_count(); ++k) {
    const RobotParams p = rnd.robot(k % 2 == 0);
    const ScaraModel m(p);
    const JointVec<> q = rnd.joint(-M_PI, M_PI);
    const JointMat<> M = mass_matrix(m, q);
    // Polarization: M_ij = T(e_i + e_j) - T(e_i) - T(e_j) for i != j, M_ii = 2 T(e_i).
    const JointVec<> e0(1, 0), e1(0, 1);
    const double T0 = kinetic_energy_bodies(p, q, e0), T1 = kinetic_energy_bodies(p, q, e1);
    EXPECT_NEAR(M(0, 0), 2 * T0, 1e-12);
    EXPECT_NEAR(M(1, 1), 2 * T1, 1e-12);
    EXPECT_NEAR(M(0, 1), kinetic_energy_bodies(p, q, e0 + e1) - T0 - T1, 1e-12);
  }
}

TEST(Dynamics, MassMatrixSymmetricPositiveDefinite) {
  Randomizer rnd;
  for (int k = 0; k < test::sample_count(); ++k) {
    const ScaraModel m(rnd.robot(k % 2 == 0));
    const JointVec<> q = rnd.joint(-2 * M_PI, 2 * M_PI);
    const JointMat<> M = mass_matrix(m, q);
    EXPECT_EQ(M(0, 1), M(1, 0));
    Eigen::SelfAdjointEigenSolver<JointMat<>> es(M);
    EXPECT_GT(es.eigenvalues().minCoeff(), 0.0);
  }
}

TEST(Dynamics, PaperMassMatrixCorrectedEq12) {
  // Eq. (12) corrected, written out from the paper's symbols for the bare arm (no lumped bodies).
  RobotParams p = paper_ddscara();
  p.elbow_body = {};
  p.payload = {};
  const ScaraModel m(p);
  const auto& a = p.joints[0];
  const auto& b = p.joints[1];
  const double th2 = 0.7;
  const double M11 = a.link_mass * a.com_distance * a.com_distance +
                     b.link_mass * (a.link_length * a.link_length + b.com_distance * b.com_distance +
                                    2 * a.link_length * b.com_distance * std::cos(th2)) +
                     a.link_inertia + b.link_inertia;
  const double M12 = b.link_mass * (b.com_distance * b.com_distance + a.link_length * b.com_distance * std::cos(th2)) +
                     b.link_inertia;
  const double M22 = b.link_mass * b.com_distance * b.com_distance + b.link_inertia;
  const JointMat<> M = mass_matrix(m, JointVec<>(0.3, th2));
  EXPECT_NEAR(M(0, 0), M11, 1e-14);
  EXPECT_NEAR(M(0, 1), M12, 1e-14);
  EXPECT_NEAR(M(1, 1), M22, 1e-14);
}

TEST(Dynamics, CoriolisMatchesLagrangeFiniteDifferences) {
  // c(θ, θ̇) = Ṁ θ̇ - ½ ∂/∂θ (θ̇ᵀ M θ̇), the Euler-Lagrange definition, by central differences.
  Randomizer rnd;
  const double h = 1e-6;
  for (int k = 0; k < test::sample_count(); ++k) {
    const ScaraModel m(rnd.robot(true));
    const JointVec<> q = rnd.joint(-M_PI, M_PI), v = rnd.joint(-5, 5);
    const JointMat<> Mdot = (mass_matrix(m, JointVec<>(q + h * v)) - mass_matrix(m, JointVec<>(q - h * v))) / (2 * h);
    JointVec<> grad;
    for (int i = 0; i < 2; ++i) {
      JointVec<> dq = JointVec<>::Zero();
      dq(i) = h;
      grad(i) = 0.5 * (v.dot(mass_matrix(m, JointVec<>(q + dq)) * v) - v.dot(mass_matrix(m, JointVec<>(q - dq)) * v)) /
                (2 * h);
    }
    const JointVec<> ref = Mdot * v - grad;
    const JointVec<> c = coriolis_torque(m, q, v);
    EXPECT_NEAR(c(0), ref(0), 1e-6 * (1 + ref.norm()));
    EXPECT_NEAR(c(1), ref(1), 1e-6 * (1 + ref.norm()));
    // Eq. (16): C121 = C211 = C221 = -C112 = h = -m2 L1 Lc2 sin θ2.
    EXPECT_NEAR(christoffel_h(m, q), -m.b() * std::sin(q(1)), 1e-15);
  }
}

double kinetic_energy_with_rotors(const ScaraModel& m, const JointVec<>& q, const JointVec<>& v) {
  return 0.5 * v.dot(reflected_mass_matrix(m, q) * v);
}

TEST(Dynamics, EnergyBalanceFrictionlessIntegrated) {
  // Frictionless arm under constant motor torques: the change of kinetic energy (links + rotors)
  // equals the work of the motors, ∫ Σ τ_i q̇_i dt = ∫ Σ τ_i N_i θ̇_i dt (RK4, small step).
  Randomizer rnd;
  for (int k = 0; k < 10; ++k) {
    RobotParams p = rnd.robot(k % 2 == 1);
    for (auto& j : p.joints) j.viscous = j.coulomb = 0.0;
    const ScaraModel m(p);
    const JointVec<> tau = rnd.joint(-2, 2);
    Eigen::Vector4d x;
    x << rnd.joint(-1, 1), rnd.joint(-1, 1);
    auto f = [&](const Eigen::Vector4d& s) {
      Eigen::Vector<double, 5> d;
      const JointVec<> qd = s.tail<2>();
      const JointVec<> acc = forward_dynamics(m, JointVec<>(s.head<2>()), qd, tau);
      d << qd, acc, tau.cwiseProduct(m.ratio()).dot(qd);
      return d;
    };
    const double E0 = kinetic_energy_with_rotors(m, x.head<2>(), x.tail<2>());
    double work = 0.0;
    const double dt = 1e-4;
    for (int n = 0; n < 2000; ++n) {
      const auto k1 = f(x);
      const auto k2 = f(x + dt / 2 * k1.head<4>());
      const auto k3 = f(x + dt / 2 * k2.head<4>());
      const auto k4 = f(x + dt * k3.head<4>());
      x += dt / 6 * (k1.head<4>() + 2 * k2.head<4>() + 2 * k3.head<4>() + k4.head<4>());
      work += dt / 6 * (k1(4) + 2 * k2(4) + 2 * k3(4) + k4(4));
    }
    const double E1 = kinetic_energy_with_rotors(m, x.head<2>(), x.tail<2>());
    EXPECT_NEAR(E1 - E0, work, 1e-7 * (1 + std::abs(work)));
  }
}

TEST(Dynamics, InverseForwardRoundTrip) {
  Randomizer rnd;
  for (int k = 0; k < test::sample_count(); ++k) {
    const ScaraModel m(rnd.robot(k % 2 == 0));
    const JointVec<> q = rnd.joint(-M_PI, M_PI), v = rnd.joint(-4, 4), a = rnd.joint(-50, 50);
    for (double width : {0.0, 0.05}) {
      const JointVec<> tau = motor_torque(m, q, v, a, width);
      const JointVec<> a2 = forward_dynamics(m, q, v, tau, width);
      EXPECT_NEAR(a2(0), a(0), 1e-9 * (1 + a.norm()));
      EXPECT_NEAR(a2(1), a(1), 1e-9 * (1 + a.norm()));
    }
  }
}

TEST(Dynamics, DirectDriveIsLinkTorquePlusRotorAndFriction) {
  const ScaraModel m(paper_ddscara());
  const JointVec<> q(0.2, 1.1), v(0.7, -1.3), a(3.0, -8.0);
  const JointVec<> tau = motor_torque(m, q, v, a);
  const JointVec<> T = link_torque(m, q, v, a);
  for (int i = 0; i < 2; ++i) {
    const double ref = T(i) + m.rotor_inertia()(i) * a(i) + m.viscous()(i) * v(i) + m.coulomb()(i) * (v(i) > 0 ? 1 : -1);
    EXPECT_NEAR(tau(i), ref, 1e-12);
  }
}

TEST(Dynamics, ReducerDividesCouplingByN) {
  // θ1 held while θ2 moves (the study of Figs. 3-4): the axis-0 motor torque is τd1 / N exactly
  // (eq. 21 with θ̇1 = θ̈1 = 0), so it falls as 1/N.
  for (double N : {1.0, 20.0, 100.0}) {
    RobotParams p = paper_reducer(N);
    const ScaraModel m(p);
    const JointVec<> q(0.0, 0.8), v(0.0, 4.0), a(0.0, 30.0);
    const JointVec<> d = coupling_torque(m, q, v, a);
    EXPECT_NEAR(motor_torque(m, q, v, a)(0), d(0) / N, 1e-12);
    const JointVec<> T = link_torque(m, q, v, a);
    EXPECT_NEAR(d(0), T(0), 1e-12);  // axis 0 at rest: all of its link torque is coupling
  }
}

TEST(Dynamics, CouplingTorqueIsOffDiagonalPartOfLinkTorque) {
  Randomizer rnd;
  for (int k = 0; k < 50; ++k) {
    const ScaraModel m(rnd.robot(true));
    const JointVec<> q = rnd.joint(-3, 3), v = rnd.joint(-3, 3), a = rnd.joint(-30, 30);
    const JointMat<> M = mass_matrix(m, q);
    const JointVec<> ref = link_torque(m, q, v, a) - M.diagonal().cwiseProduct(a);
    const JointVec<> d = coupling_torque(m, q, v, a);  // eqs. (19)-(20)
    EXPECT_NEAR(d(0), ref(0), 1e-10);
    EXPECT_NEAR(d(1), ref(1), 1e-10);
  }
}

TEST(Dynamics, PaperEquations26And27WithoutFriction) {
  // Eqs. (26)-(27) as printed (no friction) must match forward_dynamics with friction set to zero.
  RobotParams p = paper_reducer(7.0);
  for (auto& j : p.joints) j.viscous = j.coulomb = 0.0;
  const ScaraModel m(p);
  const JointVec<> q(0.4, -1.2), v(1.5, -0.8), tau(0.9, -0.3);
  const JointMat<> M = mass_matrix(m, q);
  const double N1 = m.ratio()(0), N2 = m.ratio()(1);
  const double h = christoffel_h(m, q), C112 = -h;
  const double k1 = (m.rotor_inertia()(0) + M(0, 0) / (N1 * N1)) * N1;
  const double k2 = (m.rotor_inertia()(1) + M(1, 1) / (N2 * N2)) * N2;
  const double k3 = 2 * h * v(0) * v(1) + h * v(1) * v(1);
  const double den = k1 * k2 - M(0, 1) * M(1, 0) / (N1 * N2);
  const double a1 = (tau(0) * k2 - tau(1) * M(0, 1) / N1 + M(0, 1) * C112 / (N1 * N2) * v(0) * v(0) - k2 * k3 / N1) / den;
  const double a2 = (tau(1) * k1 - tau(0) * M(1, 0) / N2 - k1 * C112 / N2 * v(0) * v(0) + M(1, 0) * k3 / (N1 * N2)) / den;
  const JointVec<> acc = forward_dynamics(m, q, v, tau);
  EXPECT_NEAR(acc(0), a1, 1e-10 * (1 + std::abs(a1)));
  EXPECT_NEAR(acc(1), a2, 1e-10 * (1 + std::abs(a2)));
}

TEST(Dynamics, FloatAgreesWithDouble) {
  const ScaraModel m(paper_ddscara());
  Randomizer rnd;
  for (int k = 0; k < 50; ++k) {
    const JointVec<> q = rnd.joint(-3, 3), v = rnd.joint(-3, 3), a = rnd.joint(-30, 30);
    const JointVec<> td = motor_torque(m, q, v, a);
    const JointVec<float> tf = motor_torque<float>(m, q.cast<float>(), v.cast<float>(), a.cast<float>());
    EXPECT_NEAR(tf(0), td(0), 1e-4 * (1 + td.norm()));
    EXPECT_NEAR(tf(1), td(1), 1e-4 * (1 + td.norm()));
  }
}

TEST(Dynamics, AutoDiffGivesReflectedInertia) {
  // ∂τ/∂θ̈ of eqs. (21)-(22) is diag(J N) + diag(1/N) M(θ), computed with Eigen's AutoDiffScalar.
  using AD = Eigen::AutoDiffScalar<Eigen::Vector2d>;
  const ScaraModel m(paper_reducer(10.0));
  const JointVec<> q0(0.3, 0.9), v0(1.0, -2.0), a0(5.0, 7.0);
  JointVec<AD> q, v, a;
  for (int i = 0; i < 2; ++i) {
    q(i) = AD(q0(i), Eigen::Vector2d::Zero());
    v(i) = AD(v0(i), Eigen::Vector2d::Zero());
    a(i) = AD(a0(i), Eigen::Vector2d::Unit(i));
  }
  const JointVec<AD> tau = motor_torque(m, q, v, a, 0.01);
  const JointMat<> M = mass_matrix(m, q0);
  for (int i = 0; i < 2; ++i) {
    for (int j = 0; j < 2; ++j) {
      const double N = m.ratio()(i);
      const double ref = M(i, j) / N + (i == j ? m.rotor_inertia()(i) * N : 0.0);
      EXPECT_NEAR(tau(i).derivatives()(j), ref, 1e-12);
    }
    EXPECT_NEAR(tau(i).value(), motor_torque(m, q0, v0, a0, 0.01)(i), 1e-12);
  }
}

TEST(Feedforward, CurrentIsTorqueOverKt) {
  const ScaraModel m(paper_ddscara());
  const JointVec<> q(0.1, 0.5), v(0.3, 0.4), a(2.0, -3.0);
  const JointVec<> tau = motor_torque(m, q, v, a);
  JointVec<> i;
  ASSERT_EQ(feedforward_current(m, q, v, a, &i), Status::Ok);
  EXPECT_NEAR(i(0), tau(0) / 2.0, 1e-14);  // Kt1 = 2 N·m/A, Table 4
  EXPECT_NEAR(i(1), tau(1) / 0.7, 1e-14);  // Kt2 = 0.7 N·m/A
}

TEST(Feedforward, FusedFormEqualsMotorTorqueOverKtForAnyRatioAndScalar) {
  // feedforward_current writes eqs. (21)-(22) out with precomputed 1/N and 1/Kt and a branch-free sign;
  // it must equal motor_torque / Kt (eq. 25) for direct drive and reducers, with the exact and the smoothed
  // sign, for double and for AD types (the planner differentiates through the same templates).
  Randomizer arms(5);
  for (const RobotParams& p : {paper_ddscara(), paper_reducer(20.0), paper_reducer(100.0), arms.robot(true)}) {
    const ScaraModel m(p);
    for (int i = 0; i < 2; ++i) {
      EXPECT_EQ(m.inverse_ratio()(i), 1.0 / m.ratio()(i));
      EXPECT_EQ(m.inverse_torque_constant()(i), 1.0 / m.torque_constant()(i));
    }
    Randomizer r(11);
    for (int k = 0; k < 200; ++k) {
      const JointVec<> q = r.joint(-3, 3), v = k % 10 == 0 ? JointVec<>::Zero() : r.joint(-5, 5), a = r.joint(-50, 50);
      for (double w : {0.0, 0.01}) {
        const JointVec<> tau = motor_torque<double>(m, q, v, a, w);
        const JointVec<> i = feedforward_current<double>(m, q, v, a, w);
        for (int j = 0; j < 2; ++j)
          EXPECT_NEAR(i(j), tau(j) / m.torque_constant()(j), 1e-13 * (1.0 + std::abs(i(j)))) << k << " w " << w;
      }
    }
    using AD = Eigen::AutoDiffScalar<Eigen::Vector2d>;
    const JointVec<> q0(0.3, 0.9), v0(1.0, -2.0), a0(5.0, 7.0);
    JointVec<AD> q, v, a;
    for (int i = 0; i < 2; ++i) {
      q(i) = AD(q0(i), Eigen::Vector2d::Zero());
      v(i) = AD(v0(i), Eigen::Vector2d::Zero());
      a(i) = AD(a0(i), Eigen::Vector2d::Unit(i));
    }
    const JointVec<AD> i_ad = feedforward_current<AD>(m, q, v, a, 0.01);
    const JointVec<AD> tau_ad = motor_torque<AD>(m, q, v, a, 0.01);
    for (int i = 0; i < 2; ++i) {
      EXPECT_NEAR(i_ad(i).value(), tau_ad(i).value() / m.torque_constant()(i), 1e-13);
      for (int j = 0; j < 2; ++j)
        EXPECT_NEAR(i_ad(i).derivatives()(j), tau_ad(i).derivatives()(j) / m.torque_constant()(i), 1e-13);
    }
  }
}

TEST(Dynamics, BranchFreeCoulombSignMatchesTheTemplate) {
  // The double overload (branch-free exact sign) against the generic template, including ±0, NaN, ±inf.
  const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
  for (double v : {-inf, -3.0, -1e-300, -0.0, 0.0, 1e-300, 2.5, inf, nan})
    for (double w : {0.0, 0.01}) {
      const double got = coulomb_sign(v, w);
      const double want = coulomb_sign<double>(v, w);
      if (std::isnan(want)) EXPECT_TRUE(std::isnan(got)) << v;
      else EXPECT_EQ(got, want) << v << " w " << w;
    }
  EXPECT_EQ(coulomb_sign(nan, 0.0), 0.0);
}

TEST(Feedforward, NonFiniteInputReportedAndOutputUntouched) {
  const ScaraModel m(paper_ddscara());
  JointVec<> i(7.0, 7.0);
  const JointVec<> bad(std::nan(""), 0.0);
  EXPECT_EQ(feedforward_current(m, bad, JointVec<>::Zero(), JointVec<>::Zero(), &i), Status::ErrorNonFinite);
  EXPECT_EQ(feedforward_current(m, JointVec<>::Zero(), JointVec<>::Zero(),
                                JointVec<>(0.0, std::numeric_limits<double>::infinity()), &i),
            Status::ErrorNonFinite);
  EXPECT_EQ(i(0), 7.0);
  EXPECT_EQ(i(1), 7.0);
}

TEST(Feedforward, DynamicsAndFeedforwardNeverAllocate) {
  const ScaraModel m(paper_ddscara());
  Randomizer rnd;
  std::vector<JointVec<>> q(64), v(64), a(64);
  for (int k = 0; k < 64; ++k) q[k] = rnd.joint(-3, 3), v[k] = rnd.joint(-3, 3), a[k] = rnd.joint(-30, 30);
  double sink = 0.0;
  long allocations = -1;
  {
    test::AllocationGuard guard;
    for (int n = 0; n < 200000; ++n) {
      const std::size_t k = static_cast<std::size_t>(n % 64);
      JointVec<> i;
      if (feedforward_current(m, q[k], v[k], a[k], &i) == Status::Ok) sink += i.sum();
      sink += forward_dynamics(m, q[k], v[k], i).sum();
      sink += coupling_torque(m, q[k], v[k], a[k]).sum();
    }
    allocations = guard.count();
  }
  EXPECT_EQ(allocations, 0);
  EXPECT_TRUE(std::isfinite(sink));
}

TEST(AllocationCounter, DetectsAnAllocation) {
  // The guard itself must be able to fail: a vector allocation is counted.
  long n = 0;
  {
    test::AllocationGuard guard;
    std::vector<double> x(100, 1.0);
    n = guard.count();
    EXPECT_EQ(x.size(), 100u);
  }
  EXPECT_GE(n, 1);
}

}  // namespace
}  // namespace ddscara
