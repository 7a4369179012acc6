// A database hit with fixed (A, B) allocates nothing: the whole Compute call (the Controller seam,
// the QP offsets, the query walk and the command) is wrapped in an allocation counter.
//
// The counter interposes the C allocator (every malloc of the process: Eigen, std::vector,
// operator new), as tests/qp/qp_no_malloc_test.cpp does.

#include <gtest/gtest.h>

#include <Eigen/Core>
#include <cstddef>
#include <vector>

#include "epc/controllers/epc/epc.hpp"
#include "epc/mpc/standard_problems.hpp"
#include "epc/qp/dense_qp_solver.hpp"
#include "testing/allocation_counter.hpp"

namespace epc {
namespace {

using testing::AllocationCounter;

TEST(EpcNoMalloc, CounterSeesAllocations) {
  if (!testing::AllocationCountingAvailable()) {
    GTEST_SKIP() << "allocation counter unavailable (sanitizer or non-glibc build)";
  }
  volatile int size = 64;
  long count = 0;
  {
    AllocationCounter counter;
    std::vector<double>* v = new std::vector<double>(size, 1.0);
    const double sum = (*v)[size - 1];
    delete v;
    count = counter.Stop();
    EXPECT_EQ(sum, 1.0);
  }
  EXPECT_GE(count, 2);
}

TEST(EpcNoMalloc, HitStepsDoNotAllocate) {
  if (!testing::AllocationCountingAvailable()) {
    GTEST_SKIP() << "allocation counter unavailable (sanitizer or non-glibc build)";
  }
  for (const bool map : {true, false})
    for (const char* name : {"attitude", "crazyflie-hover"}) {
      const StandardMpc s = MakeStandardMpc(name, 15, true);
      const EpcSetup setup{s.name, s.problem, s.model, s.x_nominal, s.u_nominal};
      EpcSettings settings;
      settings.worker.mode = WorkerMode::kDeterministic;
      settings.optimum_map = map;
      Epc epc(setup, settings);
      Eigen::VectorXd c = Eigen::VectorXd::Zero(s.problem.state_size);
      Eigen::VectorXd u_p = Eigen::VectorXd::Zero(s.problem.input_size);
      epc.SetOffset(c, u_p);

      ControllerInput in;
      in.x = s.initial_state;
      in.reference = s.target_state.replicate(1, s.problem.horizon);
      Eigen::VectorXd x_bar(s.problem.state_size), next(s.problem.state_size);
      // Learn the loop first (misses allocate when the database grows; that is allowed).
      for (int pass = 0; pass < 3; ++pass) {
        in.x = s.initial_state;
        for (int k = 0; k < 300; ++k) {
          in.time = (pass * 300 + k) * s.problem.dt;
          const ControllerOutput& out = epc.Compute(in);
          x_bar = in.x - s.x_nominal;
          next.noalias() = s.model.A * x_bar;
          next.noalias() += s.model.B * (out.u - s.u_nominal);
          in.x = s.x_nominal + next;
        }
      }
      // Replay: count allocations of every hit step (the plant update is outside the counter).
      in.x = s.initial_state;
      long hit_steps = 0, allocating_hits = 0, map_hits = 0;
      for (int k = 0; k < 300; ++k) {
        in.time = (900 + k) * s.problem.dt;
        // Small offset changes every step: the adaptive c~ path.
        c(s.problem.state_size - 1) = 1e-5 * (k % 7);
        long count = 0;
        bool hit = false;
        {
          AllocationCounter counter;
          epc.SetOffset(c, u_p);
          const ControllerOutput& out = epc.Compute(in);
          count = counter.Stop();
          hit = out.status == ControllerStatus::kOk && !epc.last_step().absorbed;
          x_bar = in.x - s.x_nominal;
          next.noalias() = s.model.A * x_bar;
          next.noalias() += s.model.B * (out.u - s.u_nominal);
          next += c;
          in.x = s.x_nominal + next;
        }
        if (hit) {
          ++hit_steps;
          allocating_hits += count != 0;
          map_hits += epc.last_step().optimum_map;
        }
      }
      EXPECT_GT(hit_steps, 200) << name;
      EXPECT_EQ(allocating_hits, 0) << name;
      EXPECT_EQ(map_hits, map ? hit_steps : 0) << name << ": set-point hits take the optimum map";
    }
}

}  // namespace
}  // namespace epc
