// The `quadrotor` plant (App. A.1): the Odeint quadrotor with the effects its controllers' models
// lack (motor lag, rotor and quadratic drag, input delay, disturbances, parameter changes).
//
// plant: {type: quadrotor, vehicle: thesis_790g | crazyflie, motor_time_constant_s: 0.03,
//         rotor_drag: [0.2, 0.2, 0.05], quadratic_drag: 0.015, input_delay_s: 0,
//         integrator_step_s: 0.001, ground_height_m: 0}   # ground: none unless given
// disturbances: [{type: region_torque, min, max, torque_fraction | torque_nm},
//                {type: fans, layout: ch4_line | ch5_circle}, {type: turbulence, ...},
//                {type: uniform_wind, velocity_mps}, {type: parameter_change, time_s, ...},
//                {type: gust, velocity_mps, time_s, duration_s, ramp_s},
//                {type: motor_failure, time_s, rotor: 0..3, remaining: 0..1}]  # X layout
// metrics: {torque_limit_nm: [x, y, z]}   # default: the vehicle's torque limits
// Torque metrics: input_violation_count and max_violation_torque_nm on the applied torques;
// preclamp_input_violation_count and preclamp_max_violation_torque_nm on the primary loop's
// torques before its controller's clamp; clamp_fraction_torque, the share of steps it acted.
#include <algorithm>
#include <cmath>

#include "epc/runner/metrics.hpp"
#include "epc/sim/disturbances.hpp"
#include "epc/sim/quadrotor_plant.hpp"
#include "epc/traj/flat_outputs.hpp"
#include "model_setup.hpp"
#include "plants.hpp"

