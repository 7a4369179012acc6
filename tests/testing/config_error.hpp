#pragma once
// The message of the ConfigError a call throws, for tests of what an error says.
#include <functional>
#include <string>

#include "epc/io/config.hpp"

namespace epc::testing {

/// what() of the ConfigError `f` throws; empty when it throws none (another exception escapes).
inline std::string MessageOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}

}  // namespace epc::testing
