// The compute-delay model (runner/compute_delay.hpp): a known delay shifts the applied command by
// that many steps, an arrival inside a step is timed exactly, a zero delay changes nothing, and
// bad `compute_delay` blocks fail naming the key.
#include "epc/runner/compute_delay.hpp"

#include <gtest/gtest.h>

#include "epc/controllers/registry.hpp"
#include "epc/runner/scenario_runner.hpp"
#include "runner/testing_scenarios.hpp"

namespace epc {
namespace {

/// Commands u = 1e-3 t: each command says when it was computed.
class TimeEchoController final : public Controller {
 public:
  explicit TimeEchoController(const ControlLoopSpec& spec)
      : Controller("test_time_echo", static_cast<int>(spec.x_nominal.size()),
                   static_cast<int>(spec.u_nominal.size()), 1, spec.u_nominal) {}

 private:
  void DoCompute(const ControllerInput& in, ControllerOutput* out) override {
    out->u.setConstant(1e-3 * in.time);
  }
};

void RegisterTimeEcho() {
  ControllerRegistry::Instance().Register("test_time_echo", "u = 1e-3 t",
                                          [](const ControlLoopSpec& spec, const ConfigNode&) {
                                            return std::make_unique<TimeEchoController>(spec);
                                          });
}

constexpr double kStep = 0.005;  // 200 Hz

const char* kPendulumTrajectory =
    "trajectory: {type: random, duration_s: 4, max_speed_mps: 1.0, max_acceleration_mps2: 2.0, "
    "box_min: [-0.5, 0, 0], box_max: [0.5, 0, 0]}\n";

/// Runs the scenario text `yaml` (written under `name`) and returns its log.
RunLog RunText(const std::string& name, const std::string& yaml,
               std::vector<std::string> overrides = {}) {
  const std::string path = testing::WriteScenario(name, yaml);
  RunOptions o;
  o.progress = false;
  o.out_dir = std::string(EPC_BINARY_DIR) + "/runner_tests/out_" + name;
  o.overrides = std::move(overrides);
  RunLog log;
  o.log_out = &log;
  RunScenario(path, o);
  return log;
}

RunLog RunYaml(const std::string& name, const std::string& control,
               std::vector<std::string> overrides = {}) {
  return RunText(name,
                 std::string("seed: 3\nduration_s: 0.5\nplant: {type: pendulum}\n") +
                     kPendulumTrajectory + control,
                 std::move(overrides));
}

/// The quadrotor cascade of LQR loops, `outer` and `inner` inserted after each loop's rate.
std::string CascadeYaml(const std::string& duration_s, const std::string& outer,
                        const std::string& inner) {
  return "seed: 2\nduration_s: " + duration_s +
         "\nplant: {type: quadrotor}\n"
         "trajectory: {type: ellipse, axis1: [0.3, 0, 0], axis2: [0, 0.3, 0], speed_mps: 0.5, "
         "laps: 2}\n"
         "control:\n"
         "  outer: {controller: lqr, rate_hz: 100" +
         outer +
         ", settings: {horizon: 20, Q: [30, 30, 30, 4, 4, 4], R: [0.5, 0.5, 0.5]}}\n"
         "  inner: {controller: lqr, rate_hz: 200" +
         inner + ", settings: {horizon: 15, Q: [400, 400, 100, 4, 4, 1], R: [10, 10, 100]}}\n";
}

std::string EchoLoop(const std::string& delay) {
  return "control: {loop: {controller: test_time_echo, rate_hz: 200" +
         (delay.empty() ? std::string() : ", compute_delay: " + delay) + "}}\n";
}

TEST(ComputeDelay, AOneStepDelayShiftsTheCommandByOneStep) {
  RegisterTimeEcho();
  const RunLog log =
      RunYaml("delay_one_step", EchoLoop("{model: thesis_tables, times_ms: {ok: 5}}"));
  const auto u = log.Column("tau");
  const auto delay = log.Column("loop_delay_ms");
  ASSERT_GT(u.size(), 50u);
  EXPECT_EQ(u[0], 0.0);  // the pendulum's nominal input until the first command arrives
  for (std::size_t k = 1; k < u.size(); ++k) {
    SCOPED_TRACE(k);
    EXPECT_DOUBLE_EQ(u[k], 1e-3 * static_cast<double>(k - 1) * kStep);
    EXPECT_DOUBLE_EQ(delay[k], 5.0);  // one computation per step, each 5 ms
  }
}

TEST(ComputeDelay, AThreeStepDelayHoldsEachCommandFromThreeStepsAfterItsComputation) {
  RegisterTimeEcho();
  const RunLog log =
      RunYaml("delay_three_steps", EchoLoop("{model: thesis_tables, times_ms: {ok: 15}}"));
  const auto u = log.Column("tau");
  const auto ran = log.Column("loop_delay_ms");
  ASSERT_GT(u.size(), 50u);
  // The loop computes at 0, 3, 6, ...: while a computation runs it starts no other.
  for (std::size_t k = 0; k < u.size(); ++k) {
    SCOPED_TRACE(k);
    EXPECT_EQ(ran[k], k % 3 == 0 ? 15.0 : 0.0);
    const double expected = k < 3 ? 0.0 : 1e-3 * static_cast<double>(k / 3 * 3 - 3) * kStep;
    EXPECT_DOUBLE_EQ(u[k], expected);
  }
}

TEST(ComputeDelay, ADelayInsideAStepSplitsThePlantStepAtTheArrival) {
  // Direct check of the schedule: 2 ms of a 5 ms step.
  ComputeDelaySettings s;
  s.ok_ms = 2.0;
  ComputeDelay d(s, kStep, kStep);
  d.Reset(Eigen::VectorXd::Zero(1));
  ControllerOutput out;
  out.status = ControllerStatus::kOk;
  ASSERT_TRUE(d.Advance(0, true));
  d.Submit(0, out, Eigen::VectorXd::Ones(1));
  double after = -1.0;
  ASSERT_TRUE(d.ArrivesWithin(0, &after));
  EXPECT_NEAR(after, 0.002, 1e-15);
  EXPECT_EQ(d.held()(0), 0.0);
  EXPECT_EQ(d.pending()(0), 1.0);
  EXPECT_TRUE(d.Advance(1, true));
  EXPECT_EQ(d.held()(0), 1.0);

  // In a run: the plant sees the old command for 2 ms and the new one for 3 ms, so the state
  // differs from both the undelayed run and the one-step delay.
  RegisterTimeEcho();
  const auto theta = [](const RunLog& l) { return l.Column(l.columns()[2]); };
  const RunLog none = RunYaml("delay_none", EchoLoop(""));
  const RunLog part = RunYaml("delay_part", EchoLoop("{model: thesis_tables, times_ms: {ok: 2}}"));
  const RunLog full = RunYaml("delay_full", EchoLoop("{model: thesis_tables, times_ms: {ok: 5}}"));
  const std::size_t k = 60;
  EXPECT_NE(theta(part)[k], theta(none)[k]);
  EXPECT_NE(theta(part)[k], theta(full)[k]);
  // The logged input is the one at the step's start: the previous command, as in `full`.
  EXPECT_EQ(part.Column("tau")[k], full.Column("tau")[k]);
}

TEST(ComputeDelay, TheDelayFollowsTheStepsPathAndTheCandidatesEvaluated) {
  ComputeDelaySettings s;
  s.ok_ms = 1.0;
  s.intermediate_ms = 2.0;
  s.fallback_ms = 3.0;
  s.per_candidate_ms = 0.5;
  ControllerOutput out;
  out.status = ControllerStatus::kIntermediate;
  out.candidates = 4;
  EXPECT_DOUBLE_EQ(ModelledComputeTime(s, out), 4e-3);
  out.status = ControllerStatus::kFallback;
  out.candidates = 0;
  EXPECT_DOUBLE_EQ(ModelledComputeTime(s, out), 3e-3);
  s.model = ComputeDelayModel::kHostScaled;
  s.factor = 100.0;
  out.compute_time_us = 7.0;
  EXPECT_DOUBLE_EQ(ModelledComputeTime(s, out), 7e-4);
}

/// Every column but the wall-clock ones (`*_us`) and the delay's own.
void ExpectSameSimulation(const RunLog& a, const RunLog& b) {
  ASSERT_EQ(a.rows(), b.rows());
  for (const std::string& c : a.columns()) {
    if (c.size() > 3 && c.compare(c.size() - 3, 3, "_us") == 0) continue;
    ASSERT_TRUE(b.Has(c)) << c;
    const auto x = a.Column(c), y = b.Column(c);
    for (std::size_t i = 0; i < x.size(); ++i) {
      ASSERT_EQ(x[i], y[i]) << c << " row " << i;  // bit for bit
    }
  }
}

TEST(ComputeDelay, OffOrZeroChangesNothing) {
  // A real controller on each structure: without the key, and with a delay of 0 ms on every
  // path, the runs are the same bit for bit.
  const std::string pendulum =
      "control: {loop: {controller: linear_mpc, rate_hz: 100, settings: {horizon: 10, Q: [10, "
      "1], R: [1], input_bounds: {lower: [-2], upper: [2]}}%s}}\n";
  const std::string zero = ", compute_delay: {model: thesis_tables, times_ms: {ok: 0}}";
  const auto with = [](std::string s, const std::string& insert) {
    return s.replace(s.find("%s"), 2, insert);
  };
  const RunLog off = RunYaml("delay_off_single", with(pendulum, ""));
  const RunLog zero_run = RunYaml("delay_zero_single", with(pendulum, zero));
  EXPECT_FALSE(off.Has("loop_delay_ms"));
  EXPECT_TRUE(zero_run.Has("loop_delay_ms"));
  ExpectSameSimulation(off, zero_run);

  const auto quad = [](const std::string& insert) {
    return RunText("delay_cascade" + std::string(insert.empty() ? "_off" : "_zero"),
                   CascadeYaml("2", insert, insert));
  };
  ExpectSameSimulation(quad(""), quad(zero));
}

TEST(ComputeDelay, AnOuterLoopsDelayReachesTheInnerLoopAtItsNextTick) {
  // 3 ms on the 100 Hz outer loop of a cascade: its setpoint is read by the 200 Hz inner loop
  // one tick (5 ms) after it was computed.
  const auto run = [](const std::string& insert) {
    return RunText("delay_outer" + std::string(insert.empty() ? "_off" : "_on"),
                   CascadeYaml("1", insert, ""));
  };
  const RunLog on = run(", compute_delay: {model: thesis_tables, times_ms: {ok: 3}}");
  const auto roll = on.Column("roll_setpoint");
  const auto raw = on.Column("outer_delay_ms");
  ASSERT_GT(roll.size(), 100u);
  for (std::size_t k = 0; k + 1 < roll.size(); k += 2) {
    SCOPED_TRACE(k);
    EXPECT_EQ(raw[k], 3.0);
    EXPECT_EQ(raw[k + 1], 0.0);
    // Computed at even k, held at k (the previous setpoint), in force from k + 1.
    if (k >= 2) {
      EXPECT_EQ(roll[k], roll[k - 1]);
    }
  }
  // Row 0 holds the initial (level) setpoint; the one computed at row 0, the same as the
  // undelayed run's, is in force from row 1.
  const RunLog off = run("");
  for (const char* c : {"roll_setpoint", "pitch_setpoint"}) {
    SCOPED_TRACE(c);
    EXPECT_EQ(on.Column(c)[0], 0.0);
    EXPECT_EQ(on.Column(c)[1], off.Column(c)[0]);
  }
  EXPECT_GT(std::abs(off.Column("roll_setpoint")[0]) + std::abs(off.Column("pitch_setpoint")[0]),
            0.0);
}

std::string ErrorOf(const std::string& name, const std::string& delay) {
  RegisterTimeEcho();
  try {
    RunYaml(name, EchoLoop(delay));
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}

TEST(ComputeDelay, BadBlocksFailNamingTheKey) {
  struct Case {
    std::string block, key, says;
  };
  const std::vector<Case> cases = {
      {"{model: fastest}", "control.loop.compute_delay.model", "thesis_tables"},
      {"{model: thesis_tables}", "control.loop.compute_delay", "times_ms"},
      {"{model: thesis_tables, times_ms: {ok: -1}}", "control.loop.compute_delay.times_ms.ok",
       ">= 0"},
      {"{model: thesis_tables, times_ms: {okay: 1}}", "control.loop.compute_delay.times_ms.okay",
       ""},
      {"{model: thesis_tables, times_ms: {ok: 1}, platform: odroid_xu4}",
       "control.loop.compute_delay.platform", "times_ms"},
      {"{model: host_scaled, platform: cray_1}", "control.loop.compute_delay.platform",
       "odroid_xu4"},
      {"{model: host_scaled, platform: odroid_xu4, factor: 3}", "control.loop.compute_delay",
       "exactly one"},
      {"{model: host_scaled, factor: 0}", "control.loop.compute_delay.factor", "positive"},
      {"{model: host_scaled, factor: 2, times_ms: {ok: 1}}", "control.loop.compute_delay.times_ms",
       "no times_ms"},
      {"5", "control.loop.compute_delay", "mapping"},
  };
  int i = 0;
  for (const Case& c : cases) {
    SCOPED_TRACE(c.block);
    const std::string what = ErrorOf("delay_bad_" + std::to_string(i++), c.block);
    EXPECT_NE(what.find(c.key), std::string::npos) << what;
    EXPECT_NE(what.find(c.says), std::string::npos) << what;
  }
}

TEST(ComputeDelay, HostScaledSaysItIsNotDeterministic) {
  RegisterTimeEcho();
  const std::string path = testing::WriteScenario(
      "delay_host", std::string("seed: 3\nduration_s: 0.2\nplant: {type: pendulum}\n") +
                        kPendulumTrajectory +
                        EchoLoop("{model: host_scaled, platform: odroid_xu4}"));
  RunOptions o;
  o.progress = false;
  o.out_dir = std::string(EPC_BINARY_DIR) + "/runner_tests/out_delay_host";
  const RunReport r = RunScenario(path, o);
  EXPECT_EQ(r.metrics.at("loop_compute_delay_deterministic"), 0.0);
  EXPECT_GT(r.metrics.at("loop_compute_delay_mean_ms"), 0.0);
}

}  // namespace
}  // namespace epc
