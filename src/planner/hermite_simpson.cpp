// Separated Hermite-Simpson transcription with exact derivatives (see hermite_simpson.hpp).
#include <ddscara/planner/hermite_simpson.hpp>

#include <ddscara/core/dynamics.hpp>
#include <ddscara/planner/detail/jet.hpp>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <sstream>

namespace ddscara::planner {
namespace {

using Jet5 = detail::Jet<HermiteSimpson::kActive>;

void require(bool ok, const char* field, double value, const char* limit) {
  if (ok) return;
  std::ostringstream m;
  m.precision(12);
  m << "planner: " << field << " = " << value << " is invalid: must be " << limit;
  throw ConfigError(m.str());
}

}  // namespace

HermiteSimpson::HermiteSimpson(const ScaraModel& model, int segments, double tm, double coulomb_width,
                               const TranscriptionLimits& limits)
    : model_(model), limits_(limits), n_(segments), tm_(tm), h_(0.0), width_(coulomb_width) {
  require(!std::isnan(limits.max_current_rate) && limits.max_current_rate >= 0.0, "max_current_rate",
          limits.max_current_rate, ">= 0 A/s (0 or inf: off)");
  rate_on_ = limits.max_current_rate > 0.0 && std::isfinite(limits.max_current_rate);
  if (limits.rms_rows) {
    for (int i = 0; i < kNumJoints; ++i)
      require(std::isfinite(limits.rms_current(i)) && limits.rms_current(i) > 0.0, "rms_current", limits.rms_current(i),
              "> 0 A and finite");
    require(std::isfinite(limits.rms_rest) && limits.rms_rest >= 0.0, "rms_rest", limits.rms_rest, ">= 0 s and finite");
  }
  require(segments >= 1, "segments", segments, ">= 1");
  require(std::isfinite(tm) && tm > 0.0, "tm", tm, "> 0 s and finite");
  require(std::isfinite(coulomb_width) && coulomb_width > 0.0, "coulomb_width", coulomb_width,
          "> 0 rad/s (motor side; the planner needs a smooth Coulomb term)");
  h_ = tm_ / n_;
  // Simpson weights: knots h/6 at the ends, 2h/6 inside; midpoints 4h/6.
  w_.assign(static_cast<std::size_t>(num_points()), 0.0);
  for (int k = 0; k < n_; ++k) {
    w_[static_cast<std::size_t>(2 * k)] += h_ / 6.0;
    w_[static_cast<std::size_t>(2 * k + 1)] += 4.0 * h_ / 6.0;
    w_[static_cast<std::size_t>(2 * k + 2)] += h_ / 6.0;
  }
  const double kp = model_.params().copper_loss_phase_factor;
  for (int i = 0; i < kNumJoints; ++i) {
    const double Kt = model_.torque_constant()(i);
    loss_coeff_(i) = kp * model_.resistance()(i) / (Kt * Kt);  // eq. (29) with i = τ / Kt (eq. 25)
  }
  derivs_.resize(static_cast<std::size_t>(num_points()));
  derivs_z_.assign(static_cast<std::size_t>(num_vars()), 0.0);
}

JointVec<> HermiteSimpson::loss_per_axis(const double* z) const noexcept {
  JointVec<> J = JointVec<>::Zero();
  for (int p = 0; p < num_points(); ++p) {
    const double* u = z + kVarsPerPoint * p + 4;
    for (int i = 0; i < kNumJoints; ++i) J(i) += weight(p) * loss_coeff_(i) * u[i] * u[i];
  }
  return J;
}

double HermiteSimpson::objective(const double* z) const noexcept { return loss_per_axis(z).sum(); }

void HermiteSimpson::objective_gradient(const double* z, double* grad) const noexcept {
  std::fill(grad, grad + num_vars(), 0.0);
  for (int p = 0; p < num_points(); ++p) {
    const double* u = z + kVarsPerPoint * p + 4;
    for (int i = 0; i < kNumJoints; ++i) grad[kVarsPerPoint * p + 4 + i] = 2.0 * weight(p) * loss_coeff_(i) * u[i];
  }
}

JointVec<> HermiteSimpson::acceleration(const double* z, int p) const noexcept {
  const double* x = z + kVarsPerPoint * p;
  const JointVec<> q(x[0], x[1]), v(x[2], x[3]), tau(x[4], x[5]);
  return forward_dynamics<double>(model_, q, v, tau, width_);
}

void HermiteSimpson::constraints(const double* z, double* g) noexcept {
  // f at every point (double evaluation), then the defects.
  for (int k = 0; k < n_; ++k) {
    const double* xk = z + kVarsPerPoint * (2 * k);
    const double* xm = z + kVarsPerPoint * (2 * k + 1);
    const double* x1 = z + kVarsPerPoint * (2 * k + 2);
    const JointVec<> ak = acceleration(z, 2 * k), am = acceleration(z, 2 * k + 1), a1 = acceleration(z, 2 * k + 2);
    const double fk[4] = {xk[2], xk[3], ak(0), ak(1)};
    const double fm[4] = {xm[2], xm[3], am(0), am(1)};
    const double f1[4] = {x1[2], x1[3], a1(0), a1(1)};
    double* gk = g + kConsPerSegment * k;
    for (int s = 0; s < 4; ++s) {
      gk[s] = xm[s] - 0.5 * (xk[s] + x1[s]) - h_ / 8.0 * (fk[s] - f1[s]);
      gk[4 + s] = x1[s] - xk[s] - h_ / 6.0 * (fk[s] + 4.0 * fm[s] + f1[s]);
    }
  }
  limit_rows(z, g);
}

// Current-rate rows (end slopes of the quadratic torque interpolant / Kt) and RMS rows (Simpson sum
// of i²), see the header.
void HermiteSimpson::limit_rows(const double* z, double* g) const noexcept {
  if (rate_on_) {
    double* gr = g + first_rate_row();
    for (int k = 0; k < n_; ++k) {
      const double* uk = z + kVarsPerPoint * (2 * k) + 4;
      const double* um = z + kVarsPerPoint * (2 * k + 1) + 4;
      const double* u1 = z + kVarsPerPoint * (2 * k + 2) + 4;
      for (int i = 0; i < kNumJoints; ++i) {
        const double c = 1.0 / (h_ * model_.torque_constant()(i));
        gr[4 * k + 2 * i] = c * (-3.0 * uk[i] + 4.0 * um[i] - u1[i]);
        gr[4 * k + 2 * i + 1] = c * (uk[i] - 4.0 * um[i] + 3.0 * u1[i]);
      }
    }
  }
  if (limits_.rms_rows) {
    double* gs = g + first_rms_row();
    for (int i = 0; i < kNumJoints; ++i) {
      const double ik = 1.0 / model_.torque_constant()(i);
      double s = 0.0;
      for (int p = 0; p < num_points(); ++p) {
        const double cur = z[kVarsPerPoint * p + 4 + i] * ik;
        s += weight(p) * cur * cur;
      }
      gs[i] = s;
    }
  }
}

double HermiteSimpson::rms_budget(int axis) const noexcept {
  if (!limits_.rms_rows) return 0.0;
  const double ic = limits_.rms_current(axis);
  return ic * ic * (tm_ + limits_.rms_rest);
}

void HermiteSimpson::constraint_bounds(double* gl, double* gu, double inf) const noexcept {
  std::fill(gl, gl + num_defects(), 0.0);
  std::fill(gu, gu + num_defects(), 0.0);
  for (int r = first_rate_row(); r < first_rate_row() + num_rate_rows(); ++r) {
    gl[r] = -limits_.max_current_rate;
    gu[r] = limits_.max_current_rate;
  }
  for (int i = 0; i < num_rms_rows(); ++i) {
    gl[first_rms_row() + i] = -inf;
    gu[first_rms_row() + i] = rms_budget(i);
  }
}

void HermiteSimpson::update_derivs(const double* z) noexcept {
  const auto nv = static_cast<std::size_t>(num_vars());
  if (derivs_valid_ && std::memcmp(z, derivs_z_.data(), nv * sizeof(double)) == 0) return;
  for (int p = 0; p < num_points(); ++p) {
    const double* x = z + kVarsPerPoint * p;
    JointVec<Jet5> q, v, tau;
    q(0) = Jet5(x[0]);  // θ1 does not enter f (no seed)
    q(1) = Jet5::variable(x[1], 0);
    v(0) = Jet5::variable(x[2], 1);
    v(1) = Jet5::variable(x[3], 2);
    tau(0) = Jet5::variable(x[4], 3);
    tau(1) = Jet5::variable(x[5], 4);
    const JointVec<Jet5> a = forward_dynamics<Jet5>(model_, q, v, tau, width_);
    PointDerivs& d = derivs_[static_cast<std::size_t>(p)];
    for (int i = 0; i < 2; ++i) {
      d.a[i] = a(i).v;
      for (int j = 0; j < kActive; ++j) d.ja[i][j] = a(i).g[static_cast<std::size_t>(j)];
      for (int j = 0; j < kHessPerPoint; ++j) d.ha[i][j] = a(i).h[static_cast<std::size_t>(j)];
    }
  }
  std::memcpy(derivs_z_.data(), z, nv * sizeof(double));
  derivs_valid_ = true;
}

// Emits (row, col, value) of every Jacobian nonzero in a fixed order; d == nullptr: structure only.
template <typename Emit>
void HermiteSimpson::jacobian_entries(const PointDerivs* d, Emit&& emit) const noexcept {
  const double h = h_;
  for (int k = 0; k < n_; ++k) {
    const int r0 = kConsPerSegment * k;
    const int pk = 2 * k, pm = 2 * k + 1, p1 = 2 * k + 2;
    const int ck = kVarsPerPoint * pk, cm = kVarsPerPoint * pm, c1 = kVarsPerPoint * p1;
    // Acceleration Jacobian of point p, output i, active j (0 when structure only).
    auto ja = [&](int p, int i, int j) { return d ? d[p].ja[i][j] : 0.0; };
    for (int i = 0; i < 2; ++i) {
      // Interpolation, position row: θm - (θk + θk1)/2 - h/8 (ωk - ωk1).
      const int rp = r0 + i;
      emit(rp, ck + i, -0.5);
      emit(rp, ck + 2 + i, -h / 8.0);
      emit(rp, cm + i, 1.0);
      emit(rp, c1 + i, -0.5);
      emit(rp, c1 + 2 + i, h / 8.0);
    }
    for (int i = 0; i < 2; ++i) {
      // Interpolation, velocity row: ωm - (ωk + ωk1)/2 - h/8 (ak - ak1). Active j: 0 θ2, 1 ω1, 2 ω2, 3 τ1, 4 τ2.
      const int rv = r0 + 2 + i;
      for (int j = 0; j < kActive; ++j) emit(rv, ck + 1 + j, -h / 8.0 * ja(pk, i, j) + (j == 1 + i ? -0.5 : 0.0));
      emit(rv, cm + 2 + i, 1.0);
      for (int j = 0; j < kActive; ++j) emit(rv, c1 + 1 + j, h / 8.0 * ja(p1, i, j) + (j == 1 + i ? -0.5 : 0.0));
    }
    for (int i = 0; i < 2; ++i) {
      // Collocation, position row: θk1 - θk - h/6 (ωk + 4 ωm + ωk1).
      const int rp = r0 + 4 + i;
      emit(rp, ck + i, -1.0);
      emit(rp, ck + 2 + i, -h / 6.0);
      emit(rp, cm + 2 + i, -4.0 * h / 6.0);
      emit(rp, c1 + i, 1.0);
      emit(rp, c1 + 2 + i, -h / 6.0);
    }
    for (int i = 0; i < 2; ++i) {
      // Collocation, velocity row: ωk1 - ωk - h/6 (ak + 4 am + ak1).
      const int rv = r0 + 6 + i;
      for (int j = 0; j < kActive; ++j) emit(rv, ck + 1 + j, -h / 6.0 * ja(pk, i, j) + (j == 1 + i ? -1.0 : 0.0));
      for (int j = 0; j < kActive; ++j) emit(rv, cm + 1 + j, -4.0 * h / 6.0 * ja(pm, i, j));
      for (int j = 0; j < kActive; ++j) emit(rv, c1 + 1 + j, -h / 6.0 * ja(p1, i, j) + (j == 1 + i ? 1.0 : 0.0));
    }
  }
}

// The limit rows' nonzeros (after the defects'); z == nullptr: structure only.
template <typename Emit>
void HermiteSimpson::limit_entries(const double* z, Emit&& emit) const noexcept {
  if (rate_on_) {
    for (int k = 0; k < n_; ++k) {
      const int ck = kVarsPerPoint * (2 * k) + 4, cm = ck + kVarsPerPoint, c1 = cm + kVarsPerPoint;
      for (int i = 0; i < kNumJoints; ++i) {
        const double c = 1.0 / (h_ * model_.torque_constant()(i));
        const int r = first_rate_row() + 4 * k + 2 * i;
        emit(r, ck + i, -3.0 * c);
        emit(r, cm + i, 4.0 * c);
        emit(r, c1 + i, -c);
        emit(r + 1, ck + i, c);
        emit(r + 1, cm + i, -4.0 * c);
        emit(r + 1, c1 + i, 3.0 * c);
      }
    }
  }
  if (limits_.rms_rows) {
    for (int i = 0; i < kNumJoints; ++i) {
      const double ik2 = 1.0 / (model_.torque_constant()(i) * model_.torque_constant()(i));
      for (int p = 0; p < num_points(); ++p) {
        const int c = kVarsPerPoint * p + 4 + i;
        emit(first_rms_row() + i, c, z ? 2.0 * weight(p) * ik2 * z[c] : 0.0);
      }
    }
  }
}

void HermiteSimpson::jacobian_structure(int* rows, int* cols) const noexcept {
  int n = 0;
  auto put = [&](int r, int c, double) {
    rows[n] = r;
    cols[n] = c;
    ++n;
  };
  jacobian_entries(nullptr, put);
  limit_entries(nullptr, put);
}

void HermiteSimpson::jacobian_values(const double* z, double* values) noexcept {
  update_derivs(z);
  int n = 0;
  auto put = [&](int, int, double v) { values[n++] = v; };
  jacobian_entries(derivs_.data(), put);
  limit_entries(z, put);
}

void HermiteSimpson::hessian_structure(int* rows, int* cols) const noexcept {
  int n = 0;
  for (int p = 0; p < num_points(); ++p) {
    const int c0 = kVarsPerPoint * p + 1;  // first active variable (θ2)
    for (int a = 0; a < kActive; ++a)
      for (int b = 0; b <= a; ++b) {
        rows[n] = c0 + a;
        cols[n] = c0 + b;
        ++n;
      }
  }
}

void HermiteSimpson::hessian_values(const double* z, double sigma, const double* lambda, double* values) noexcept {
  update_derivs(z);
  const double h = h_;
  int n = 0;
  // RMS rows: λ_r 2 w_p / Kt_i² on the τ_i diagonal (the rate rows are linear).
  double rms_mult[2] = {0.0, 0.0};
  for (int i = 0; i < num_rms_rows(); ++i)
    rms_mult[i] = lambda[first_rms_row() + i] / (model_.torque_constant()(i) * model_.torque_constant()(i));
  for (int p = 0; p < num_points(); ++p) {
    // mu_i: total multiplier on the acceleration a_i(p) (see the constraint rows above).
    double mu[2] = {0.0, 0.0};
    for (int i = 0; i < 2; ++i) {
      if (p % 2 == 1) {
        const int k = p / 2;
        mu[i] = -4.0 * h / 6.0 * lambda[kConsPerSegment * k + 6 + i];
      } else {
        const int k = p / 2;
        if (k < n_) mu[i] += -h / 8.0 * lambda[kConsPerSegment * k + 2 + i] - h / 6.0 * lambda[kConsPerSegment * k + 6 + i];
        if (k > 0)
          mu[i] += h / 8.0 * lambda[kConsPerSegment * (k - 1) + 2 + i] - h / 6.0 * lambda[kConsPerSegment * (k - 1) + 6 + i];
      }
    }
    const PointDerivs& d = derivs_[static_cast<std::size_t>(p)];
    for (int a = 0; a < kActive; ++a)
      for (int b = 0; b <= a; ++b) {
        const int hi = Jet5::hidx(b, a);
        double v = mu[0] * d.ha[0][hi] + mu[1] * d.ha[1][hi];
        if (a == b && a >= 3) {  // objective eq. (29) and the RMS rows, τ diagonal
          v += sigma * 2.0 * weight(p) * loss_coeff_(a - 3);
          if (limits_.rms_rows) v += 2.0 * weight(p) * rms_mult[a - 3];
        }
        values[n++] = v;
      }
  }
}

}  // namespace ddscara::planner
