#include "epc/localization/icp.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <nanoflann.hpp>
#include <utility>

#include "epc/core/check.hpp"

namespace epc {
namespace {

/// nanoflann's view of the reference samples.
struct SampleCloud {
  std::vector<Eigen::Vector2d> points;
  std::size_t kdtree_get_point_count() const { return points.size(); }
  double kdtree_get_pt(std::size_t i, std::size_t d) const {
    return points[i](static_cast<int>(d));
  }
  template <class Box>
  bool kdtree_get_bbox(Box& /*box*/) const {
    return false;
  }
};

using SampleTree =
    nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<double, SampleCloud>,
                                        SampleCloud, 2, std::uint32_t>;

Eigen::Vector2d Perp(const Eigen::Vector2d& v) { return {-v.y(), v.x()}; }

// Scatter (m^2) a noise-free straight wall may show in the corner test: rounding, 1 mm RMS.
constexpr double kStraightFloor2 = 1e-6;

}  // namespace

const char* ToString(IcpStatus status) {
  switch (status) {
    case IcpStatus::kConverged:
      return "converged";
    case IcpStatus::kNotConverged:
      return "not converged (iteration cap)";
    case IcpStatus::kTooFewPoints:
      return "too few correspondences";
    case IcpStatus::kDegenerate:
      return "degenerate (a direction of the pose is unobservable)";
  }
  return "unknown";
}

void IcpSettings::Validate() const {
  EPC_CHECK(max_iterations >= 1 && max_iterations <= 10'000,
            "IcpSettings.max_iterations must be in [1, 10000], got " << max_iterations);
  EPC_CHECK(std::isfinite(max_correspondence_distance_m) && max_correspondence_distance_m > 0.0,
            "IcpSettings.max_correspondence_distance_m must be > 0, got "
                << max_correspondence_distance_m);
  EPC_CHECK(std::isfinite(translation_tolerance_m) && translation_tolerance_m > 0.0,
            "IcpSettings.translation_tolerance_m must be > 0, got " << translation_tolerance_m);
  EPC_CHECK(std::isfinite(rotation_tolerance_rad) && rotation_tolerance_rad > 0.0,
            "IcpSettings.rotation_tolerance_rad must be > 0, got " << rotation_tolerance_rad);
  EPC_CHECK(min_correspondences >= 3,
            "IcpSettings.min_correspondences must be >= 3, got " << min_correspondences);
  EPC_CHECK(std::isfinite(degeneracy_ratio) && degeneracy_ratio > 0.0 && degeneracy_ratio < 1.0,
            "IcpSettings.degeneracy_ratio must be in (0, 1), got " << degeneracy_ratio);
  EPC_CHECK(std::isfinite(tilt_information_factor) && tilt_information_factor >= 0.0,
            "IcpSettings.tilt_information_factor must be >= 0, got " << tilt_information_factor);
  EPC_CHECK(std::isfinite(unobserved_std_m) && unobserved_std_m > 0.0,
            "IcpSettings.unobserved_std_m must be > 0, got " << unobserved_std_m);
  EPC_CHECK(std::isfinite(range_noise_std_m) && range_noise_std_m >= 0.0,
            "IcpSettings.range_noise_std_m must be >= 0, got " << range_noise_std_m);
  EPC_CHECK(std::isfinite(map_sample_spacing_m) && map_sample_spacing_m >= 1e-3,
            "IcpSettings.map_sample_spacing_m must be >= 0.001, got " << map_sample_spacing_m);
  EPC_CHECK(normal_half_window >= 1 && normal_half_window <= 1000,
            "IcpSettings.normal_half_window must be in [1, 1000], got " << normal_half_window);
  EPC_CHECK(std::isfinite(normal_radius_m) && normal_radius_m > 0.0,
            "IcpSettings.normal_radius_m must be > 0, got " << normal_radius_m);
  EPC_CHECK(normal_min_points >= 2,
            "IcpSettings.normal_min_points must be >= 2, got " << normal_min_points);
  EPC_CHECK(std::isfinite(normal_max_rms_m) && normal_max_rms_m > 0.0,
            "IcpSettings.normal_max_rms_m must be > 0, got " << normal_max_rms_m);
}

struct PointToLineIcp::Impl {
  SampleCloud cloud;
  std::vector<std::uint32_t> line_of_sample;  // sample -> reference line
  std::vector<Eigen::Vector2d> line_point, line_normal;
  std::vector<Eigen::Vector2d> line_direction;  // map walls: unit a -> b; scans: zero
  std::vector<double> line_length;              // map walls: |b - a|; scans: zero
  std::vector<double> line_variance;       // variance of the line's offset along its normal, m^2
  std::vector<double> line_tilt_variance;  // variance of the line's normal angle, rad^2
  SampleTree tree{2, cloud,
                  nanoflann::KDTreeSingleIndexAdaptorParams(
                      10, nanoflann::KDTreeSingleIndexAdaptorFlags::SkipInitialBuildIndex)};

