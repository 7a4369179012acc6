// The `skid_steer` ground robot (App. A.2, Ch. 5.2.1): eq. (A.2) with low-level velocity loops.
// Its unmodelled effects: wheel slip (traction factors below 1 on the plant, 1 in the model) and
// velocity loops slower than the model's (`true_velocity_gain_scale` < 1: actuator lag).
//
// plant: {type: skid_steer,
//         true_traction_linear: 0.9, true_traction_angular: 0.85, true_velocity_gain_scale: 0.8,
//         max_speed_mps: 1.0, max_turn_rate_radps: 2.0,            # actuator box of the commands
//         localization: {sparse_regions: [[x0, y0, x1, y1], ...], sigma: 0.03, growth: 0.1,
//                        map: room_corridor,       # or walls [[x0, y0, x1, y1], ...] in metres
//                        beams: 1081, field_of_view_deg: 270, max_range_m: 30,
//                        range_noise_std_m: 0.01, scan_rate_hz: 40},
//         integrator_step_s: 0.001}
// sensors (estimator.measurement):
//   laser          pose with the zones' extra noise, plus odometry rates (Gaussian; the default)
//   laser_pose     pose only (Gaussian): the rate states are then unobservable
//   laser_uniform  laser without the zones
//   laser_icp      the localization mechanism of App. A.3.2 (localization/laser_localization.hpp):
//                  a simulated 270 deg laser scan of `map` from the true pose at scan_rate_hz,
//                  scan-to-map and scan-to-scan point-to-line ICP, fused in the UKF with ICP's own
//                  covariance (which grows along a featureless corridor). Needs estimator type
//                  ukf. `sparse_regions`, `sigma` and `growth` are the Gaussian sensors' only;
//                  `map` and the scanner keys are laser_icp's only (default map: room_corridor,
//                  localization/wall_map.hpp).
// disturbances: [{type: input_offset, value: [v, omega]}]
#include <cmath>
#include <limits>
#include <memory>
#include <numbers>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "epc/localization/laser_localization.hpp"
#include "epc/sim/model_plant.hpp"
#include "epc/traj/flat_outputs.hpp"
#include "model_setup.hpp"
#include "plants.hpp"

