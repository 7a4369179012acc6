#include "epc/estimation/measurement.hpp"

#include <algorithm>
#include <cmath>
#include <utility>

#include "epc/core/check.hpp"

namespace epc {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// Distance from p to the nearest finite face of the box (0 if every face is at infinity).
double DepthInside(const Eigen::AlignedBox3d& box, const Eigen::Vector3d& p) {
  double depth = kInf;
  for (int i = 0; i < 3; ++i) {
    if (std::isfinite(box.min()(i))) depth = std::min(depth, p(i) - box.min()(i));
    if (std::isfinite(box.max()(i))) depth = std::min(depth, box.max()(i) - p(i));
  }
  return std::isfinite(depth) ? std::max(depth, 0.0) : 0.0;
}

std::vector<int> PositionChannels(const MeasurementSettings& s) {
  std::vector<int> channels;
  for (int c = 0; c < static_cast<int>(s.measured.size()); ++c) {
    for (int a = 0; a < 3; ++a) {
      if (s.measured[c] == s.position_indices(a)) channels.push_back(c);
    }
  }
  return channels;
}

}  // namespace

void MeasurementSettings::Validate() const {
  EPC_CHECK(state_size > 0, "MeasurementSettings.state_size must be > 0, got " << state_size);
  EPC_CHECK(!measured.empty(), "MeasurementSettings.measured must not be empty");
  for (int i : measured) {
    EPC_CHECK(i >= 0 && i < state_size,
              "MeasurementSettings.measured index " << i << " outside [0, " << state_size << ")");
  }
  EPC_CHECK(sigma.size() == static_cast<Eigen::Index>(measured.size()),
            "MeasurementSettings.sigma must have one entry per measured state ("
                << measured.size() << "), got " << sigma.size());
  EPC_CHECK((sigma.array() > 0.0).all() && sigma.allFinite(),
            "MeasurementSettings.sigma must be > 0 and finite");
  for (int a = 0; a < 3; ++a) {
    EPC_CHECK(position_indices(a) >= -1 && position_indices(a) < state_size,
              "MeasurementSettings.position_indices(" << a << ") must be -1 or a state index");
  }
  for (std::size_t z = 0; z < zones.size(); ++z) {
    const auto& zone = zones[z];
    EPC_CHECK(zone.sigma >= 0.0 && std::isfinite(zone.sigma),
              "MeasurementSettings.zones[" << z << "].sigma must be >= 0");
    EPC_CHECK(zone.growth >= 0.0 && std::isfinite(zone.growth),
              "MeasurementSettings.zones[" << z << "].growth must be >= 0");
    EPC_CHECK(zone.t_begin < zone.t_end,
              "MeasurementSettings.zones[" << z << "].t_begin must be < t_end");
    for (int c : zone.channels) {
      EPC_CHECK(c >= 0 && c < static_cast<int>(measured.size()),
                "MeasurementSettings.zones[" << z << "].channels entry " << c << " out of range");
    }
  }
}

MeasurementSettings MeasurementSettings::MotionCaptureTranslation() { return {}; }

MeasurementSettings MeasurementSettings::MotionCaptureQuadrotor() {
  MeasurementSettings s;
  s.state_size = 12;
  s.measured = {0, 1, 2, 6, 7, 8};
  s.sigma.resize(6);
  s.sigma << 1e-3, 1e-3, 1e-3, 2e-3, 2e-3, 2e-3;
  return s;
}

MeasurementSettings MeasurementSettings::MotionCaptureWithGyroQuadrotor() {
  MeasurementSettings s = MotionCaptureQuadrotor();
  s.measured = {0, 1, 2, 6, 7, 8, 9, 10, 11};
  s.sigma.resize(9);
  s.sigma << 1e-3, 1e-3, 1e-3, 2e-3, 2e-3, 2e-3, 5e-3, 5e-3, 5e-3;
  return s;
}

