#include "epc/localization/laser_scanner.hpp"

#include <cmath>
#include <numbers>
#include <utility>

#include "epc/core/check.hpp"

namespace epc {

void LaserScannerSettings::Validate() const {
  EPC_CHECK(
      std::isfinite(field_of_view_deg) && field_of_view_deg > 0.0 && field_of_view_deg <= 360.0,
      "LaserScannerSettings.field_of_view_deg must be in (0, 360], got " << field_of_view_deg);
  EPC_CHECK(beams >= 2 && beams <= 100'000,
            "LaserScannerSettings.beams must be in [2, 100000], got " << beams);
  EPC_CHECK(std::isfinite(max_range_m) && max_range_m > 0.0,
            "LaserScannerSettings.max_range_m must be > 0, got " << max_range_m);
  EPC_CHECK(std::isfinite(min_range_m) && min_range_m >= 0.0 && min_range_m < max_range_m,
            "LaserScannerSettings.min_range_m must be in [0, max_range_m), got " << min_range_m);
  EPC_CHECK(std::isfinite(range_noise_std_m) && range_noise_std_m >= 0.0,
            "LaserScannerSettings.range_noise_std_m must be >= 0, got " << range_noise_std_m);
  EPC_CHECK(std::isfinite(scan_rate_hz) && scan_rate_hz > 0.0 && scan_rate_hz <= 1e4,
            "LaserScannerSettings.scan_rate_hz must be in (0, 10000], got " << scan_rate_hz);
}

LaserScanner::LaserScanner(LaserScannerSettings settings)
    : settings_(std::move(settings)), normal_(settings_.seed) {
  settings_.Validate();
  const double fov = settings_.field_of_view_deg * std::numbers::pi / 180.0;
  const int b = settings_.beams;
  bearing_.resize(static_cast<std::size_t>(b));
  unit_.resize(static_cast<std::size_t>(b));
  for (int i = 0; i < b; ++i) {
    const double phi = -0.5 * fov + fov * static_cast<double>(i) / static_cast<double>(b - 1);
    bearing_[static_cast<std::size_t>(i)] = phi;
    unit_[static_cast<std::size_t>(i)] = Eigen::Vector2d(std::cos(phi), std::sin(phi));
  }
}

LaserScan LaserScanner::MakeScan() const {
  LaserScan scan;
  scan.Reserve(static_cast<std::size_t>(settings_.beams));
  return scan;
}

void LaserScanner::Scan(const WallMap& map, const Eigen::Vector3d& pose, LaserScan* scan) {
  EPC_CHECK(scan != nullptr, "LaserScanner::Scan: scan must not be null");
  scan->Clear();
  if (!pose.allFinite()) return;
  const Eigen::Vector2d origin = pose.head<2>();
  const double c = std::cos(pose(2)), s = std::sin(pose(2));
  const double sigma = settings_.range_noise_std_m;
  for (std::size_t i = 0; i < unit_.size(); ++i) {
    const Eigen::Vector2d& u = unit_[i];
    const Eigen::Vector2d world(c * u.x() - s * u.y(), s * u.x() + c * u.y());
    const RayHit hit = map.CastRay(origin, world, settings_.max_range_m);
    // One normal per beam, hit or not, so the noise of beam i does not depend on the others.
    const double noise = sigma > 0.0 ? sigma * normal_() : 0.0;
    if (!hit.hit) continue;
    const double r = hit.range + noise;
    if (!(r >= settings_.min_range_m && r <= settings_.max_range_m)) continue;
    scan->beam.push_back(static_cast<int>(i));
    scan->range.push_back(r);
    scan->point.push_back(r * u);
  }
}

}  // namespace epc
