// A failed allocation in the estimators (UKF and EKF of Sect. 5.2.1, their construction and a
// predict-update cycle) is a clean std::bad_alloc: nothing is left pointing at freed memory, so
// the filter is destroyed without a double free, and a filter that survived a failure estimates
// as one that never failed. The C allocator fails after K successful allocations
// (testing/allocation_counter.hpp), K swept over every allocation.

#include <gtest/gtest.h>

#include <Eigen/Core>
#include <optional>

#include "epc/estimation/ekf.hpp"
#include "epc/estimation/ukf.hpp"
#include "testing/allocation_counter.hpp"

namespace epc {
namespace {

using testing::AllocationCounter;
using testing::SweepAllocationFailures;

// The skid-steer robot of Ch. 5 with its three-channel localization (a factorization of 3 x 3).
template <class Filter>
void SweepFilter() {
  if (!testing::AllocationCountingAvailable()) {
    GTEST_SKIP() << "allocation failure injection unavailable (sanitizer or non-glibc build)";
  }
  constexpr int n = SkidSteer::kStateSize;
  const SkidSteer model;
  Eigen::MatrixXd H = Eigen::MatrixXd::Zero(3, n);
  H(0, SkidSteerIndex::kX) = H(1, SkidSteerIndex::kY) = H(2, SkidSteerIndex::kTheta) = 1.0;
  const typename Filter::Matrix Q = 1e-4 * Filter::Matrix::Identity();
  const Eigen::MatrixXd R = 1e-3 * Eigen::MatrixXd::Identity(3, 3);
  const Eigen::VectorXd y = Eigen::Vector3d(0.01, -0.02, 0.005);
  const SkidSteer::Input u(0.5, 0.1);
  const auto cycles = [&](Filter* f) {
    for (int k = 0; k < 2; ++k) {
      f->Predict(u, 0.04);
      f->Update(y, R);
    }
  };
  Filter reference(model, H, Q, 2);
  cycles(&reference);
  long total = 0;
  {
    AllocationCounter counter;
    Filter f(model, H, Q, 2);
    cycles(&f);
    total = counter.Stop();
  }
  ASSERT_GT(total, 0);
  const long failures = SweepAllocationFailures(total, 1, [&](auto&& guarded) {
    std::optional<Filter> f;
    guarded([&] {
      f.emplace(model, H, Q, 2);
      cycles(&*f);
    });
    if (!f) return;
    f->Reset(SkidSteer::State::Zero(), Filter::Matrix::Identity());
    cycles(&*f);  // memory is back: the same belief as a filter that never failed
    EXPECT_EQ(f->mean(), reference.mean());
    EXPECT_EQ(f->covariance(), reference.covariance());
  });
  EXPECT_GT(failures, 0);
}

TEST(AllocationFailure, UnscentedKalmanFilterFailsCleanly) {
  SweepFilter<UnscentedKalmanFilter<SkidSteer>>();
}

TEST(AllocationFailure, ExtendedKalmanFilterFailsCleanly) {
  SweepFilter<ExtendedKalmanFilter<SkidSteer>>();
}

}  // namespace
}  // namespace epc
