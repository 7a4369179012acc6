#include "epc/traj/spline.hpp"

#include <Eigen/SparseCore>
#include <Eigen/SparseLU>
#include <algorithm>
#include <array>
#include <cmath>

#include "epc/core/check.hpp"

namespace epc {
namespace {

constexpr int kDegree = 7;
constexpr int kCoefficients = kDegree + 1;

// d^r/dtau^r tau^k at tau = 0 or 1: k!/(k-r)! tau^(k-r).
double MonomialDerivative(int k, int r, double tau) {
  if (k < r) return 0.0;
  double f = 1.0;
  for (int j = 0; j < r; ++j) f *= (k - j);
  return f * (k == r ? 1.0 : std::pow(tau, k - r));
}

// k!/(k-r)! (0 for k < r): the factor of tau^(k-r) in d^r/dtau^r tau^k, exact in double.
constexpr auto kFalling = [] {
  std::array<std::array<double, kCoefficients>, 5> f{};
  for (int r = 0; r < 5; ++r) {
    for (int k = r; k < kCoefficients; ++k) {
      double v = 1.0;
      for (int j = 0; j < r; ++j) v *= (k - j);
      f[r][k] = v;
    }
  }
  return f;
}();

// d^r/dtau^r of one segment's polynomials (coefficient rows k = 0..7; columns x, y, z, yaw) at
// tau, by Horner: sum_k k!/(k-r)! c_k tau^(k-r).
inline Eigen::Matrix<double, 1, 4> TauDerivative(const Eigen::Matrix<double, 8, 4>& c, int r,
                                                 double tau) {
  Eigen::Matrix<double, 1, 4> acc = Eigen::Matrix<double, 1, 4>::Zero();
  for (int k = kDegree; k >= r; --k) acc = acc * tau + kFalling[r][k] * c.row(k);
  return acc;
}

}  // namespace

void MinimumSnapSpline::BoundSettings::Validate() const {
  EPC_CHECK(max_speed > 0.0, "MinimumSnapSpline.BoundSettings.max_speed must be > 0");
  EPC_CHECK(max_acceleration > 0.0, "MinimumSnapSpline.BoundSettings.max_acceleration must be > 0");
  EPC_CHECK(std::isfinite(max_speed) || std::isfinite(max_acceleration),
            "MinimumSnapSpline.BoundSettings: give max_speed or max_acceleration");
  EPC_CHECK(samples_per_segment >= 4,
            "MinimumSnapSpline.BoundSettings.samples_per_segment must be >= 4");
  EPC_CHECK(margin > 0.0 && margin <= 1.0,
            "MinimumSnapSpline.BoundSettings.margin must be in (0, 1]");
  EPC_CHECK(iterations >= 0, "MinimumSnapSpline.BoundSettings.iterations must be >= 0");
}

MinimumSnapSpline::MinimumSnapSpline(const Eigen::Matrix3Xd& waypoints, const Eigen::VectorXd& yaws,
                                     const Eigen::VectorXd& segment_times)
    : segment_times_(segment_times) {
  const Eigen::Index M = waypoints.cols() - 1;
  EPC_CHECK(M >= 1, "MinimumSnapSpline: need at least 2 waypoints, got " << waypoints.cols());
  EPC_CHECK(waypoints.allFinite(), "MinimumSnapSpline: waypoints must be finite");
  EPC_CHECK(
      yaws.size() == 0 || yaws.size() == M + 1,
      "MinimumSnapSpline: yaws must be empty or have " << M + 1 << " entries, got " << yaws.size());
  EPC_CHECK(segment_times.size() == M, "MinimumSnapSpline: segment_times must have "
                                           << M << " entries, got " << segment_times.size());
  EPC_CHECK((segment_times.array() > 0.0).all() && segment_times.allFinite(),
            "MinimumSnapSpline: segment_times must be > 0 and finite");
  Solve(waypoints, yaws);
}

void MinimumSnapSpline::Solve(const Eigen::Matrix3Xd& waypoints, const Eigen::VectorXd& yaws) {
  const int M = static_cast<int>(segment_times_.size());
  const int n = kCoefficients * M;
  std::vector<Eigen::Triplet<double>> triplets;
  triplets.reserve(static_cast<std::size_t>(M) * 80);
  Eigen::MatrixXd rhs = Eigen::MatrixXd::Zero(n, 4);
  const auto target = [&](int i) {
    Eigen::Vector4d w;
    w << waypoints.col(i), yaws.size() ? yaws(i) : 0.0;
    return w;
  };
  int row = 0;
  const auto add_value = [&](int segment, double tau, int i) {
    for (int k = 0; k < kCoefficients; ++k) {
      const double v = MonomialDerivative(k, 0, tau);
      if (v != 0.0) triplets.emplace_back(row, kCoefficients * segment + k, v);
    }
    rhs.row(row++) = target(i).transpose();
  };
  // Ends: value and derivatives 1..3 (zero: rest to rest), in normalized time.
  add_value(0, 0.0, 0);
  for (int r = 1; r <= 3; ++r) triplets.emplace_back(row++, r, MonomialDerivative(r, r, 0.0));
  for (int i = 1; i < M; ++i) {
    add_value(i - 1, 1.0, i);
    add_value(i, 0.0, i);
    // d^r/dt^r continuity: (1/T_{i-1}^r) D^r p_{i-1}(1) = (1/T_i^r) D^r p_i(0), scaled by T_avg^r.
    const double Ta = segment_times_(i - 1), Tb = segment_times_(i), Tm = 0.5 * (Ta + Tb);
    for (int r = 1; r <= 6; ++r) {
      const double sa = std::pow(Tm / Ta, r), sb = std::pow(Tm / Tb, r);
      for (int k = r; k < kCoefficients; ++k) {
        triplets.emplace_back(row, kCoefficients * (i - 1) + k, sa * MonomialDerivative(k, r, 1.0));
      }
      triplets.emplace_back(row, kCoefficients * i + r, -sb * MonomialDerivative(r, r, 0.0));
      ++row;
    }
  }
  add_value(M - 1, 1.0, M);
  for (int r = 1; r <= 3; ++r) {
    for (int k = r; k < kCoefficients; ++k) {
      triplets.emplace_back(row, kCoefficients * (M - 1) + k, MonomialDerivative(k, r, 1.0));
    }
    ++row;
  }
  EPC_ASSERT(row == n);
  Eigen::SparseMatrix<double> A(n, n);
  A.setFromTriplets(triplets.begin(), triplets.end());
  A.makeCompressed();
  Eigen::SparseLU<Eigen::SparseMatrix<double>> lu;
  lu.compute(A);
  EPC_CHECK(lu.info() == Eigen::Success, "MinimumSnapSpline: the spline system is singular");
  const Eigen::MatrixXd c = lu.solve(rhs);
  coefficients_.resize(M);
  knots_.assign(M + 1, 0.0);
  for (int i = 0; i < M; ++i) {
    coefficients_[i] = c.middleRows(kCoefficients * i, kCoefficients);
    knots_[i + 1] = knots_[i] + segment_times_(i);
  }
}

int MinimumSnapSpline::SegmentAt(double t, double* tau) const {
  // The last knot <= t (the final segment includes its end).
  const auto it = std::upper_bound(knots_.begin() + 1, knots_.end() - 1, t);
  const int i = static_cast<int>(it - knots_.begin()) - 1;
  *tau = (t - knots_[i]) / segment_times_(i);
  return i;
}

void MinimumSnapSpline::DoEvaluate(double t, FlatState* out) const {
  double tau = 0.0;
  const int i = SegmentAt(t, &tau);
  const double T = segment_times_(i);
  const Coefficients& c = coefficients_[i];
  // Derivative order r in t: d^r/dtau^r / T^r.
  Eigen::Matrix<double, 5, 4> d = Eigen::Matrix<double, 5, 4>::Zero();
  double scale = 1.0;
  for (int r = 0; r <= 4; ++r) {
    d.row(r) = TauDerivative(c, r, tau) / scale;
    scale *= T;
  }
  out->position = d.block<1, 3>(0, 0).transpose();
  out->velocity = d.block<1, 3>(1, 0).transpose();
  out->acceleration = d.block<1, 3>(2, 0).transpose();
  out->jerk = d.block<1, 3>(3, 0).transpose();
  out->snap = d.block<1, 3>(4, 0).transpose();
  out->yaw = d(0, 3);
  out->yaw_rate = d(1, 3);
  out->yaw_acceleration = d(2, 3);
}

Eigen::Vector2d MinimumSnapSpline::SegmentPeaks(int i, int samples) const {
  // Only the velocity and acceleration rows of DoEvaluate, at the same sample times and with the
  // same operations, so the peaks are those of Evaluate bit for bit (FitWithBounds spends most of
  // its time here: 64 samples per segment and pass).
  Eigen::Vector2d peaks = Eigen::Vector2d::Zero();
  for (int s = 0; s <= samples; ++s) {
    double tau = 0.0;
    const int j = SegmentAt(knots_[i] + segment_times_(i) * s / samples, &tau);
    const double T = segment_times_(j);
    const Eigen::Vector3d velocity =
        (TauDerivative(coefficients_[j], 1, tau) / T).head<3>().transpose();
    const Eigen::Vector3d acceleration =
        (TauDerivative(coefficients_[j], 2, tau) / (T * T)).head<3>().transpose();
    peaks(0) = std::max(peaks(0), velocity.norm());
    peaks(1) = std::max(peaks(1), acceleration.norm());
  }
  return peaks;
}

MinimumSnapSpline MinimumSnapSpline::FitWithBounds(const Eigen::Matrix3Xd& waypoints,
                                                   const Eigen::VectorXd& yaws,
                                                   const BoundSettings& bounds) {
  bounds.Validate();
  const Eigen::Index M = waypoints.cols() - 1;
  EPC_CHECK(M >= 1, "MinimumSnapSpline::FitWithBounds: need at least 2 waypoints");
  const double v_max = bounds.margin * bounds.max_speed;
  const double a_max = bounds.margin * bounds.max_acceleration;
  Eigen::VectorXd T0(M);
  for (Eigen::Index i = 0; i < M; ++i) {
    const double d = std::max((waypoints.col(i + 1) - waypoints.col(i)).norm(), 1e-3);
    T0(i) = std::max({d / v_max, std::sqrt(d / a_max), 1e-2});
  }
  // Ratio > 1: the segment is too fast by that time factor (speed scales 1/T, acceleration 1/T^2).
  const auto ratios = [&](const MinimumSnapSpline& s) {
    Eigen::VectorXd r(M);
    for (Eigen::Index i = 0; i < M; ++i) {
      const Eigen::Vector2d p = s.SegmentPeaks(static_cast<int>(i), bounds.samples_per_segment);
      r(i) = std::max(p(0) / v_max, std::sqrt(p(1) / a_max));
    }
    return r;
  };
  // Why the scale field is kept smooth: with C^6 continuity, a segment much longer than its
  // neighbours is not slower; the spline spends the extra time overshooting its waypoints (at a
  // reversal, doubling one segment's time raises its peak speed). Stretching each too-fast
  // segment on its own therefore fed back on itself (the random trajectories, made mostly of
  // reversals, ended with segments 100x too fast) and the final uniform scale then slowed the
  // whole spline by that factor. Scaling a neighbourhood uniformly is exact inside it, so the
  // scale factors change by at most kMaxStep between neighbours (raising, never
  // lowering, to meet the cap), and neighbouring times themselves differ by at most
  // kMaxTimeRatio; together they keep the per-segment update from feeding back on itself.
  constexpr double kTarget = 0.95;          // aim inside the band [0.85, 1]
  constexpr double kMaxTimeRatio = 1.5;     // T_i / T_{i+1} in [1/1.5, 1.5] once reallocated
  const double kMaxStep = std::log(1.1);    // |log s_i - log s_{i+1}| <= kMaxStep
  const double kMaxUpdate = std::log(2.0);  // per pass
  Eigen::VectorXd log_s = Eigen::VectorXd::Zero(M);
  Eigen::VectorXd T = T0;
  Eigen::VectorXd r = ratios(MinimumSnapSpline(waypoints, yaws, T));
  // The pass whose uniformly rescaled spline is shortest is kept, so the result is never slower
  // than the nominal allocation scaled to the bounds.
  Eigen::VectorXd best_T = T;
  double best_alpha = r.maxCoeff();
  for (int it = 0; it < bounds.iterations; ++it) {
    if ((r.array() <= 1.0).all() && (r.array() >= 0.85).all()) break;
    Eigen::VectorXd next =
        log_s + (r.array() / kTarget).log().max(-kMaxUpdate).min(kMaxUpdate).matrix();
    for (Eigen::Index i = 1; i < M; ++i) next(i) = std::max(next(i), next(i - 1) - kMaxStep);
    for (Eigen::Index i = M - 2; i >= 0; --i) next(i) = std::max(next(i), next(i + 1) - kMaxStep);
    if ((next - log_s).cwiseAbs().maxCoeff() < 1e-3) break;  // converged
    T = T0.cwiseProduct(next.array().exp().matrix());
    for (Eigen::Index i = 1; i < M; ++i) T(i) = std::max(T(i), T(i - 1) / kMaxTimeRatio);
    for (Eigen::Index i = M - 2; i >= 0; --i) T(i) = std::max(T(i), T(i + 1) / kMaxTimeRatio);
    log_s = (T.array() / T0.array()).log().matrix();
    r = ratios(MinimumSnapSpline(waypoints, yaws, T));
    if (r.maxCoeff() * T.sum() < best_alpha * best_T.sum()) {
      best_T = T;
      best_alpha = r.maxCoeff();
    }
  }
  // Uniform scaling by alpha scales every derivative of order k by alpha^-k exactly, so the
  // sampled peaks of the worst segment land on the bound; after the loop alpha is within a few
  // percent of 1 (kTarget) and no longer stretches the spline.
  return MinimumSnapSpline(waypoints, yaws, best_T * best_alpha);
}

}  // namespace epc
