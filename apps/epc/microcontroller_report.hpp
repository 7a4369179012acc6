#pragma once
/// @file
/// Table 6.6 on the microcontroller: `epc reproduce` replays a recorded Crazyflie run through the
/// STM32F405 firmware in QEMU (embedded/scripts/replay.sh, Sect. 6.3) and reports the footprint,
/// the instructions per query and the agreement with the host's query beside the thesis's row.

#include <string>

namespace epc::app {

/// Runs the replay (database build, export without and with cached matrices, firmware in QEMU)
/// into `work_dir` and returns a Markdown section. When the cross tools or QEMU are missing, or
/// a step fails, the section says so and names the cause instead of giving figures.
std::string MicrocontrollerSection(const std::string& work_dir);

}  // namespace epc::app
