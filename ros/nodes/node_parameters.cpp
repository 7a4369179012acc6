#include "node_parameters.hpp"

#include <cmath>
#include <stdexcept>

namespace epc_ros {
namespace {

[[noreturn]] void Fail(const std::string& name, const std::string& what) {
  throw std::invalid_argument("~" + name + ": " + what);
}

}  // namespace

ScenarioSelection ReadScenarioSelection(const ros::NodeHandle& nh) {
  ScenarioSelection s;
  if (!nh.hasParam("scenario")) Fail("scenario", "required (a scenarios/*.yaml file)");
  if (!nh.getParam("scenario", s.scenario_path)) Fail("scenario", "expected a file path");
  if (nh.hasParam("variant") && !nh.getParam("variant", s.variant)) {
    Fail("variant", "expected a variant name");
  }
  if (nh.hasParam("seed")) {
    int seed = -1;
    if (!nh.getParam("seed", seed) || seed < 0) Fail("seed", "expected an integer >= 0");
    s.has_seed = true;
    s.seed = static_cast<unsigned long>(seed);
  }
  if (nh.hasParam("overrides") && !nh.getParam("overrides", s.overrides)) {
    Fail("overrides", "expected a list of key=value strings");
  }
  return s;
}

double ReadTime(const ros::NodeHandle& nh, const std::string& name, double fallback,
                bool positive) {
  double v = fallback;
  if (nh.hasParam(name) && !nh.getParam(name, v)) Fail(name, "expected a number");
  if (!std::isfinite(v) || (positive ? !(v > 0.0) : !(v >= 0.0))) {
    Fail(name, std::string("expected a finite number ") + (positive ? "> 0" : ">= 0") + ", got " +
                   std::to_string(v));
  }
  return v;
}

}  // namespace epc_ros
