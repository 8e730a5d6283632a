// The model core against Pinocchio on the same arm, in one binary (ctest label bench).
//
// The arm of paper_ddscara() is built in Pinocchio: two revolute-z joints, the second at (L1, 0, 0)
// in the first's frame, each carrying its effective link (bare link + elbow body / payload,
// effective_link()) with its centre of mass at (Lc, 0, 0); rotor inertias as Pinocchio's armature
// J N², no gravity (the joint axes are vertical). The pairs timed are
//   feedforward_current  vs  rnea + friction + reduction, / Kt    (eq. 25 from eqs. 18, 21-22)
//   motor_torque         vs  rnea + friction + reduction          (eqs. 21-22)
//   mass_matrix          vs  crba (upper triangle filled)         (eqs. 11-14)
//   forward_dynamics     vs  aba with armature, on N (τ − f)      (eqs. 21-22 solved for θ̈)
// main() first checks, on every state used, that both sides agree to 1e-9 (relative), and exits
// with 1 otherwise. Each benchmark iteration times one block of 256 calls of each side, interleaved
// (the same machine load for both); per-call figures are block time / 256, and the counters give
// the median, p99, p99.9 and max over blocks of each side and the ratio of the medians.
#include <ddscara/core/dynamics.hpp>
#include <ddscara/core/feedforward.hpp>
#include <ddscara/core/presets.hpp>

#include <pinocchio/multibody.hpp>

#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/rnea.hpp>

#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <random>
#include <vector>

