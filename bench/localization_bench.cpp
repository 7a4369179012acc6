// Per-call time of the ground robot's laser localization (localization/): against the 25 ms of a
// 40 Hz scan and the 5 ms of a 200 Hz control step (the estimator's Correct runs inside it).
//  - Scan: one simulated 1081-beam, 270 deg scan of the room_corridor map (30 m range);
//  - MapIcp: scan-to-map point-to-line ICP from a pose 3 cm / 0.6 deg off;
//  - ScanToScanIcp: the previous scan made the reference (line fits, k-d tree) and the new scan
//    registered against it, as every scan does;
//  - UkfUpdate: one 6-channel update of the 8-state UKF;
//  - EstimatorScan: the estimator's whole Correct at a scan (the four above).
// Arg 0: poses in the room (well conditioned); arg 1: poses in the corridor (degenerate).
// Each iteration is timed on its own; counters median_us, p99_us and max_us are over those times.

#include <benchmark/benchmark.h>

#include <Eigen/Core>
#include <chrono>
#include <cmath>
#include <vector>

#include "epc/core/statistics.hpp"
#include "epc/localization/laser_localization.hpp"

namespace epc {
namespace {

using Clock = std::chrono::steady_clock;
constexpr int kPoses = 64;

void Report(benchmark::State& state, const std::vector<double>& times_us) {
  const SampleSummary s = Summarize(times_us);
  state.counters["median_us"] = s.median;
  state.counters["p99_us"] = s.p99;
  state.counters["max_us"] = s.max;
}

double Since(Clock::time_point t0) {
  return std::chrono::duration<double, std::micro>(Clock::now() - t0).count();
}

// Poses 1.5 cm apart (a scan period at 0.6 m/s) in the room or along the corridor.
std::vector<Eigen::Vector3d> Poses(bool corridor) {
  std::vector<Eigen::Vector3d> poses;
  for (int k = 0; k < kPoses; ++k) {
    const double s = 0.015 * k;
    poses.push_back(corridor ? Eigen::Vector3d(14.0 + s, 0.1 * std::sin(s), 0.05 * std::cos(s))
                             : Eigen::Vector3d(2.0 + s, -1.0 + 0.5 * s, 0.4 + 0.3 * s));
  }
  return poses;
}

std::vector<LaserScan> Scans(const WallMap& map, const std::vector<Eigen::Vector3d>& poses) {
  LaserScanner scanner;
  std::vector<LaserScan> scans;
  for (const auto& p : poses) {
    scans.push_back(scanner.MakeScan());
    scanner.Scan(map, p, &scans.back());
  }
  return scans;
}

void BM_LocalizationScan(benchmark::State& state) {
  const WallMap map = ShippedWallMap("room_corridor");
  const auto poses = Poses(state.range(0) == 1);
  LaserScanner scanner;
  LaserScan scan = scanner.MakeScan();
  std::vector<double> times;
  times.reserve(1 << 16);
  std::size_t i = 0;
  for (auto _ : state) {
    const auto t0 = Clock::now();
    scanner.Scan(map, poses[i], &scan);
    times.push_back(Since(t0));
    benchmark::DoNotOptimize(scan.range.data());
    i = (i + 1) % poses.size();
  }
  Report(state, times);
}
BENCHMARK(BM_LocalizationScan)->Arg(0)->Arg(1)->Unit(benchmark::kMicrosecond);

void BM_LocalizationMapIcp(benchmark::State& state) {
  const WallMap map = ShippedWallMap("room_corridor");
  const auto poses = Poses(state.range(0) == 1);
  const auto scans = Scans(map, poses);
  PointToLineIcp icp;
  icp.SetReference(map);
  std::vector<double> times;
  times.reserve(1 << 16);
  std::size_t i = 0;
  for (auto _ : state) {
    const auto t0 = Clock::now();
    const IcpResult r = icp.Align(scans[i], poses[i] + Eigen::Vector3d(0.03, -0.02, 0.01));
    times.push_back(Since(t0));
    benchmark::DoNotOptimize(r.pose.data());
    i = (i + 1) % poses.size();
  }
  Report(state, times);
}
BENCHMARK(BM_LocalizationMapIcp)->Arg(0)->Arg(1)->Unit(benchmark::kMicrosecond);

void BM_LocalizationScanToScanIcp(benchmark::State& state) {
  const WallMap map = ShippedWallMap("room_corridor");
  const auto poses = Poses(state.range(0) == 1);
  const auto scans = Scans(map, poses);
  IcpSettings settings;
  settings.max_correspondence_distance_m = 0.1;  // the estimator's odometry gate
  PointToLineIcp icp(settings);
  std::vector<double> times;
  times.reserve(1 << 16);
  std::size_t i = 0;
  for (auto _ : state) {
    const std::size_t j = (i + 1) % poses.size();
    const auto t0 = Clock::now();
    icp.SetReference(scans[i]);
    const IcpResult r = icp.Align(scans[j], Eigen::Vector3d::Zero());
    times.push_back(Since(t0));
    benchmark::DoNotOptimize(r.pose.data());
    i = j;
  }
  Report(state, times);
}
BENCHMARK(BM_LocalizationScanToScanIcp)->Arg(0)->Arg(1)->Unit(benchmark::kMicrosecond);

void BM_LocalizationUkfUpdate(benchmark::State& state) {
  Eigen::MatrixXd C = Eigen::MatrixXd::Zero(6, 8);
  const int channel_state[6] = {0, 2, 4, 1, 3, 5};
  for (int c = 0; c < 6; ++c) C(c, channel_state[c]) = 1.0;
  const Eigen::Matrix<double, 8, 8> Q = Eigen::Matrix<double, 8, 8>::Identity() * 1e-8;
  UnscentedKalmanFilter<SkidSteer> ukf(SkidSteer{}, C, Q);
  Eigen::VectorXd y = Eigen::VectorXd::Zero(6);
  Eigen::MatrixXd V = Eigen::MatrixXd::Identity(6, 6) * 1e-6;
  V(0, 0) = 100.0;  // a corridor: x unobserved
  std::vector<double> times;
  times.reserve(1 << 16);
  for (auto _ : state) {
    ukf.Reset(SkidSteer::State::Constant(0.01), Eigen::Matrix<double, 8, 8>::Identity() * 1e-4);
    const auto t0 = Clock::now();
    const UkfStatus s = ukf.Update(y, V);
    times.push_back(Since(t0));
    benchmark::DoNotOptimize(s);
  }
  Report(state, times);
}
BENCHMARK(BM_LocalizationUkfUpdate)->Unit(benchmark::kMicrosecond);

void BM_LocalizationEstimatorScan(benchmark::State& state) {
  const SkidSteer model;
  const auto poses = Poses(state.range(0) == 1);
  Eigen::VectorXd q(8);
  q << 1e-4, 1e-3, 1e-4, 1e-3, 1e-4, 1e-3, 1e-2, 1e-2;
  LaserLocalizationEstimator est(model, ShippedWallMap("room_corridor"), {}, q, 1);
  const auto state_at = [&](std::size_t i) {
    return Eigen::VectorXd(model.ConsistentState(poses[i](0), poses[i](1), poses[i](2), 0.6, 0.0));
  };
  est.Reset(state_at(0), Eigen::MatrixXd::Identity(8, 8) * 1e-6);
  std::vector<double> times;
  times.reserve(1 << 16);
  std::size_t i = 0;
  double t = 0.0;
  for (auto _ : state) {
    const Eigen::VectorXd x = state_at(i);
    if (i == 0) est.Reset(x, Eigen::MatrixXd::Identity(8, 8) * 1e-6);  // wrap around the poses
    const auto t0 = Clock::now();
    est.Correct(x, t);
    times.push_back(Since(t0));
    est.Predict(Eigen::Vector2d(0.6, 0.0), 0.025);
    t += 0.025;
    i = (i + 1) % poses.size();
  }
  Report(state, times);
}
BENCHMARK(BM_LocalizationEstimatorScan)->Arg(0)->Arg(1)->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace epc