  void Clear() {
    cloud.points.clear();
    line_of_sample.clear();
    line_point.clear();
    line_normal.clear();
    line_direction.clear();
    line_length.clear();
    line_variance.clear();
    line_tilt_variance.clear();
  }
};

PointToLineIcp::PointToLineIcp(IcpSettings settings)
    : settings_(std::move(settings)), impl_(std::make_unique<Impl>()) {
  settings_.Validate();
}
PointToLineIcp::~PointToLineIcp() = default;
PointToLineIcp::PointToLineIcp(PointToLineIcp&&) noexcept = default;
PointToLineIcp& PointToLineIcp::operator=(PointToLineIcp&&) noexcept = default;

std::size_t PointToLineIcp::reference_size() const { return impl_->line_point.size(); }

void PointToLineIcp::SetReference(const WallMap& map) {
  Impl& m = *impl_;
  m.Clear();
  for (std::size_t s = 0; s < map.size(); ++s) {
    const WallSegment& w = map.segments()[s];
    const auto line = static_cast<std::uint32_t>(m.line_point.size());
    m.line_point.push_back(w.a);
    m.line_normal.push_back(map.Normal(s));
    m.line_direction.push_back((w.b - w.a) / w.length());
    m.line_length.push_back(w.length());
    m.line_variance.push_back(0.0);
    m.line_tilt_variance.push_back(0.0);
    const int pieces =
        std::max(1, static_cast<int>(std::ceil(w.length() / settings_.map_sample_spacing_m)));
    for (int k = 0; k <= pieces; ++k) {
      const double u = static_cast<double>(k) / static_cast<double>(pieces);
      m.cloud.points.push_back(w.a + u * (w.b - w.a));
      m.line_of_sample.push_back(line);
    }
  }
  m.tree.buildIndex();
}

void PointToLineIcp::SetReference(const LaserScan& scan) {
  Impl& m = *impl_;
  m.Clear();
  const int n = static_cast<int>(scan.size());
  const int w = settings_.normal_half_window;
  const double radius2 = settings_.normal_radius_m * settings_.normal_radius_m;
  const double sigma2 = settings_.range_noise_std_m * settings_.range_noise_std_m;
  for (int j = 0; j < n; ++j) {
    const Eigen::Vector2d& q = scan.point[static_cast<std::size_t>(j)];
    const int bj = scan.beam[static_cast<std::size_t>(j)];
    Eigen::Vector2d sum = Eigen::Vector2d::Zero();
    Eigen::Matrix2d outer = Eigen::Matrix2d::Zero();
    int count = 0;
    // Walk outwards along the scan on both sides, stopping at a gap in the wall.
    for (int dir = -1; dir <= 1; dir += 2) {
      for (int k = (dir < 0 ? j : j + 1); k >= 0 && k < n; k += dir) {
        const auto ks = static_cast<std::size_t>(k);
        if (std::abs(scan.beam[ks] - bj) > w || (scan.point[ks] - q).squaredNorm() > radius2) {
          break;
        }
        sum += scan.point[ks];
        outer.noalias() += scan.point[ks] * scan.point[ks].transpose();
        ++count;
      }
    }
    if (count < settings_.normal_min_points) continue;
    const Eigen::Vector2d centroid = sum / count;
    const Eigen::Matrix2d cov = outer / count - centroid * centroid.transpose();
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(cov);
    if (eig.info() != Eigen::Success || !(eig.eigenvalues()(0) >= -1e-12)) continue;
    const Eigen::Vector2d normal = eig.eigenvectors().col(0).normalized();
    const double incidence = normal.dot(centroid.normalized());
    // The corner test: a straight wall scatters about its line by the range noise's component
    // along the normal, sigma_r (n' b); more (beyond a 3-sigma chi-square margin, or the
    // absolute cap) is a bend. A fixed cap alone keeps corners seen at grazing incidence, whose
    // lines are biased and bias the registration (measured: 1.8 mm per scan in the room).
    const double scatter2 = std::max(0.0, eig.eigenvalues()(0));
    const double margin = 1.0 + 3.0 * std::sqrt(2.0 / std::max(1, count - 2));
    const double expected2 = sigma2 * incidence * incidence * margin + kStraightFloor2;
    const double cap = settings_.normal_max_rms_m;
    if (scatter2 > std::min(cap * cap, expected2)) continue;
    m.line_of_sample.push_back(static_cast<std::uint32_t>(m.line_point.size()));
    m.cloud.points.push_back(q);
    m.line_point.push_back(centroid);
    m.line_normal.push_back(normal);
    m.line_direction.push_back(Eigen::Vector2d::Zero());
    m.line_length.push_back(0.0);
    // The line's offset averages `count` returns, but neighbouring lines share them: summed over
    // the correspondences, the reference's noise acts as that of one return per line.
    m.line_variance.push_back(sigma2 * incidence * incidence);
    // The fitted normal's angle: each return's noise along the normal, sigma_r (n' b), levers it
    // by its offset along the line, so var(phi) = sigma_r^2 (n' b)^2 / (count * spread^2).
    const double spread2 = std::max(eig.eigenvalues()(1), 1e-12);
    m.line_tilt_variance.push_back(sigma2 * incidence * incidence / (count * spread2));
  }
  m.tree.buildIndex();
}

std::uint32_t PointToLineIcp::Match(const Eigen::Vector2d& p, double gate2) const {
  const Impl& m = *impl_;
  constexpr std::uint32_t kNone = std::numeric_limits<std::uint32_t>::max();
  std::array<std::uint32_t, kCandidates> index{};
  std::array<double, kCandidates> dist2{};
  const std::size_t found = m.tree.knnSearch(p.data(), kCandidates, index.data(), dist2.data());
  std::uint32_t best = kNone;
  double best_d2 = gate2;
  for (std::size_t c = 0; c < found; ++c) {
    if (dist2[c] > gate2) break;  // sorted by distance
    const std::uint32_t line = m.line_of_sample[index[c]];
    double d2 = dist2[c];
    if (m.line_length[line] > 0.0) {
      // A wall: the distance to the segment, so that a point near a corner takes its own wall
      // even when a sample of the other wall is nearer.
      const double u = std::clamp((p - m.line_point[line]).dot(m.line_direction[line]), 0.0,
                                  m.line_length[line]);
      d2 = (p - m.line_point[line] - u * m.line_direction[line]).squaredNorm();
    } else if (c > 0) {
      break;  // a scan reference: the nearest return's line
    }
    if (d2 <= best_d2) {
      best_d2 = d2;
      best = line;
    }
  }
  return best;
}

IcpResult PointToLineIcp::Align(const LaserScan& reading, const Eigen::Vector3d& initial_guess) {
  Impl& m = *impl_;
  const IcpSettings& s = settings_;
  IcpResult result;
  result.pose = initial_guess.allFinite() ? initial_guess : Eigen::Vector3d::Zero();
  const double su2 = s.unobserved_std_m * s.unobserved_std_m;
  result.covariance = su2 * Eigen::Matrix3d::Identity();
  if (m.line_point.empty() || reading.size() == 0 || !initial_guess.allFinite()) return result;

  const double gate2 = s.max_correspondence_distance_m * s.max_correspondence_distance_m;
  const double sigma2 = s.range_noise_std_m * s.range_noise_std_m;
  Eigen::Vector3d xi = result.pose, last_step = Eigen::Vector3d::Zero();
  for (int iter = 1; iter <= s.max_iterations; ++iter) {
    const double c = std::cos(xi(2)), sn = std::sin(xi(2));
    Eigen::Matrix2d R;
    R << c, -sn, sn, c;
    Eigen::Matrix3d H = Eigen::Matrix3d::Zero(), N = Eigen::Matrix3d::Zero();
    Eigen::Matrix3d H_tilt = Eigen::Matrix3d::Zero();  // the information normal errors fake
    Eigen::Vector3d g = Eigen::Vector3d::Zero();
    double sum_e2 = 0.0, sum_r2 = 0.0;
    int count = 0;
    for (std::size_t i = 0; i < reading.size(); ++i) {
      const Eigen::Vector2d& p = reading.point[i];
      const Eigen::Vector2d rp = R * p;
      const Eigen::Vector2d pw = rp + xi.head<2>();
      const std::uint32_t line = Match(pw, gate2);
      if (line == std::numeric_limits<std::uint32_t>::max()) continue;
      const Eigen::Vector2d& n = m.line_normal[line];
      const double e = n.dot(pw - m.line_point[line]);
      if (e * e > gate2) continue;
      Eigen::Vector3d grad;
      grad << n.x(), n.y(), n.dot(Perp(rp));
      const double r2 = p.squaredNorm();
      const double along = r2 > 0.0 ? n.dot(rp) / std::sqrt(r2) : 0.0;  // n' R u_i
      const double var = sigma2 * along * along + m.line_variance[line];
      H.noalias() += grad * grad.transpose();
      N.noalias() += var * grad * grad.transpose();
      if (m.line_tilt_variance[line] > 0.0) {
        // A normal tilted by phi adds phi [n_perp; n_perp' R' p] to the gradient.
        const Eigen::Vector2d n_perp = Perp(n);
        Eigen::Vector3d grad_tilt;
        grad_tilt << n_perp.x(), n_perp.y(), n_perp.dot(Perp(rp));
        H_tilt.noalias() += m.line_tilt_variance[line] * grad_tilt * grad_tilt.transpose();
      }
      g += e * grad;
      sum_e2 += e * e;
      sum_r2 += r2;
      ++count;
    }
    result.iterations = iter;
    result.correspondences = count;
    if (count < s.min_correspondences) {
      result.status = IcpStatus::kTooFewPoints;
      result.pose = xi;
      return result;
    }
    // Scaled coordinates (t, L theta): translations and rotations compare in metres.
    const double L = std::max(0.1, std::sqrt(sum_r2 / count));
    const Eigen::Vector3d d_inv(1.0, 1.0, 1.0 / L);
    const Eigen::Matrix3d Hn = d_inv.asDiagonal() * H * d_inv.asDiagonal();
    const Eigen::Matrix3d Hn_tilt = d_inv.asDiagonal() * H_tilt * d_inv.asDiagonal();
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(Hn);
    const Eigen::Vector3d lambda = eig.eigenvalues();
    const Eigen::Matrix3d& V = eig.eigenvectors();
    const double lambda_max = lambda(2);
    Eigen::Matrix3d Hn_pinv = Eigen::Matrix3d::Zero(), null_proj = Eigen::Matrix3d::Zero();
    bool degenerate = false;
    for (int k = 0; k < 3; ++k) {
      const double faked = V.col(k).dot(Hn_tilt * V.col(k));
      if (lambda_max > 0.0 && lambda(k) > s.degeneracy_ratio * lambda_max &&
          lambda(k) > s.tilt_information_factor * faked) {
        Hn_pinv.noalias() += V.col(k) * V.col(k).transpose() / lambda(k);
      } else {
        null_proj.noalias() += V.col(k) * V.col(k).transpose();
        degenerate = true;
      }
    }
    const Eigen::Vector3d step_n = -Hn_pinv * (d_inv.asDiagonal() * g);
    const Eigen::Vector3d step = d_inv.asDiagonal() * step_n;
    xi += step;
    const Eigen::Matrix3d Nn = d_inv.asDiagonal() * N * d_inv.asDiagonal();
    Eigen::Matrix3d cov_n = Hn_pinv * Nn * Hn_pinv + su2 * null_proj;
    cov_n.diagonal().array() += 1e-12;  // keeps a noise-free registration positive definite
    result.covariance = d_inv.asDiagonal() * cov_n * d_inv.asDiagonal();
    result.covariance = 0.5 * (result.covariance + result.covariance.transpose()).eval();
    result.information_eigenvalues = lambda;
    result.rms_residual_m = std::sqrt(sum_e2 / count);
    const auto small = [&s](const Eigen::Vector3d& d) {
      return d.head<2>().norm() < s.translation_tolerance_m &&
             std::abs(d(2)) < s.rotation_tolerance_rad;
    };
    // A point at a corner may change walls with every step, so that the iterates alternate
    // between two fixed points of the correspondences (tens of micrometres apart): the midpoint.
    const bool cycle = iter > 1 && small(step + last_step);
    if (cycle) xi -= 0.5 * step;
    result.pose = xi;
    if (small(step) || cycle) {
      result.status = degenerate ? IcpStatus::kDegenerate : IcpStatus::kConverged;
      return result;
    }
    last_step = step;
  }
  result.status = IcpStatus::kNotConverged;
  return result;
}

}  // namespace epc
