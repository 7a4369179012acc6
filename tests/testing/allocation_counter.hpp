#pragma once
// Counts every allocation of the process (the C allocator is interposed in
// allocation_counter.cpp: Eigen, std::vector and operator new all end up there) between
// construction and Stop(), and injects allocation failures (AllocationFailure). Unavailable under
// AddressSanitizer (which owns malloc) and off glibc; tests then skip with a message, and `make
// test` runs them.

#include <new>

namespace epc::testing {

/// True when the interposed allocator is linked in and counting works.
bool AllocationCountingAvailable();

/// Counts allocations between construction and Stop(); put gtest assertions after Stop().
class AllocationCounter {
 public:
  AllocationCounter();
  ~AllocationCounter();
  AllocationCounter(const AllocationCounter&) = delete;
  AllocationCounter& operator=(const AllocationCounter&) = delete;
  /// Stops counting and returns the allocations seen.
  long Stop();
};

/// Lets `allowed` allocations succeed after construction and fails every later one (malloc
/// returns null with ENOMEM, so operator new and Eigen throw std::bad_alloc), as a memory limit
/// does; Stop() or destruction lifts the limit. Sweep `allowed` over 0, 1, ... to fail each
/// allocation of a call in turn. Only with AllocationCountingAvailable().
class AllocationFailure {
 public:
  explicit AllocationFailure(long allowed);
  ~AllocationFailure();
  AllocationFailure(const AllocationFailure&) = delete;
  AllocationFailure& operator=(const AllocationFailure&) = delete;
  /// Lifts the limit; true when it was reached (some allocation failed or would have).
  bool Stop();
};

/// Sweeps a failing allocation over the allocations of a call: for allowed = 0, stride, ... up to
/// `total`, calls `run(guarded)`, where `run` builds what the call needs and hands the call to
/// `guarded(body)`, which runs `body` with only `allowed` allocations permitted and catches the
/// std::bad_alloc of the failing one. What `run` built is destroyed after it returns: a pointer
/// left at freed memory then aborts ("double free") or is reported by the sanitizers. Returns
/// how many of the runs failed.
template <class Run>
long SweepAllocationFailures(long total, long stride, const Run& run) {
  long failures = 0;
  for (long allowed = 0; allowed <= total; allowed += stride) {
    bool failed = false;
    run([&](auto&& body) {
      AllocationFailure limit(allowed);
      try {
        body();
      } catch (const std::bad_alloc&) {
        failed = true;
      }
      limit.Stop();
    });
    failures += failed;
  }
  return failures;
}

}  // namespace epc::testing