namespace epc::plants {
namespace {

double Positive(const ConfigNode& c, const std::string& key, double fallback) {
  const double v = c.Get<double>(key, fallback);
  if (!(v > 0.0) || !std::isfinite(v)) c.Child(key).Fail("expected a positive finite number");
  return v;
}

/// The feature-sparse parts of the map where laser registration degrades (Sect. 5.2.1, Fig. 5.3).
MeasurementSettings Localization(const ConfigNode& plant) {
  std::vector<Eigen::AlignedBox2d> sparse = {
      Eigen::AlignedBox2d(Eigen::Vector2d(2.5, -1.0), Eigen::Vector2d(4.5, 5.0))};
  double sigma = 0.03, growth = 0.1;
  if (plant.Has("localization")) {
    const ConfigNode l = plant.Child("localization");
    if (l.Has("sparse_regions")) {
      sparse.clear();
      const ConfigNode r = l.Child("sparse_regions");
      for (std::size_t i = 0; i < r.size(); ++i) {
        const Eigen::VectorXd b = r.Element(i).AsVector(4);
        if (!(b(2) > b(0) && b(3) > b(1))) {
          r.Element(i).Fail("expected [x_min, y_min, x_max, y_max] with min < max");
        }
        sparse.emplace_back(Eigen::Vector2d(b(0), b(1)), Eigen::Vector2d(b(2), b(3)));
      }
    }
    sigma = l.Get<double>("sigma", sigma);
    growth = l.Get<double>("growth", growth);
    if (!(sigma >= 0.0) || !(growth >= 0.0)) l.Fail("sigma and growth must be >= 0");
  }
  return MeasurementSettings::LaserLocalization(sparse, sigma, growth);
}

/// The walls of `localization.map`: a shipped name or a list of [x0, y0, x1, y1].
WallMap LocalizationMap(const ConfigNode& l) {
  if (!l.Has("map")) return ShippedWallMap("room_corridor");
  const ConfigNode m = l.Child("map");
  try {
    if (m.IsScalar()) return ShippedWallMap(m.As<std::string>());
    if (!m.IsSequence() || m.size() == 0) {
      m.Fail("expected a shipped map name or a list of walls [[x0, y0, x1, y1], ...]");
    }
    if (m.size() > WallMap::kMaxSegments) {
      m.Fail("at most " + std::to_string(WallMap::kMaxSegments) + " walls");
    }
    std::vector<WallSegment> walls;
    walls.reserve(m.size());
    for (std::size_t i = 0; i < m.size(); ++i) {
      const Eigen::VectorXd w = m.Element(i).AsVector(4);
      if (!w.allFinite() || Eigen::Vector2d(w(2) - w(0), w(3) - w(1)).norm() < 1e-3) {
        m.Element(i).Fail("expected a wall [x0, y0, x1, y1], finite, at least 1 mm long");
      }
      walls.push_back({Eigen::Vector2d(w(0), w(1)), Eigen::Vector2d(w(2), w(3))});
    }
    return WallMap(std::move(walls));
  } catch (const ConfigError&) {
    throw;
  } catch (const std::invalid_argument& e) {
    m.Fail(e.what());
  }
}

/// The laser_icp sensor's scanner and registration settings (`localization:` keys).
LaserLocalizationSettings IcpLocalization(const ConfigNode& plant) {
  LaserLocalizationSettings s;
  if (plant.Has("localization")) {
    const ConfigNode l = plant.Child("localization");
    LaserScannerSettings& sc = s.scanner;
    const double beams = Ranged(l, "beams", sc.beams, 2, 100'000);
    if (beams != std::floor(beams)) l.Child("beams").Fail("expected a whole number of beams");
    sc.beams = static_cast<int>(beams);
    sc.field_of_view_deg = Ranged(l, "field_of_view_deg", sc.field_of_view_deg, 1.0, 360.0);
    sc.max_range_m = Ranged(l, "max_range_m", sc.max_range_m, 0.1, 1000.0);
    sc.range_noise_std_m = Ranged(l, "range_noise_std_m", sc.range_noise_std_m, 0.0, 1.0);
    sc.scan_rate_hz = Ranged(l, "scan_rate_hz", sc.scan_rate_hz, 0.1, 1000.0);
  }
  s.UseScannerNoise();
  s.Validate();
  return s;
}

/// The placeholder of laser_icp in PlantSetup::measurements: its channels are those of the
/// estimator's update, its sigma the failed-registration values the estimator starts from. The
/// runner hands back the chosen sensor's settings only (not its name), so make_estimator
/// recognizes this one by its contents.
MeasurementSettings IcpPlaceholder(const LaserLocalizationSettings& l) {
  MeasurementSettings m;
  m.state_size = SkidSteer::kStateSize;
  m.measured = {0, 2, 4, 1, 3, 5};
  m.sigma.resize(6);
  m.sigma << l.failed_pose_std, l.failed_rate_std;
  m.position_indices = Eigen::Vector3i(0, 2, -1);
  return m;
}

bool IsPlaceholder(const MeasurementSettings& m, const MeasurementSettings& placeholder) {
  return m.zones.empty() && m.measured == placeholder.measured &&
         m.sigma.size() == placeholder.sigma.size() && m.sigma == placeholder.sigma &&
         m.position_indices == placeholder.position_indices;
}

PlantSetup MakeSkidSteer(const PlantContext& ctx) {
  const ConfigNode& c = ctx.plant;
  const SkidSteerParameters nominal;
  SkidSteerParameters truth = nominal;
  truth.traction_linear = c.Get<double>("true_traction_linear", 0.9);
  truth.traction_angular = c.Get<double>("true_traction_angular", 0.85);
  const double gain_scale = Positive(c, "true_velocity_gain_scale", 0.8);
  truth.K_f *= gain_scale;
  truth.K_tau *= gain_scale;
  truth.Validate();
  const double v_max = Positive(c, "max_speed_mps", 1.0);
  const double w_max = Positive(c, "max_turn_rate_radps", 2.0);
  ModelPlantSettings ps;
  ps.integrator.max_step = Ranged(c, "integrator_step_s", ps.integrator.max_step,
                                  kMinIntegratorStep, kMaxIntegratorStep);
  ps.input_lower = Eigen::Vector2d(-v_max, -w_max);
  ps.input_upper = Eigen::Vector2d(v_max, w_max);
  const Eigen::VectorXd offset = ModelPlantInputOffset(ctx.disturbances, 2);
  ps.input_offset = offset;
  const MeasurementSettings laser = Localization(c);

  PlantSetup s;
  s.type = "skid_steer";
  s.integrator_step_s = ps.integrator.max_step;
  s.plant = std::make_unique<SkidSteerPlant>(SkidSteer(truth), ps);
  s.state_names = {"x", "x_dot", "y", "y_dot", "theta", "theta_dot", "w_left", "w_right"};
  s.input_names = {"v_des", "omega_des"};
  s.state_units = {"m", "m/s", "m", "m/s", "rad", "rad/s", "rad/s", "rad/s"};
  s.input_units = {"m/s", "rad/s"};
  s.input_lower = ps.input_lower;
  s.input_upper = ps.input_upper;
  s.x_nominal = SkidSteer::State::Zero();
  s.u_nominal = Eigen::Vector2d::Zero();  // standing still: also the safe command
  SetModelParts(SkidSteer(nominal), &s);
  // The heading of the flat map is an atan2 in (-pi, pi]; the robot's heading state is continuous.
  // References are asked for at nearby times (a window, then the current step), so unwrapping
  // each against the last one returned keeps the reference heading continuous too.
  auto last_heading = std::make_shared<double>(std::numeric_limits<double>::quiet_NaN());
  s.reference = [nominal, last_heading](const FlatState& f, Eigen::Ref<Eigen::VectorXd> x,
                                        Eigen::Ref<Eigen::VectorXd> u) {
    const SkidSteerReference r = FlatToSkidSteer(f, nominal);
    x = r.state;
    u = r.input;
    double& last = *last_heading;
    if (std::isfinite(last) && std::hypot(f.velocity.x(), f.velocity.y()) < 1e-3) {
      // Nearly at rest the heading of the path is ill-defined (it follows the tiny
      // acceleration): keep the last one.
      x(SkidSteerIndex::kTheta) = last;
    } else if (std::isfinite(last)) {
      x(SkidSteerIndex::kTheta) =
          last + std::remainder(x(SkidSteerIndex::kTheta) - last, 2.0 * std::numbers::pi);
    }
    last = x(SkidSteerIndex::kTheta);
  };
  s.initial_state = [nominal](const FlatState& f) {
    return Eigen::VectorXd(FlatToSkidSteer(f, nominal).state);
  };
  s.tracked = {SkidSteerIndex::kX, SkidSteerIndex::kY};
  s.tracked_rates = {SkidSteerIndex::kXDot, SkidSteerIndex::kYDot};
  s.disturbance_names = {"v_des", "omega_des"};
  s.disturbance_values = [offset](double* v) {
    v[0] = offset(0);
    v[1] = offset(1);
  };
  // Laser odometry also gives the rates (App. A.3.2: ICP odometry fused with localization).
  // Without them the model's redundant rate states (x-dot, y-dot, theta-dot, eq. (A.2)) are
  // unobservable: nothing measured depends on them, and their estimates drift away from the
  // wheel speeds (measured here: x-dot estimate 0.5 m/s on a robot at rest after 10 s).
  MeasurementSettings odometry = laser;
  odometry.measured = {0, 2, 4, 1, 3, 5};
  odometry.sigma.resize(6);
  odometry.sigma << laser.sigma, 0.02, 0.02, 0.01;
  for (NoiseZone& z : odometry.zones)
    z.channels = {0, 1, 2};  // localization degrades, not odometry
  MeasurementSettings uniform = odometry;
  uniform.zones.clear();
  const LaserLocalizationSettings icp = IcpLocalization(c);
  const MeasurementSettings icp_placeholder = IcpPlaceholder(icp);
  s.measurements = {{"laser", odometry},
                    {"laser_pose", laser},
                    {"laser_uniform", uniform},
                    {"laser_icp", icp_placeholder}};
  s.process_noise_std.resize(8);
  s.process_noise_std << 1e-4, 1e-3, 1e-4, 1e-3, 1e-4, 1e-3, 1e-2, 1e-2;
  // laser_icp: the localization estimator on the nominal model; the other sensors: the
  // Gaussian filters SetModelParts made.
  auto map = std::make_shared<const WallMap>(c.Has("localization")
                                                 ? LocalizationMap(c.Child("localization"))
                                                 : ShippedWallMap("room_corridor"));
  s.make_estimator =
      [model = SkidSteer(nominal), map, icp, icp_placeholder,
       gaussian = s.make_estimator](const EstimatorSpec& spec) -> std::unique_ptr<StateEstimator> {
    if (!IsPlaceholder(spec.measurement, icp_placeholder)) return gaussian(spec);
    if (spec.type != "ukf") {
      throw std::invalid_argument(
          "estimator: measurement 'laser_icp' runs on the UKF; set "
          "estimator.type to 'ukf' (got '" +
          spec.type + "')");
    }
    return std::make_unique<LaserLocalizationEstimator>(model, *map, icp, spec.process_noise_std,
                                                        spec.seed, spec.input_noise_std);
  };
  return s;
}

}  // namespace

void RegisterSkidSteer(PlantRegistry& registry) {
  registry.Register("skid_steer",
                    "App. A.2 skid-steer robot (8 states; v, omega commands) with wheel slip and "
                    "slower velocity loops than its model",
                    MakeSkidSteer);
}

}  // namespace epc::plants
