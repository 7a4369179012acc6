#include "epc/planning/cl_rrt_stop.hpp"

#include <utility>

namespace epc {
namespace {

thread_local const std::function<bool()>* t_check = nullptr;

}  // namespace

ScopedClRrtStopCheck::ScopedClRrtStopCheck(std::function<bool()> keep_going)
    : keep_going_(std::move(keep_going)), previous_(t_check) {
  t_check = &keep_going_;
}

ScopedClRrtStopCheck::~ScopedClRrtStopCheck() { t_check = previous_; }

ClRrtStopRequest::ClRrtStopRequest() : check_(t_check), owner_(std::this_thread::get_id()) {}

bool ClRrtStopRequest::KeepGoing() {
  if (stopped()) return false;
  if (check_ != nullptr && *check_ && std::this_thread::get_id() == owner_ && !(*check_)()) {
    stopped_.store(true, std::memory_order_relaxed);
    return false;
  }
  return true;
}

}  // namespace epc
