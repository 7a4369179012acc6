#include "testing/allocation_counter.hpp"

#include <cerrno>
#include <cstddef>

// The sanitizers own malloc: under ASan or TSan nothing is interposed (and nothing counted).
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
#define EPC_COUNT_MALLOC 0
#elif defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer)
#define EPC_COUNT_MALLOC 0
#endif
#endif
#if !defined(EPC_COUNT_MALLOC) && defined(__GLIBC__)
#define EPC_COUNT_MALLOC 1
#endif
#if !defined(EPC_COUNT_MALLOC)
#define EPC_COUNT_MALLOC 0
#endif

namespace {
bool g_counting = false;
long g_allocations = 0;
// Allocations still allowed before every further one fails (< 0: no failure injected).
long g_failing_after = -1;

// True when this allocation is to fail, as it would under a memory limit.
[[maybe_unused]] bool FailThisAllocation() {  // unused where malloc is not replaced
  if (g_failing_after < 0) return false;
  if (g_failing_after == 0) {
    errno = ENOMEM;
    return true;
  }
  --g_failing_after;
  return false;
}
}  // namespace

#if EPC_COUNT_MALLOC
extern "C" {
void* __libc_malloc(std::size_t size);
void* __libc_calloc(std::size_t count, std::size_t size);
void* __libc_realloc(void* ptr, std::size_t size);
void* __libc_memalign(std::size_t alignment, std::size_t size);

void* malloc(std::size_t size) {
  if (g_counting) ++g_allocations;
  if (FailThisAllocation()) return nullptr;
  return __libc_malloc(size);
}
void* calloc(std::size_t count, std::size_t size) {
  if (g_counting) ++g_allocations;
  if (FailThisAllocation()) return nullptr;
  return __libc_calloc(count, size);
}
void* realloc(void* ptr, std::size_t size) {
  if (g_counting) ++g_allocations;
  if (size > 0 && FailThisAllocation()) return nullptr;  // the old block stays valid
  return __libc_realloc(ptr, size);
}
void* aligned_alloc(std::size_t alignment, std::size_t size) {
  if (g_counting) ++g_allocations;
  if (FailThisAllocation()) return nullptr;
  return __libc_memalign(alignment, size);
}
int posix_memalign(void** ptr, std::size_t alignment, std::size_t size) {
  if (g_counting) ++g_allocations;
  if (FailThisAllocation()) return ENOMEM;
  *ptr = __libc_memalign(alignment, size);
  return *ptr != nullptr ? 0 : ENOMEM;
}
}
#endif

namespace epc::testing {

bool AllocationCountingAvailable() { return EPC_COUNT_MALLOC != 0; }

AllocationCounter::AllocationCounter() {
  g_allocations = 0;
  g_counting = true;
}

AllocationCounter::~AllocationCounter() { Stop(); }

long AllocationCounter::Stop() {
  g_counting = false;
  return g_allocations;
}

AllocationFailure::AllocationFailure(long allowed) { g_failing_after = allowed < 0 ? 0 : allowed; }

AllocationFailure::~AllocationFailure() { Stop(); }

bool AllocationFailure::Stop() {
  const bool reached = g_failing_after == 0;
  g_failing_after = -1;
  return reached;
}

}  // namespace epc::testing
