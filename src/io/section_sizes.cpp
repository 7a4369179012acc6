#include "epc/io/section_sizes.hpp"

#include <sstream>
#include <stdexcept>

#include "epc/io/read_file.hpp"

namespace epc {

std::optional<SectionSizes> ReadSectionSizes(const std::string& path) {
  std::string text;
  try {
    text = ReadFileBounded(path, 64 * 1024, "size report");
  } catch (const std::runtime_error&) {
    return std::nullopt;
  }
  std::istringstream lines(text);
  std::string header, line;
  if (!std::getline(lines, header) || !std::getline(lines, line)) return std::nullopt;
  std::istringstream fields(line);
  SectionSizes s;
  if (!(fields >> s.text >> s.data >> s.bss) || s.text < 0 || s.data < 0 || s.bss < 0) {
    return std::nullopt;
  }
  return s;
}

}  // namespace epc
