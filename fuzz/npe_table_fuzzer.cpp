// libFuzzer target: the NPE table reader (`epc run --db-in` with an npe loop, Npe::LoadTable).
// The input is a table file for the 12-state quadrotor NPE of horizon 10 and step 0.02 s (the
// seeds in fuzz/corpus/npe_table/ are written by Npe::SaveTable, see seed_writer.cpp). A refusal
// is std::invalid_argument or std::runtime_error; anything else escaping, a crash, or a table that
// loaded but cannot be queried, saved and loaded again, is a finding.
#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>

#include "epc/controllers/npe/npe.hpp"
#include "epc/models/quadrotor.hpp"
#include "epc/nlp/quadrotor_nlp.hpp"
#include "fuzz_support.hpp"
#include "io/table_file.hpp"

namespace {

using epc::fuzz::Contains;

epc::Npe<epc::Quadrotor>& Controller() {
  static epc::Npe<epc::Quadrotor>* const controller = [] {
    const epc::QuadrotorParameters params = epc::QuadrotorParameters::Thesis790g();
    const epc::Quadrotor model(params);
    epc::NpeSettings settings;
    settings.worker.mode = epc::WorkerMode::kDeterministic;
    settings.reserve_steps = 10;
    settings.table_capacity = 32;
    const Eigen::VectorXd u_hover = model.HoverInput();
    return new epc::Npe<epc::Quadrotor>(model, epc::MakeQuadrotorNlpProblem(params, 10, 0.02),
                                        u_hover, Eigen::VectorXd::Zero(12), u_hover, settings);
  }();
  return *controller;
}

std::string Load(const std::string& path) {
  return epc::fuzz::Refusal([&] { Controller().LoadTable(path); });
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text = epc::fuzz::Text(data, size);
  std::string refusal = Load(epc::fuzz::WriteFile("table.json", text));
  if (Contains(refusal, "checksum mismatch")) {
    // Within every limit and of the right format and version, so parsing it here is safe.
    nlohmann::json file = nlohmann::json::parse(text);
    file["checksum"] = epc::table_file::Checksum(file["payload"].dump());
    refusal = Load(epc::fuzz::WriteFile("table.json", file.dump(1)));
  }
  if (!refusal.empty()) return 0;

  // Every loaded element can be tested as the query does (no NLP: that is the worker's job).
  epc::Npe<epc::Quadrotor>& npe = Controller();
  const Eigen::VectorXd x0 = Eigen::VectorXd::Constant(12, 0.01);
  const Eigen::MatrixXd reference = Eigen::MatrixXd::Zero(12, npe.horizon());
  Eigen::VectorXd u;
  const int elements = std::min(npe.table().size(), 4);
  for (int i = 0; i < elements; ++i) npe.CheckElement(i, x0, reference, &u);
  const std::string saved = epc::fuzz::WriteFile("table_saved.json", "");
  npe.SaveTable(saved);
  const std::string again = Load(saved);
  if (!again.empty()) epc::fuzz::Violated("a saved table is refused: " + again);
  return 0;
}
