// libFuzzer target: the QP sequence reader (ReadQpSequenceJson, the format `epc qp-export`
// writes). The seeds in fuzz/corpus/qp_sequence/ are short exports (see seed_writer.cpp). A
// refusal is std::runtime_error; anything else escaping, a crash, or a sequence that was read but
// cannot be written and read again, is a finding.
#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string>

#include "epc/io/qp_sequence_json.hpp"
#include "fuzz_support.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string path = epc::fuzz::WriteFile("qp_sequence.json", epc::fuzz::Text(data, size));
  epc::QpSequence seq;
  try {
    seq = epc::ReadQpSequenceJson(path);
  } catch (const std::runtime_error&) {
    return 0;
  }
  const std::string again = epc::fuzz::WriteFile("qp_sequence_saved.json", "");
  epc::WriteQpSequenceJson(seq, again);
  try {
    epc::ReadQpSequenceJson(again);
  } catch (const std::runtime_error& e) {
    epc::fuzz::Violated(std::string("a written QP sequence is refused: ") + e.what());
  }
  return 0;
}
