// A Robust EPC run (Ch. 5): the tube widens where the estimator's covariance does, the
// calibration counts the law's steps on a tightened bound against the truth one period later,
// and the set-propagation tube outgrows the belief tube at the start and empties where the
// belief tube does not (Fig. 5.12).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>

#include "epc/runner/scenario_runner.hpp"
#include "runner/testing_scenarios.hpp"

namespace epc {
namespace {

RunReport RunBackAndForth(const std::string& variant, std::vector<std::string> overrides,
                          RunLog* log) {
  RunOptions o;
  o.progress = false;
  o.variant = variant;
  o.overrides = std::move(overrides);
  // One folder per test and variant: ctest runs the tests in parallel processes.
  o.out_dir = std::string(EPC_BINARY_DIR) + "/robust_run/" +
              ::testing::UnitTest::GetInstance()->current_test_info()->name() + "_" +
              (variant.empty() ? "file" : variant);
  o.log_out = log;
  return RunScenario(std::string(EPC_SOURCE_DIR) + "/scenarios/ch5_back_and_forth_noise.yaml", o);
}

TEST(RobustRun, TheTubeFollowsTheNoiseAndTheCalibrationCountsAgainstTheTruth) {
  RunLog log;
  // 6 s: the first leg, through the noise zone |y| < 0.5 m, and into the second.
  const RunReport r = RunBackAndForth("", {"duration_s=6"}, &log);
  const auto& m = r.metrics;
  ASSERT_EQ(m.at("aborted"), 0.0);
  for (const char* key :
       {"tube_max_delta_x4", "tube_mean_delta_x4", "tube_chi_square", "calibration_active_steps",
        "calibration_violations", "calibration_violation_rate", "tube_peak_set_first_empty_step",
        "tube_peak_belief_first_empty_step", "tube_peak_belief_delta_x4_k1"}) {
    ASSERT_TRUE(m.count(key)) << key;
  }
  // chi^2_6(0.001), and a tube wider in the noise than on average.
  EXPECT_NEAR(m.at("tube_chi_square"), 22.4577, 1e-3);
  EXPECT_GT(m.at("tube_max_delta_x4"), 1.2 * m.at("tube_mean_delta_x4"));
  EXPECT_GT(m.at("tube_peak_set_first_empty_step"), 0.0);
  EXPECT_EQ(m.at("tube_peak_belief_first_empty_step"), 0.0);
  // Fig. 5.12 at the start of tracking: the same comparison at the first step's belief. The set
  // tube grows along the horizon faster than the belief tube, which levels off.
  ASSERT_TRUE(m.count("tube_start_set_first_empty_step"));
  ASSERT_TRUE(m.count("tube_start_belief_first_empty_step"));
  const double set_growth =
      m.at("tube_start_set_delta_x4_k25") / m.at("tube_start_set_delta_x4_k1");
  const double belief_growth =
      m.at("tube_start_belief_delta_x4_k25") / m.at("tube_start_belief_delta_x4_k1");
  EXPECT_GT(set_growth, 2.0 * belief_growth);
  // Fig. 5.8's "past lap K": the intermediate time summed over the laps after K.
  double sum = 0.0;
  for (int lap = 2; m.count("intermediate_time_s_lap" + std::to_string(lap)); ++lap) {
    sum += m.at("intermediate_time_s_lap" + std::to_string(lap));
  }
  EXPECT_GT(m.at("intermediate_time_s_lap1"), 0.0);
  EXPECT_NEAR(m.at("intermediate_time_s_after_lap1"), sum, 1e-12);
  EXPECT_NEAR(m.at("intermediate_time_s_after_lap0"), sum + m.at("intermediate_time_s_lap1"),
              1e-12);
  // The calibration from the log, independently: a set bit of outer_tight at row i, the truth
  // vy two rows (one 100 Hz period at 200 Hz) later.
  const auto tight = log.Column("outer_tight");
  const auto vy = log.Column("vy");
  long active = 0, violated = 0;
  for (std::size_t i = 0; i + 2 < tight.size(); ++i) {
    const auto bits = static_cast<unsigned long>(tight[i]);
    if (bits & 1UL) {
      ++active;
      violated += vy[i + 2] > 2.5 ? 1 : 0;
    }
    if (bits & 2UL) {
      ++active;
      violated += vy[i + 2] < -2.5 ? 1 : 0;
    }
  }
  EXPECT_GT(active, 10) << "the limit must bind in the test";
  EXPECT_EQ(m.at("calibration_active_steps"), static_cast<double>(active));
  EXPECT_EQ(m.at("calibration_violations"), static_cast<double>(violated));
  EXPECT_EQ(m.at("calibration_active_steps_vy_upper") + m.at("calibration_active_steps_vy_lower"),
            static_cast<double>(active));
}

TEST(RobustRun, TheFixedBoundAndRMpcRowsRun) {
  const RunReport fixed =
      RunBackAndForth("",
                      {"duration_s=2", "control.outer.settings.tube=fixed",
                       "control.outer.settings.fixed_state_delta=[0.3]",
                       "control.outer.settings.fixed_input_delta=[0.1, 0.1, 0.1]"},
                      nullptr);
  EXPECT_NEAR(fixed.metrics.at("tube_max_delta_x4"), 0.3, 1e-12);
  EXPECT_NEAR(fixed.metrics.at("tube_mean_delta_x4"), 0.3, 1e-12);
  const RunReport rmpc = RunBackAndForth("robust_mpc", {"duration_s=2"}, nullptr);
  EXPECT_EQ(rmpc.metrics.at("aborted"), 0.0);
  EXPECT_EQ(rmpc.metrics.at("controllers_learned"), 0.0);
}

// Robust EPC with LWPR at the line's 2.7 m/s on the EKF's estimate (Fig. 5.6: comparable to the
// Luenberger observer). Learning at z = [x_k; u_k] of the estimate, LWPR fitted the estimate
// error's reversion and the flight diverged within the first two legs (position RMSE 1.7 m over
// the first 5 s, an estimate of tens of newtons); at the reference query it tracks.
TEST(RobustRun, LwprFliesTheLineAtSpeedOnTheEstimate) {
  RunLog log;
  const RunReport r = RunBackAndForth("robust_epc_lwpr", {"duration_s=15"}, &log);
  const auto& m = r.metrics;
  ASSERT_EQ(m.at("aborted"), 0.0);
  EXPECT_LT(m.at("position_rmse_m"), 0.3);
  double peak = 0.0;
  for (const char* c : {"outer_est_fx", "outer_est_fy", "outer_est_fz"}) {
    for (double f : log.Column(c)) peak = std::max(peak, std::abs(f));
  }
  // The drag at 2.7 m/s is about 1 N (the Luenberger observer's estimate peaks at 1.3 N).
  EXPECT_LT(peak, 10.0);
}

}  // namespace
}  // namespace epc
