// libFuzzer target: the learners' model readers (Lwpr::FromJson, Issgpr::FromJson; Load reads a
// file through the same code after a size check). The seeds in fuzz/corpus/learner_model/ are
// models written by ToJson (see seed_writer.cpp) and, as regression_*.json, inputs of earlier
// findings (a pivot of 3.7e-320, a loading near the largest double). A refusal is
// std::runtime_error; anything else escaping, a crash, or a model that loaded but cannot predict,
// learn, or be written and read again, is a finding.
#include <cstddef>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>

#include "epc/learning/issgpr.hpp"
#include "epc/learning/lwpr.hpp"
#include "fuzz_support.hpp"

namespace {

using epc::fuzz::Contains;

// Queries and learns one sample, then writes and reads the model back.
template <class Learner>
void Exercise(Learner& model) {
  const Eigen::VectorXd z = Eigen::VectorXd::LinSpaced(model.num_inputs(), -0.5, 0.5);
  Eigen::VectorXd mean(model.num_outputs()), stddev(model.num_outputs());
  model.Predict(z, mean, stddev);
  model.Update(z, Eigen::VectorXd::Constant(model.num_outputs(), 0.1));
  model.Predict(z, mean, stddev);
  try {
    Learner::FromJson(model.ToJson());
  } catch (const std::runtime_error& e) {
    epc::fuzz::Violated(std::string("a written model is refused: ") + e.what());
  }
}

template <class Learner>
void Read(const std::string& text) {
  std::string refusal;
  try {
    Learner model = Learner::FromJson(text);
    Exercise(model);
    return;
  } catch (const std::runtime_error& e) {
    refusal = e.what();
  }
  if (!Contains(refusal, "checksum mismatch")) return;
  // Within every limit and of the right format and version, so parsing it here is safe.
  nlohmann::json file = nlohmann::json::parse(text);
  file["checksum"] = epc::fuzz::Checksum("", file["payload"].dump());
  try {
    Learner model = Learner::FromJson(file.dump());
    Exercise(model);
  } catch (const std::runtime_error&) {
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text = epc::fuzz::Text(data, size);
  Read<epc::Lwpr>(text);
  Read<epc::Issgpr>(text);
  return 0;
}
