#pragma once
// Random QP instances and a KKT residual check shared by the qp/ tests.

#include <Eigen/Core>
#include <Eigen/Eigenvalues>
#include <Eigen/QR>
#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

#include "epc/qp/qp_types.hpp"

namespace epc::testing {

inline constexpr double kInf = std::numeric_limits<double>::infinity();

/// min 1/2 z'Hz + h'z s.t. l <= A z <= u, lb <= z <= ub.
struct QpProblem {
  Eigen::MatrixXd H;
  Eigen::VectorXd h;
  Eigen::MatrixXd A;
  Eigen::VectorXd l, u, lb, ub;
  int n() const { return static_cast<int>(h.size()); }
  int m() const { return static_cast<int>(A.rows()); }
};

inline Eigen::MatrixXd RandomMatrix(int rows, int cols, std::mt19937& rng) {
  std::normal_distribution<double> g(0.0, 1.0);
  Eigen::MatrixXd M(rows, cols);
  for (int j = 0; j < cols; ++j)
    for (int i = 0; i < rows; ++i) M(i, j) = g(rng);
  return M;
}

/// Symmetric positive definite with eigenvalues log-uniform in [lo, hi].
inline Eigen::MatrixXd RandomSpd(int n, double lo, double hi, std::mt19937& rng) {
  std::uniform_real_distribution<double> e(std::log(lo), std::log(hi));
  Eigen::HouseholderQR<Eigen::MatrixXd> qr(RandomMatrix(n, n, rng));
  const Eigen::MatrixXd Q = qr.householderQ();
  Eigen::VectorXd eig(n);
  for (int i = 0; i < n; ++i) eig[i] = std::exp(e(rng));
  Eigen::MatrixXd H = Q * eig.asDiagonal() * Q.transpose();
  return 0.5 * (H + H.transpose());
}

/// Random small QP. Rows are built around a point z_f so the instance is feasible unless
/// `make_infeasible` asks for a contradiction. Includes equalities, duplicated rows, rows
/// with infinite sides and sometimes simple bounds.
inline QpProblem RandomSmallQp(int n, int m, bool with_bounds, bool make_infeasible,
                               std::mt19937& rng) {
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  QpProblem p;
  p.H = RandomSpd(n, 0.1, 10.0, rng);
  p.h = 3.0 * RandomMatrix(n, 1, rng);
  p.A = RandomMatrix(m, n, rng);
  const Eigen::VectorXd zf = RandomMatrix(n, 1, rng);
  Eigen::VectorXd Az = p.A * zf;
  p.l.resize(m);
  p.u.resize(m);
  for (int i = 0; i < m; ++i) {
    const double kind = uni(rng);
    if (i > 0 && kind < 0.08) {  // duplicated row
      p.A.row(i) = p.A.row(i - 1) * (uni(rng) < 0.5 ? 1.0 : -2.0);
      Az[i] = p.A.row(i).dot(zf);
    }
    const double lo = Az[i] - 0.5 * uni(rng);
    const double up = Az[i] + 0.5 * uni(rng);
    const double side = uni(rng);
    if (side < 0.1) {
      p.l[i] = p.u[i] = Az[i];  // equality
    } else if (side < 0.35) {
      p.l[i] = lo;
      p.u[i] = kInf;
    } else if (side < 0.6) {
      p.l[i] = -kInf;
      p.u[i] = up;
    } else if (side < 0.65) {
      p.l[i] = -kInf;
      p.u[i] = kInf;
    } else {
      p.l[i] = lo;
      p.u[i] = up;
    }
  }
  if (with_bounds) {
    p.lb.resize(n);
    p.ub.resize(n);
    for (int j = 0; j < n; ++j) {
      const double side = uni(rng);
      p.lb[j] = side < 0.7 ? zf[j] - uni(rng) : -kInf;
      p.ub[j] = side > 0.3 ? zf[j] + uni(rng) : kInf;
      if (side > 0.95) p.lb[j] = p.ub[j] = zf[j];
    }
  }
  if (make_infeasible && m >= 2) {
    // Contradiction between rows 0 and 1 (parallel with disjoint ranges), or between three
    // rows a, b and a + b.
    if (m >= 3 && uni(rng) < 0.5) {
      p.A.row(2) = p.A.row(0) + p.A.row(1);
      p.l[0] = 1.0;
      p.u[0] = kInf;
      p.l[1] = 1.0;
      p.u[1] = kInf;
      p.l[2] = -kInf;
      p.u[2] = 2.0 - 0.1 - uni(rng);
    } else {
      const double scale = uni(rng) < 0.5 ? 1.0 : -3.0;
      p.A.row(1) = scale * p.A.row(0);
      p.l[0] = Az[0] + 0.1 + uni(rng);
      p.u[0] = kInf;
      // Row 1 = scale * row 0 forces row 0 below Az[0] + 0.05.
      if (scale > 0) {
        p.l[1] = -kInf;
        p.u[1] = scale * (Az[0] + 0.05);
      } else {
        p.l[1] = scale * (Az[0] + 0.05);
        p.u[1] = kInf;
      }
    }
  }
  return p;
}

/// Condensed MPC QP of a random stable (Ad, Bd) system: u = (u_0 .. u_{N-1}) stacked,
/// x = S u + T x0, cost sum ||x_k - r||_Q^2 + ||u_k||_R^2, input bounds as simple bounds,
/// state box as two-sided rows. Bounds are built around a random admissible input sequence
/// so the instance is feasible; a far reference makes many constraints active.
inline QpProblem RandomMpcQp(int nx, int nu, int N, std::mt19937& rng, bool state_rows = true) {
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  Eigen::MatrixXd Ad = RandomMatrix(nx, nx, rng);
  const double rho = Ad.eigenvalues().cwiseAbs().maxCoeff();
  Ad *= (0.7 + 0.35 * uni(rng)) / rho;
  const Eigen::MatrixXd Bd = RandomMatrix(nx, nu, rng);
  const Eigen::VectorXd x0 = 2.0 * RandomMatrix(nx, 1, rng);
  const int n = nu * N;
  Eigen::MatrixXd S = Eigen::MatrixXd::Zero(nx * N, n);
  Eigen::VectorXd c(nx * N);
  Eigen::MatrixXd Apow = Ad;
  for (int k = 0; k < N; ++k) {
    c.segment(k * nx, nx) = Apow * x0;
    Apow = Ad * Apow;
    for (int j = 0; j <= k; ++j) {
      Eigen::MatrixXd P = Bd;
      for (int i = j; i < k; ++i) P = Ad * P;
      S.block(k * nx, j * nu, nx, nu) = P;
    }
  }
  const double q = 1.0 + 9.0 * uni(rng);
  const double r = 0.01 + 0.1 * uni(rng);
  const Eigen::VectorXd ref = 4.0 * RandomMatrix(nx, 1, rng);
  Eigen::VectorXd xref(nx * N);
  for (int k = 0; k < N; ++k) xref.segment(k * nx, nx) = ref;
  QpProblem p;
  p.H = q * S.transpose() * S + r * Eigen::MatrixXd::Identity(n, n);
  p.H = 0.5 * (p.H + p.H.transpose());
  p.h = q * S.transpose() * (c - xref);
  const double umax = 0.5 + uni(rng);
  p.lb = Eigen::VectorXd::Constant(n, -umax);
  p.ub = Eigen::VectorXd::Constant(n, umax);
  Eigen::VectorXd uf(n);
  for (int i = 0; i < n; ++i) uf[i] = umax * (2.0 * uni(rng) - 1.0) * 0.9;
  const Eigen::VectorXd xf = S * uf + c;
  if (state_rows) {
    p.A = S;
    p.l = xf - Eigen::VectorXd::Constant(nx * N, 0.2 + uni(rng));
    p.u = xf + Eigen::VectorXd::Constant(nx * N, 0.2 + uni(rng));
    for (int i = 0; i < nx * N; ++i) {
      if (uni(rng) < 0.3) p.l[i] = -kInf;
      if (uni(rng) < 0.3) p.u[i] = kInf;
    }
    p.l -= c;
    p.u -= c;
  } else {
    p.A.resize(0, n);
    p.l.resize(0);
    p.u.resize(0);
  }
  return p;
}

/// Feasible, semidefinite and badly scaled: an LP-like QP (H = F'F of rank `rank`), `me` equality
/// rows and `mi` one-sided rows with 40 % of their entries nonzero, rows and columns scaled over
/// `decades` decades, 0 <= z <= 1e4, a linear term up to 1e3. All rows hold at a point z_f >= 0,
/// so the instance is feasible. The proximal mode's early iterates are far out (|z| ~ |h| / rho),
/// where the factorisation's error on the active set exceeds 1e-9.
inline QpProblem RandomSemidefiniteScaledQp(int n, int me, int mi, int rank, double decades,
                                            std::mt19937& rng) {
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  std::normal_distribution<double> g(0.0, 1.0);
  QpProblem p;
  const Eigen::MatrixXd F = RandomMatrix(rank, n, rng);
  p.H = F.transpose() * F;
  const int m = me + mi;
  Eigen::VectorXd column_scale(n);
  for (int j = 0; j < n; ++j) column_scale[j] = std::pow(10.0, decades * (unit(rng) - 0.5));
  p.A.setZero(m, n);
  for (int i = 0; i < m; ++i) {
    const double row_scale = std::pow(10.0, decades * (unit(rng) - 0.5));
    for (int j = 0; j < n; ++j) {
      if (unit(rng) < 0.4) p.A(i, j) = g(rng) * row_scale * column_scale[j];
    }
  }
  Eigen::VectorXd z_f(n);
  for (int j = 0; j < n; ++j) {
    z_f[j] = unit(rng) < 0.6 ? std::abs(g(rng)) * std::pow(10.0, 2.0 * unit(rng)) : 0.0;
  }
  const Eigen::VectorXd Az = p.A * z_f;
  p.l.resize(m);
  p.u.resize(m);
  for (int i = 0; i < m; ++i) {
    p.u[i] = i < me ? Az[i] : Az[i] + (unit(rng) < 0.5 ? std::abs(g(rng)) : 0.0);
    p.l[i] = i < me ? Az[i] : -kInf;
  }
  p.h.resize(n);
  for (int j = 0; j < n; ++j) p.h[j] = g(rng) * std::pow(10.0, 3.0 * unit(rng));
  p.lb = Eigen::VectorXd::Zero(n);
  p.ub = Eigen::VectorXd::Constant(n, 1e4);
  return p;
}

struct KktResiduals {
  double stationarity = 0.0;  // ||Hz + h + A'lambda + mu||_inf / scale
  double primal = 0.0;        // worst scaled bound violation
  double dual = 0.0;          // worst wrongly signed multiplier
  double complementarity = 0.0;
  double Max() const { return std::max({stationarity, primal, dual, complementarity}); }
};

/// KKT residuals of (z, lambda, mu) with the sign convention of qp_types.hpp. Stationarity is
/// scaled by 1 + ||H||_inf ||z||_inf + ||h||_inf + multiplier terms; bounds by 1 + |bound|;
/// complementarity by |multiplier| * distance to the active side.
inline KktResiduals ComputeKkt(const QpProblem& p, const Eigen::VectorXd& z,
                               const Eigen::VectorXd& lambda, const Eigen::VectorXd& mu) {
  KktResiduals res;
  const int n = p.n();
  const int m = p.m();
  Eigen::VectorXd g = p.H * z + p.h;
  double scale = 1.0 + p.H.cwiseAbs().rowwise().sum().maxCoeff() * z.cwiseAbs().maxCoeff() +
                 p.h.cwiseAbs().maxCoeff();
  if (m > 0) {
    g += p.A.transpose() * lambda;
    scale += (p.A.transpose() * lambda.cwiseAbs()).cwiseAbs().maxCoeff();
  }
  if (p.lb.size() > 0 || p.ub.size() > 0) {
    g += mu;
    scale += mu.cwiseAbs().maxCoeff();
  } else {
    res.dual = std::max(res.dual, mu.cwiseAbs().maxCoeff());
  }
  res.stationarity = g.cwiseAbs().maxCoeff() / scale;
  auto side = [&](double value, double lo, double up, double y, double row_norm) {
    const double lo_s = std::isfinite(lo) ? (lo - value) / (row_norm * (1.0 + std::abs(lo))) : 0.0;
    const double up_s = std::isfinite(up) ? (value - up) / (row_norm * (1.0 + std::abs(up))) : 0.0;
    res.primal = std::max({res.primal, lo_s, up_s});
    if (y > 0.0) {
      if (!std::isfinite(up))
        res.dual = std::max(res.dual, y);
      else
        res.complementarity = std::max(res.complementarity,
                                       y * std::abs(value - up) / (row_norm * (1 + std::abs(up))));
    } else if (y < 0.0) {
      if (!std::isfinite(lo))
        res.dual = std::max(res.dual, -y);
      else
        res.complementarity = std::max(res.complementarity,
                                       -y * std::abs(value - lo) / (row_norm * (1 + std::abs(lo))));
    }
  };
  if (m > 0) {
    const Eigen::VectorXd Az = p.A * z;
    for (int i = 0; i < m; ++i)
      side(Az[i], p.l[i], p.u[i], lambda[i], std::max(1e-300, p.A.row(i).norm()));
  }
  for (int j = 0; j < n; ++j) {
    const double lo = p.lb.size() > 0 ? p.lb[j] : -kInf;
    const double up = p.ub.size() > 0 ? p.ub[j] : kInf;
    side(z[j], lo, up, mu[j], 1.0);
  }
  return res;
}

inline double Objective(const QpProblem& p, const Eigen::VectorXd& z) {
  return 0.5 * z.dot(p.H * z) + p.h.dot(z);
}

}  // namespace epc::testing
