// libFuzzer target: the explicit NMPC database reader (ExplicitDatabase::Load: `database:` of an
// explicit_nmpc loop, `epc run --db-in`, `epc explicit-merge`). The seeds in
// fuzz/corpus/explicit_database/ are written by ExplicitDatabase::Save (seed_writer.cpp). A refusal
// is std::invalid_argument or std::runtime_error; anything else escaping, a crash, or a database
// that loaded but whose Markov order, simplification or round trip fails, is a finding.
#include <cstddef>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>

#include "epc/controllers/explicit/explicit_database.hpp"
#include "fuzz_support.hpp"
#include "io/table_file.hpp"

namespace {

using epc::fuzz::Contains;

std::string Load(const std::string& path, epc::ExplicitDatabase* db) {
  return epc::fuzz::Refusal([&] { *db = epc::ExplicitDatabase::Load(path); });
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text = epc::fuzz::Text(data, size);
  epc::ExplicitDatabase db;
  std::string refusal = Load(epc::fuzz::WriteFile("explicit.json", text), &db);
  if (Contains(refusal, "checksum mismatch")) {
    nlohmann::json file = nlohmann::json::parse(text);
    file["checksum"] = epc::table_file::Checksum(file["payload"].dump());
    refusal = Load(epc::fuzz::WriteFile("explicit.json", file.dump(1)), &db);
  }
  if (!refusal.empty()) return 0;

  // What the query and the simplifications read must work on anything that loaded.
  for (int i = -1; i < db.size() && i < 64; ++i) {
    const auto all = db.Successors(i);
    const auto some = db.SuccessorsCovering(i, 0.99);
    if (some.size() > all.size()) epc::fuzz::Violated("a simplified list is longer than Omega");
  }
  const epc::ExplicitDatabase small = db.KeepMostUsed(1 + db.size() / 2);
  if (small.size() > db.size()) epc::fuzz::Violated("KeepMostUsed grew the database");
  const std::string saved = epc::fuzz::WriteFile("explicit_saved.json", "");
  db.Save(saved);
  epc::ExplicitDatabase again;
  const std::string back = Load(saved, &again);
  if (!back.empty()) epc::fuzz::Violated("a saved database is refused: " + back);
  if (again.size() != db.size() || again.total_transitions() != db.total_transitions()) {
    epc::fuzz::Violated("a saved database reads back different");
  }
  return 0;
}