MeasurementSettings MeasurementSettings::Chapter5LineNoise(MeasurementSettings base) {
  NoiseZone zone;
  zone.region.min()(1) = -0.5;
  zone.region.max()(1) = 0.5;
  zone.sigma = 0.03;
  zone.channels = PositionChannels(base);
  base.zones.push_back(zone);
  return base;
}

MeasurementSettings MeasurementSettings::Chapter5HeightNoise(MeasurementSettings base) {
  NoiseZone zone;
  zone.region.max()(2) = 1.0;
  zone.sigma = 0.03;
  zone.channels = PositionChannels(base);
  base.zones.push_back(zone);
  return base;
}

MeasurementSettings MeasurementSettings::LaserLocalization(
    const std::vector<Eigen::AlignedBox2d>& sparse, double sigma, double growth) {
  MeasurementSettings s;
  s.state_size = 8;
  s.measured = {0, 2, 4};
  s.sigma.resize(3);
  s.sigma << 0.01, 0.01, 0.005;
  s.position_indices = Eigen::Vector3i(0, 2, -1);
  for (const auto& rect : sparse) {
    NoiseZone zone;
    zone.region.min().head<2>() = rect.min();
    zone.region.max().head<2>() = rect.max();
    zone.sigma = sigma;
    zone.growth = growth;
    s.zones.push_back(zone);
  }
  return s;
}

GaussianMeasurement::GaussianMeasurement(MeasurementSettings settings)
    : settings_(std::move(settings)) {
  settings_.Validate();
  H_ = Eigen::MatrixXd::Zero(size(), settings_.state_size);
  for (int c = 0; c < size(); ++c) H_(c, settings_.measured[c]) = 1.0;
  normal_.Seed(settings_.seed);
}

void GaussianMeasurement::Variances(const Eigen::Ref<const Eigen::VectorXd>& x, double t,
                                    StridedVector variance) const {
  CheckSize(x, settings_.state_size, 1, "GaussianMeasurement: state");
  variance = settings_.sigma.cwiseAbs2();
  Eigen::Vector3d p = Eigen::Vector3d::Zero();
  for (int a = 0; a < 3; ++a) {
    if (settings_.position_indices(a) >= 0) p(a) = x(settings_.position_indices(a));
  }
  for (const auto& zone : settings_.zones) {
    if (t < zone.t_begin || t >= zone.t_end || !zone.region.contains(p)) continue;
    const double s = zone.sigma + zone.growth * DepthInside(zone.region, p);
    if (zone.channels.empty()) {
      variance.array() += s * s;
    } else {
      for (int c : zone.channels) variance(c) += s * s;
    }
  }
}

void GaussianMeasurement::StandardDeviation(const Eigen::Ref<const Eigen::VectorXd>& x, double t,
                                            Eigen::Ref<Eigen::VectorXd> sigma) const {
  CheckSize(sigma, size(), 1, "GaussianMeasurement: sigma");
  Variances(x, t, sigma);
  sigma = sigma.cwiseSqrt();
}

void GaussianMeasurement::Covariance(const Eigen::Ref<const Eigen::VectorXd>& x, double t,
                                     Eigen::Ref<Eigen::MatrixXd> R) const {
  CheckSize(R, size(), size(), "GaussianMeasurement: R");
  R.setZero();
  Variances(x, t, R.diagonal());
}

void GaussianMeasurement::Measure(const Eigen::Ref<const Eigen::VectorXd>& x, double t,
                                  Eigen::Ref<Eigen::VectorXd> y, Eigen::Ref<Eigen::MatrixXd> R) {
  CheckSize(y, size(), 1, "GaussianMeasurement: y");
  Covariance(x, t, R);
  for (int c = 0; c < size(); ++c) {
    y(c) = x(settings_.measured[c]) + std::sqrt(R(c, c)) * normal_();
  }
}

}  // namespace epc
