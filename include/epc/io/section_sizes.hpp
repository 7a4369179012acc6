#pragma once
/// @file
/// The footprint files of a microcontroller export (`size_firmware.txt`, `size_database.txt`,
/// `size_runtime.txt`, written by embedded/scripts/replay.sh with `arm-none-eabi-size`): the
/// Berkeley format, a header line and then "text data bss dec hex filename".

#include <optional>
#include <string>

namespace epc {

/// Bytes of an object's sections.
struct SectionSizes {
  long text = 0;
  long data = 0;
  long bss = 0;
};

/// The first object of the size report at `path`, or nullopt when the file is absent (the cross
/// tools were missing) or holds no size line (at most 64 KiB are read).
std::optional<SectionSizes> ReadSectionSizes(const std::string& path);

}  // namespace epc