namespace {

using ddscara::JointMat;
using ddscara::JointVec;
using ddscara::ScaraModel;
constexpr std::size_t kStates = 256;

const ScaraModel& arm() {
  static const ScaraModel m(ddscara::paper_ddscara());
  return m;
}

pinocchio::Model build_pinocchio(const ScaraModel& m) {
  pinocchio::Model model;
  model.gravity.setZero();
  pinocchio::JointIndex parent = 0;
  for (int i = 0; i < ddscara::kNumJoints; ++i) {
    const ddscara::EffectiveLink e = ddscara::effective_link(m.params(), i);
    const pinocchio::SE3 placement(Eigen::Matrix3d::Identity(),
                                   Eigen::Vector3d(i == 0 ? 0.0 : m.link_length()(0), 0.0, 0.0));
    parent = model.addJoint(parent, pinocchio::JointModelRZ(), placement, "joint" + std::to_string(i));
    const Eigen::Matrix3d I = Eigen::Vector3d(e.inertia, e.inertia, e.inertia).asDiagonal();
    model.appendBodyToJoint(parent, pinocchio::Inertia(e.mass, Eigen::Vector3d(e.com_distance, 0.0, 0.0), I));
  }
  for (int i = 0; i < ddscara::kNumJoints; ++i)
    model.armature(i) = m.rotor_inertia()(i) * m.ratio()(i) * m.ratio()(i);
  return model;
}

struct States {
  std::vector<JointVec<>> q, v, a;
  States() : q(kStates), v(kStates), a(kStates) {
    std::mt19937 gen(42);
    std::uniform_real_distribution<double> u(-2.0, 2.0);
    for (std::size_t k = 0; k < kStates; ++k) {
      q[k] = {u(gen), u(gen)};
      v[k] = {u(gen), u(gen)};
      a[k] = {10 * u(gen), 10 * u(gen)};
    }
  }
};

const States& states() {
  static const States s;
  return s;
}

//! The reference side, written the way a Pinocchio user would: RNEA gives the link torque M θ̈ + c
//! (armature excluded), eqs. (21)-(22) add the rotor, the friction of eq. (18) and the reduction.
struct PinocchioSide {
  pinocchio::Model model;  // no armature: RNEA / CRBA see the links only
  pinocchio::Model model_rotors;  // armature J N²: ABA solves (M + diag(J N²)) θ̈ = N (τ − f) − c
  pinocchio::Data data, data_rotors;
  explicit PinocchioSide(const ScaraModel& m)
      : model(build_pinocchio(m)), model_rotors(model), data(model), data_rotors(model_rotors) {
    model.armature.setZero();
    data = pinocchio::Data(model);
  }
  JointVec<> friction(const ScaraModel& m, const JointVec<>& v) const {
    JointVec<> f;
    for (int i = 0; i < 2; ++i) {
      const double qd = m.ratio()(i) * v(i);
      f(i) = m.viscous()(i) * qd + m.coulomb()(i) * (qd > 0.0 ? 1.0 : (qd < 0.0 ? -1.0 : 0.0));
    }
    return f;
  }
  JointVec<> motor_torque(const ScaraModel& m, const JointVec<>& q, const JointVec<>& v, const JointVec<>& a) {
    const Eigen::VectorXd& T = pinocchio::rnea(model, data, q, v, a);
    const JointVec<> f = friction(m, v);
    JointVec<> tau;
    for (int i = 0; i < 2; ++i)
      tau(i) = m.rotor_inertia()(i) * m.ratio()(i) * a(i) + f(i) + T(i) / m.ratio()(i);
    return tau;
  }
  JointVec<> feedforward(const ScaraModel& m, const JointVec<>& q, const JointVec<>& v, const JointVec<>& a) {
    const JointVec<> tau = motor_torque(m, q, v, a);
    return JointVec<>(tau(0) / m.torque_constant()(0), tau(1) / m.torque_constant()(1));
  }
  JointMat<> mass_matrix(const JointVec<>& q) {
    pinocchio::crba(model, data, q);
    data.M.triangularView<Eigen::StrictlyLower>() = data.M.transpose().triangularView<Eigen::StrictlyLower>();
    return data.M;
  }
  JointVec<> forward_dynamics(const ScaraModel& m, const JointVec<>& q, const JointVec<>& v, const JointVec<>& tau) {
    const JointVec<> f = friction(m, v);
    const JointVec<> u(m.ratio()(0) * (tau(0) - f(0)), m.ratio()(1) * (tau(1) - f(1)));
    return pinocchio::aba(model_rotors, data_rotors, q, v, u);
  }
};

double rel_diff(const Eigen::MatrixXd& x, const Eigen::MatrixXd& y) {
  return (x - y).cwiseAbs().maxCoeff() / std::max(1.0, y.cwiseAbs().maxCoeff());
}

//! Both sides on every state; the largest relative difference of each function pair.
bool check_agreement() {
  const ScaraModel& m = arm();
  PinocchioSide pin(m);
  const States& s = states();
  double ff = 0.0, mt = 0.0, mm = 0.0, fd = 0.0;
  for (std::size_t k = 0; k < kStates; ++k) {
    ff = std::max(ff, rel_diff(ddscara::feedforward_current<double>(m, s.q[k], s.v[k], s.a[k]),
                               pin.feedforward(m, s.q[k], s.v[k], s.a[k])));
    mt = std::max(mt, rel_diff(ddscara::motor_torque<double>(m, s.q[k], s.v[k], s.a[k]),
                               pin.motor_torque(m, s.q[k], s.v[k], s.a[k])));
    mm = std::max(mm, rel_diff(ddscara::mass_matrix<double>(m, s.q[k]), pin.mass_matrix(s.q[k])));
    fd = std::max(fd, rel_diff(ddscara::forward_dynamics<double>(m, s.q[k], s.v[k], s.a[k]),
                               pin.forward_dynamics(m, s.q[k], s.v[k], s.a[k])));
  }
  std::printf("agreement with Pinocchio over %zu states (max relative difference): feedforward_current %.2e, "
              "motor_torque %.2e, mass_matrix %.2e, forward_dynamics %.2e\n",
              kStates, ff, mt, mm, fd);
  return ff < 1e-9 && mt < 1e-9 && mm < 1e-9 && fd < 1e-9;
}

//! Median / p99 / p99.9 / max of per-call ns of each side and the ratio of the medians.
void report(benchmark::State& state, std::vector<double>& ours, std::vector<double>& ref) {
  if (ours.empty()) return;
  const auto stats = [&](std::vector<double>& x, const char* side) {
    std::sort(x.begin(), x.end());
    const auto at = [&](double p) { return x[std::min(x.size() - 1, static_cast<std::size_t>(p * x.size()))]; };
    const std::string s(side);
    state.counters[s + "_median_ns"] = at(0.5);
    state.counters[s + "_p99_ns"] = at(0.99);
    state.counters[s + "_p999_ns"] = at(0.999);
    state.counters[s + "_max_ns"] = x.back();
    return at(0.5);
  };
  const double a = stats(ours, "ddscara"), b = stats(ref, "pinocchio");
  state.counters["speedup"] = b / a;  // Pinocchio median / ddscara median, same run
}

//! One iteration: a timed block of 256 calls of `ours`, then of `ref` (per-call ns recorded).
template <typename Ours, typename Ref>
void interleaved(benchmark::State& state, Ours&& ours, Ref&& ref) {
  std::vector<double> t_ours, t_ref;
  t_ours.reserve(1 << 20);
  t_ref.reserve(1 << 20);
  using Clock = std::chrono::steady_clock;
  for (auto _ : state) {
    auto t0 = Clock::now();
    for (std::size_t k = 0; k < kStates; ++k) ours(k);
    auto t1 = Clock::now();
    for (std::size_t k = 0; k < kStates; ++k) ref(k);
    auto t2 = Clock::now();
    if (t_ours.size() < t_ours.capacity()) {
      t_ours.push_back(std::chrono::duration<double, std::nano>(t1 - t0).count() / kStates);
      t_ref.push_back(std::chrono::duration<double, std::nano>(t2 - t1).count() / kStates);
    }
  }
  report(state, t_ours, t_ref);
}

void BM_FeedforwardCurrent_vs_RneaFriction(benchmark::State& state) {
  const ScaraModel& m = arm();
  PinocchioSide pin(m);
  const States& s = states();
  interleaved(
      state, [&](std::size_t k) { benchmark::DoNotOptimize(ddscara::feedforward_current<double>(m, s.q[k], s.v[k], s.a[k])); },
      [&](std::size_t k) { benchmark::DoNotOptimize(pin.feedforward(m, s.q[k], s.v[k], s.a[k])); });
}
BENCHMARK(BM_FeedforwardCurrent_vs_RneaFriction);

void BM_MotorTorque_vs_RneaFriction(benchmark::State& state) {
  const ScaraModel& m = arm();
  PinocchioSide pin(m);
  const States& s = states();
  interleaved(
      state, [&](std::size_t k) { benchmark::DoNotOptimize(ddscara::motor_torque<double>(m, s.q[k], s.v[k], s.a[k])); },
      [&](std::size_t k) { benchmark::DoNotOptimize(pin.motor_torque(m, s.q[k], s.v[k], s.a[k])); });
}
BENCHMARK(BM_MotorTorque_vs_RneaFriction);

void BM_MassMatrix_vs_Crba(benchmark::State& state) {
  const ScaraModel& m = arm();
  PinocchioSide pin(m);
  const States& s = states();
  interleaved(
      state, [&](std::size_t k) { benchmark::DoNotOptimize(ddscara::mass_matrix<double>(m, s.q[k])); },
      [&](std::size_t k) { benchmark::DoNotOptimize(pin.mass_matrix(s.q[k])); });
}
BENCHMARK(BM_MassMatrix_vs_Crba);

void BM_ForwardDynamics_vs_Aba(benchmark::State& state) {
  const ScaraModel& m = arm();
  PinocchioSide pin(m);
  const States& s = states();
  interleaved(
      state, [&](std::size_t k) { benchmark::DoNotOptimize(ddscara::forward_dynamics<double>(m, s.q[k], s.v[k], s.a[k])); },
      [&](std::size_t k) { benchmark::DoNotOptimize(pin.forward_dynamics(m, s.q[k], s.v[k], s.a[k])); });
}
BENCHMARK(BM_ForwardDynamics_vs_Aba);

}  // namespace

int main(int argc, char** argv) {
  if (!check_agreement()) {
    std::fprintf(stderr, "ddscara and Pinocchio disagree: no timing\n");
    return 1;
  }
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