namespace epc::plants {
namespace {

Eigen::Vector3d Vec3(const ConfigNode& n, const std::string& key, const Eigen::Vector3d& fallback) {
  return n.Has(key) ? Eigen::Vector3d(n.GetVector(key, 3)) : fallback;
}

QuadrotorParameters VehicleParameters(const ConfigNode& plant) {
  const std::string vehicle = plant.Get<std::string>("vehicle", "thesis_790g");
  if (vehicle == "thesis_790g") return QuadrotorParameters::Thesis790g();
  if (vehicle == "crazyflie") return QuadrotorParameters::Crazyflie();
  plant.Child("vehicle").Fail("expected thesis_790g or crazyflie, got '" + vehicle + "'");
}

std::unique_ptr<QuadrotorPlant> BuildPlant(const ConfigNode& plant, const ConfigNode* disturbances,
                                           const QuadrotorParameters& params, std::uint64_t seed) {
  QuadrotorPlantSettings s = params.mass < 0.1 ? QuadrotorPlantSettings::Crazyflie()
                                               : QuadrotorPlantSettings::Thesis790g();
  s.parameters = params;
  s.motor_time_constant = Ranged(plant, "motor_time_constant_s", s.motor_time_constant, 0.0, 1.0);
  s.rotor_drag = Ranged3(plant, "rotor_drag", s.rotor_drag, 0.0, 100.0);
  s.quadratic_drag = Ranged(plant, "quadratic_drag", s.quadratic_drag, 0.0, 10.0);
  s.input_delay = Ranged(plant, "input_delay_s", s.input_delay, 0.0, 1.0);
  s.integrator.max_step = Ranged(plant, "integrator_step_s", s.integrator.max_step,
                                 kMinIntegratorStep, kMaxIntegratorStep);
  // Opt-in: below it the vehicle has crashed and the run aborts (a take-off from z = 0 would
  // touch it by rounding alone).
  if (plant.Has("ground_height_m")) {
    s.ground_height = Ranged(plant, "ground_height_m", 0.0, -1e4, 1e4);
  }
  s.seed = seed;
  std::vector<std::unique_ptr<Disturbance>> extra;
  for (std::size_t i = 0; disturbances != nullptr && i < disturbances->size(); ++i) {
    const ConfigNode d = disturbances->Element(i);
    const std::string type = d.Get<std::string>("type");
    if (type == "region_torque") {
      RegionTorque::Settings r;
      r.region = Eigen::AlignedBox3d(d.GetVector("min", 3), d.GetVector("max", 3));
      if (d.Has("torque_fraction")) {
        const Eigen::Vector3d f = d.GetVector("torque_fraction", 3);
        r.torque = f.cwiseProduct(params.torque_max);
      } else {
        r.torque = Ranged3(d, "torque_nm", Eigen::Vector3d::Zero(), -100.0, 100.0);
      }
      extra.push_back(std::make_unique<RegionTorque>(r));
    } else if (type == "fans") {
      const std::string layout = d.Get<std::string>("layout");
      if (layout == "ch4_line") {
        extra.push_back(std::make_unique<FanWindField>(FanWindField::Chapter4LineLayout()));
      } else if (layout == "ch5_circle") {
        extra.push_back(std::make_unique<FanWindField>(FanWindField::Chapter5CircleLayout()));
      } else {
        d.Child("layout").Fail("expected ch4_line or ch5_circle, got '" + layout + "'");
      }
    } else if (type == "turbulence") {
      Turbulence::Settings ts;
      ts.sigma = Ranged3(d, "sigma_mps", ts.sigma, 0.0, 20.0);
      ts.intensity = Ranged(d, "intensity", ts.intensity, 0.0, 10.0);
      ts.correlation_time = Ranged(d, "correlation_time_s", ts.correlation_time, 1e-3, 100.0);
      extra.push_back(std::make_unique<Turbulence>(ts));
    } else if (type == "uniform_wind") {
      extra.push_back(std::make_unique<UniformWind>(
          Ranged3(d, "velocity_mps", Eigen::Vector3d::Zero(), -50.0, 50.0)));
    } else if (type == "gust") {
      WindGust::Settings g;
      g.velocity = Ranged3(d, "velocity_mps", Eigen::Vector3d::Zero(), -50.0, 50.0);
      g.t_begin = Ranged(d, "time_s", g.t_begin, 0.0, 1e6);
      g.duration = Ranged(d, "duration_s", g.duration, 1e-3, 1e6);
      g.ramp = Ranged(d, "ramp_s", g.ramp, 0.0, 0.5 * g.duration);
      extra.push_back(std::make_unique<WindGust>(g));
    } else if (type == "motor_failure") {
      QuadrotorMotorFailure f;
      f.time = Ranged(d, "time_s", f.time, 0.0, 1e6);
      const double rotor = Ranged(d, "rotor", 0.0, 0.0, 3.0);
      if (rotor != std::floor(rotor)) d.Child("rotor").Fail("expected a rotor index 0..3");
      f.rotor = static_cast<int>(rotor);
      f.remaining = Ranged(d, "remaining", f.remaining, 0.0, 1.0);
      s.motor_failures.push_back(f);
      std::stable_sort(s.motor_failures.begin(), s.motor_failures.end(),
                       [](const auto& a, const auto& b) { return a.time < b.time; });
    } else if (type == "parameter_change") {
      QuadrotorParameterChange c;
      c.time = d.Get<double>("time_s");
      c.mass_scale = d.Get<double>("mass_scale", 1.0);
      c.inertia_scale = Vec3(d, "inertia_scale", Eigen::Vector3d::Ones());
      c.motor_efficiency = d.Get<double>("motor_efficiency", 1.0);
      s.parameter_changes.push_back(c);
    } else {
      d.Child("type").Fail(
          "expected region_torque, fans, turbulence, uniform_wind, gust, motor_failure or "
          "parameter_change, got '" +
          type + "'");
    }
  }
  auto p = std::make_unique<QuadrotorPlant>(s);
  for (auto& d : extra) p->AddDisturbance(std::move(d));
  return p;
}

/// Roll/pitch severity (Fig. 3.3), torque-limit violations of the applied and of the pre-clamp
/// torques with the share of clamped steps, and the rise times of the primary
/// loop's disturbance estimate after each entry into a torque region (Sect. 4.2.2).
void QuadrotorMetrics(const RunLog& log, const std::string& primary, const Eigen::Vector3d& limit,
                      std::map<std::string, double>* m) {
  double roll = 0.0, pitch = 0.0;
  for (double v : log.Column("roll")) roll = std::max(roll, std::abs(v));
  for (double v : log.Column("pitch")) pitch = std::max(pitch, std::abs(v));
  (*m)["max_abs_roll_rad"] = roll;
  (*m)["max_abs_pitch_rad"] = pitch;
  ViolationStats total;
  const char* tn[3] = {"tau_x", "tau_y", "tau_z"};
  for (int a = 0; a < 3; ++a) {
    const ViolationStats v = Violations(log.Column(tn[a]), -limit(a), limit(a), 1e-9);
    total.count += v.count;
    total.max = std::max(total.max, v.max);
  }
  (*m)["input_violation_count"] = static_cast<double>(total.count);
  (*m)["torque_limit_nm_x"] = limit(0);
  (*m)["torque_limit_nm_y"] = limit(1);
  (*m)["torque_limit_nm_z"] = limit(2);
  (*m)["max_violation_torque_nm"] = total.max;
  // The same limits on the primary (attitude) loop's torques before its controller's clamp: the
  // applied torques cannot leave a box the controller clamps to, its law's command can. And the
  // share of steps where the clamp changed any torque.
  if (log.Has(primary + "_raw_tau_x")) {
    ViolationStats pre;
    std::vector<char> clamped(log.rows(), 0);
    for (int a = 0; a < 3; ++a) {
      const std::vector<double> raw = log.Column(primary + "_raw_" + tn[a]);
      const ViolationStats v = Violations(raw, -limit(a), limit(a), 1e-9);
      pre.count += v.count;
      pre.max = std::max(pre.max, v.max);
      const std::vector<char> c = ClampedSteps(raw, log.Column(tn[a]));
      for (std::size_t i = 0; i < c.size(); ++i) clamped[i] = clamped[i] || c[i];
    }
    (*m)["preclamp_input_violation_count"] = static_cast<double>(pre.count);
    (*m)["preclamp_max_violation_torque_nm"] = pre.max;
    (*m)["clamp_fraction_torque"] = ClampFraction(clamped);
  }

  const std::string est = primary + "_est_tau_x";
  if (!log.Has(est)) return;
  const auto truth = log.Column("dist_tau_x"), estimate = log.Column(est), time = log.Column("t");
  double level = 0.0;
  for (double v : truth) level = std::max(level, std::abs(v));
  bool estimated = false;
  for (double v : estimate) estimated = estimated || v != 0.0;
  if (level <= 0.0 || !estimated) return;
  const std::vector<double> rise = RiseTimes(time, truth, estimate, level);
  (*m)["disturbance_rises_measured"] = static_cast<double>(rise.size());
  if (rise.empty()) return;
  (*m)["disturbance_rise_time_s_first"] = rise.front();
  (*m)["disturbance_rise_time_s_last"] = rise.back();
  const std::size_t h = rise.size() / 2;
  const auto mean = [](auto first, auto last) {
    return ComputeMeanStd(std::vector<double>(first, last)).mean;
  };
  (*m)["disturbance_rise_time_s_first_half_mean"] =
      mean(rise.begin(), rise.begin() + static_cast<long>(std::max<std::size_t>(h, 1)));
  (*m)["disturbance_rise_time_s_second_half_mean"] =
      mean(rise.begin() + static_cast<long>(h), rise.end());
}

PlantSetup MakeQuadrotor(const PlantContext& ctx) {
  const QuadrotorParameters params = VehicleParameters(ctx.plant);
  auto plant = BuildPlant(ctx.plant, ctx.disturbances, params, ctx.seed);
  QuadrotorPlant* raw = plant.get();
  PlantSetup s;
  s.type = "quadrotor";
  s.plant = std::move(plant);
  s.state_names = {"px", "py", "pz", "vx", "vy", "vz", "roll", "pitch", "yaw", "wx", "wy", "wz"};
  s.input_names = {"thrust", "tau_x", "tau_y", "tau_z"};
  s.state_units = {"m",   "m",   "m",   "m/s",   "m/s",   "m/s",
                   "rad", "rad", "rad", "rad/s", "rad/s", "rad/s"};
  s.input_units = {"N", "N m", "N m", "N m"};
  s.input_lower = Eigen::Vector4d(params.thrust_min, -params.torque_max(0), -params.torque_max(1),
                                  -params.torque_max(2));
  s.input_upper = Eigen::Vector4d(params.thrust_max, params.torque_max(0), params.torque_max(1),
                                  params.torque_max(2));
  s.x_nominal = Quadrotor::State::Zero();
  s.u_nominal = Quadrotor::Input(params.HoverThrust(), 0, 0, 0);
  s.default_structure = "cascade";
  s.integrator_step_s = raw->settings().integrator.max_step;
  SetModelParts(Quadrotor(params), &s);
  s.reference = [params](const FlatState& f, Eigen::Ref<Eigen::VectorXd> x,
                         Eigen::Ref<Eigen::VectorXd> u) {
    const QuadrotorReference r = FlatToQuadrotor(f, params);
    x = r.state;
    u = r.input;
  };
  s.initial_state = [](const FlatState& f) {
    Eigen::VectorXd x0 = Quadrotor::State::Zero();
    x0.head<3>() = f.position;
    x0(8) = f.yaw;
    return x0;
  };
  s.prepare = [params](Plant& p) {
    static_cast<QuadrotorPlant&>(p).SetActuatorState(
        Quadrotor::Input(params.HoverThrust(), 0, 0, 0));
  };
  s.tracked = {0, 1, 2};
  s.tracked_rates = {3, 4, 5};
  s.disturbance_names = {"tau_x", "tau_y", "force_x", "force_y", "wind_x", "wind_y"};
  s.disturbance_values = [raw](double* v) {
    const DisturbanceEffect d = raw->CurrentDisturbance();
    v[0] = d.torque(0);
    v[1] = d.torque(1);
    v[2] = d.force(0);
    v[3] = d.force(1);
    v[4] = d.wind_velocity(0);
    v[5] = d.wind_velocity(1);
  };
  const MeasurementSettings mocap = MeasurementSettings::MotionCaptureQuadrotor();
  s.measurements = {{"mocap", mocap},
                    {"mocap_gyro", MeasurementSettings::MotionCaptureWithGyroQuadrotor()},
                    {"ch5_line_noise", MeasurementSettings::Chapter5LineNoise(mocap)},
                    {"ch5_height_noise", MeasurementSettings::Chapter5HeightNoise(mocap)}};
  s.process_noise_std.resize(12);
  s.process_noise_std << Eigen::Vector3d::Constant(1e-4), Eigen::Vector3d::Constant(0.02),
      Eigen::Vector3d::Constant(1e-3), Eigen::Vector3d::Constant(0.05);
  const Eigen::Vector3d torque_limit = Vec3(ctx.metrics, "torque_limit_nm", params.torque_max);
  if ((torque_limit.array() <= 0.0).any()) {
    ctx.metrics.Child("torque_limit_nm").Fail("expected three positive limits");
  }
  s.extra_metrics = [torque_limit](const RunLog& log, const std::string& primary,
                                   std::map<std::string, double>* m) {
    QuadrotorMetrics(log, primary, torque_limit, m);
  };
  const char* tn[3] = {"tau_x", "tau_y", "tau_z"};
  for (int a = 0; a < 3; ++a) s.plot_bounds[tn[a]] = {-torque_limit(a), torque_limit(a)};
  s.parameters = params;
  return s;
}

}  // namespace

void RegisterQuadrotor(PlantRegistry& registry) {
  registry.Register("quadrotor",
                    "App. A.1 quadrotor (790 g or Crazyflie) with motor lag, drag, delay, wind, "
                    "torque regions and parameter changes",
                    MakeQuadrotor);
}

}  // namespace epc::plants
