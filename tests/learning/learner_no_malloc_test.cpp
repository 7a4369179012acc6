// The learners' real-time promise (perturbation_learner.hpp): Predict() into caller-owned vectors
// never allocates, and Update() allocates only when LWPR creates a receptive field; refused
// samples (learners' overflow guards) do not allocate either.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "epc/learning/issgpr.hpp"
#include "epc/learning/lwpr.hpp"
#include "testing/allocation_counter.hpp"

namespace epc {
namespace {

using testing::AllocationCounter;

Eigen::VectorXd Input(int k, int n) {
  Eigen::VectorXd z(n);
  for (int i = 0; i < n; ++i) z(i) = std::sin(0.37 * k + 1.3 * i);
  return z;
}

TEST(LearnerNoMalloc, IssgprUpdateAndPredictDoNotAllocate) {
  if (!testing::AllocationCountingAvailable()) {
    GTEST_SKIP() << "allocation counter unavailable (sanitizer or non-glibc build)";
  }
  IssgprSettings s;
  s.num_frequencies = 20;
  Issgpr model(3, 2, s);
  Eigen::VectorXd mean(2), stddev(2);
  const Eigen::VectorXd p = Eigen::Vector2d(0.3, -0.2);
  const Eigen::VectorXd huge = Eigen::Vector2d(1e200, 0.0);  // refused: b would overflow
  std::vector<Eigen::VectorXd> inputs;
  for (int k = 0; k < 50; ++k) inputs.push_back(Input(k, 3));
  long count = 0;
  {
    AllocationCounter counter;
    for (const Eigen::VectorXd& z : inputs) {
      model.Update(z, p);
      model.Predict(z, mean, stddev);
    }
    model.Update(inputs[0], huge);
    count = counter.Stop();
  }
  EXPECT_EQ(count, 0);
  EXPECT_EQ(model.num_samples(), 50);
  EXPECT_EQ(model.num_samples_refused(), 1);
  EXPECT_TRUE(mean.allFinite());
}

TEST(LearnerNoMalloc, LwprUpdateWithoutNewFieldsAndPredictDoNotAllocate) {
  if (!testing::AllocationCountingAvailable()) {
    GTEST_SKIP() << "allocation counter unavailable (sanitizer or non-glibc build)";
  }
  // At the receptive-field cap no field is created, so no update may allocate.
  LwprSettings s;
  s.max_receptive_fields = 4;
  Lwpr model(2, 1, s);
  std::vector<Eigen::VectorXd> inputs, outputs;
  for (int k = 0; k < 400; ++k) {
    inputs.push_back(Input(k, 2));
    outputs.push_back(Eigen::VectorXd::Constant(1, inputs.back()(0) * inputs.back()(1)));
  }
  for (int k = 0; k < 400; ++k) model.Update(inputs[k], outputs[k]);
  ASSERT_TRUE(model.receptive_field_cap_reached());
  Eigen::VectorXd mean(1), stddev(1);
  long count = 0;
  {
    AllocationCounter counter;
    for (int k = 0; k < 400; ++k) {
      model.Update(inputs[k], outputs[k]);
      model.Predict(inputs[k], mean, stddev);
    }
    count = counter.Stop();
  }
  EXPECT_EQ(count, 0);
  EXPECT_EQ(model.num_samples(), 800);
  EXPECT_EQ(model.num_fields_dropped(), 0);
}

}  // namespace
}  // namespace epc
