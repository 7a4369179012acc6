// libFuzzer target: the EPC experience database reader (`epc run --db-in`, Epc::LoadDatabase).
// The input is a database file for an attitude EPC of horizon 15 with state bounds (the seeds in
// fuzz/corpus/epc_database/ are written by Epc::SaveDatabase, see seed_writer.cpp). A refusal is
// std::invalid_argument or std::runtime_error; anything else escaping, a crash, or a database that
// loaded but does not survive a save and a reload, is a finding.
#include <cstddef>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>

#include "epc/controllers/epc/epc.hpp"
#include "epc/mpc/standard_problems.hpp"
#include "fuzz_support.hpp"
#include "io/table_file.hpp"

namespace {

using epc::fuzz::Contains;

epc::Epc& Controller() {
  static epc::Epc* const controller = [] {
    const epc::StandardMpc s = epc::MakeStandardMpc("attitude", 15, true);
    epc::EpcSettings settings;
    settings.worker.mode = epc::WorkerMode::kDeterministic;
    settings.max_table_size = 64;
    return new epc::Epc(epc::EpcSetup{s.name, s.problem, s.model, s.x_nominal, s.u_nominal},
                        settings);
  }();
  return *controller;
}

// "" when the file loaded, else the refusal.
std::string Load(const std::string& path) {
  return epc::fuzz::Refusal([&] { Controller().LoadDatabase(path); });
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text = epc::fuzz::Text(data, size);
  const std::string path = epc::fuzz::WriteFile("database.json", text);
  std::string refusal = Load(path);
  if (Contains(refusal, "checksum mismatch")) {
    // Within every limit and of the right format and version, so parsing it here is safe.
    nlohmann::json file = nlohmann::json::parse(text);
    file["checksum"] = epc::table_file::Checksum(file["payload"].dump());
    refusal = Load(epc::fuzz::WriteFile("database.json", file.dump(1)));
  }
  if (!refusal.empty()) return 0;

  // A database that loaded is one the controller can use, save and load again.
  epc::Epc& epc = Controller();
  epc::ControllerInput in;
  in.x = epc.setup().x_nominal;
  in.x(0) += 0.05;
  in.reference = epc.setup().x_nominal.replicate(1, epc.horizon());
  epc.Compute(in);
  const std::string saved = epc::fuzz::WriteFile("database_saved.json", "");
  epc.SaveDatabase(saved);
  const std::string again = Load(saved);
  if (!again.empty()) epc::fuzz::Violated("a saved database is refused: " + again);
  return 0;
}
