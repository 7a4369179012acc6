// Writes the seed corpora of the file-format fuzz targets with the library's own writers:
//   epc_fuzz_seeds DIR   ->  DIR/{epc_database,npe_table,learner_model,qp_sequence,
//                                 explicit_database}/*.json
// (fuzz/corpus/ holds its output; the scenario seeds are copies of shipped scenarios). Run it
// again when a format changes.
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "epc/controllers/epc/epc.hpp"
#include "epc/controllers/explicit/explicit_database.hpp"
#include "epc/controllers/npe/npe.hpp"
#include "epc/io/qp_sequence_json.hpp"
#include "epc/io/replay_file.hpp"
#include "epc/learning/issgpr.hpp"
#include "epc/learning/lwpr.hpp"
#include "epc/models/quadrotor.hpp"
#include "epc/mpc/closed_loop_qps.hpp"
#include "epc/mpc/standard_problems.hpp"
#include "epc/nlp/quadrotor_nlp.hpp"
#include "fuzz_support.hpp"
#include "io/table_file.hpp"

namespace {

namespace fs = std::filesystem;
using nlohmann::json;

void Write(const fs::path& path, const std::string& text) {
  fs::create_directories(path.parent_path());
  std::ofstream out(path, std::ios::binary);
  out << text;
  std::printf("wrote %s (%zu bytes)\n", path.c_str(), text.size());
}

std::string ReadAll(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// The attitude EPC of fuzz/epc_database_fuzzer.cpp: empty, with hand-inserted active sets, and
// after a short closed loop that learned its own.
void EpcDatabases(const fs::path& dir) {
  const epc::StandardMpc s = epc::MakeStandardMpc("attitude", 15, true);
  epc::EpcSettings settings;
  settings.worker.mode = epc::WorkerMode::kDeterministic;
  settings.max_table_size = 64;
  const epc::EpcSetup setup{s.name, s.problem, s.model, s.x_nominal, s.u_nominal};
  {
    epc::Epc e(setup, settings);
    e.SaveDatabase((dir / "empty.json").string());
    e.InsertActiveSet(std::vector<int>{}, 1.0);
    e.InsertActiveSet(std::vector<int>{0}, 2.0);
    e.InsertActiveSet(std::vector<int>{0, 3}, 3.0);
    e.SaveDatabase((dir / "inserted.json").string());
  }
  epc::Epc e(setup, settings);
  epc::ControllerInput in;
  in.reference = s.x_nominal.replicate(1, e.horizon());
  in.x = s.initial_state;
  Eigen::VectorXd x = s.initial_state;
  for (int k = 0; k < 20; ++k) {
    in.x = x;
    in.time = 0.01 * k;
    const epc::ControllerOutput& out = e.Compute(in);
    x = s.x_nominal + s.model.A * (x - s.x_nominal) + s.model.B * (out.u - s.u_nominal) + s.model.c;
  }
  e.SaveDatabase((dir / "learned.json").string());
  std::printf("epc: learned %d elements\n", e.database().size());
}

// The quadrotor NPE of fuzz/npe_table_fuzzer.cpp: empty, and with hand-made elements about hover
// that its own LoadTable accepts, saved by SaveTable.
void NpeTables(const fs::path& dir) {
  const epc::QuadrotorParameters params = epc::QuadrotorParameters::Thesis790g();
  const epc::Quadrotor model(params);
  epc::NpeSettings settings;
  settings.worker.mode = epc::WorkerMode::kDeterministic;
  settings.reserve_steps = 10;
  settings.table_capacity = 32;
  const Eigen::VectorXd u_hover = model.HoverInput();
  epc::Npe<epc::Quadrotor> npe(model, epc::MakeQuadrotorNlpProblem(params, 10, 0.02), u_hover,
                               Eigen::VectorXd::Zero(12), u_hover, settings);
  const std::string empty = (dir / "empty.json").string();
  fs::create_directories(dir);
  npe.SaveTable(empty);
  json file = json::parse(ReadAll(empty));
  std::vector<double> u;
  for (int k = 0; k < npe.horizon(); ++k) u.insert(u.end(), u_hover.data(), u_hover.data() + 4);
  json elements = json::array();
  const std::vector<std::vector<int>> candidates = {{}, {0}, {1, 6}};
  for (std::size_t i = 0; i < candidates.size(); ++i) {
    std::vector<double> x(12, 0.0);
    x[2] = 0.1 * static_cast<double>(i);
    elements.push_back({{"x_nominal", x},
                        {"u_nominal", u},
                        {"rows", candidates[i]},
                        {"importance", 1.0 + static_cast<double>(i)},
                        {"created", 0.5 * static_cast<double>(i)},
                        {"hits", 3 * i}});
  }
  file["payload"]["elements"] = elements;
  file["checksum"] = epc::table_file::Checksum(file["payload"].dump());
  const std::string made = (dir / "elements.json").string();
  Write(made, file.dump(1));
  npe.LoadTable(made);  // throws if the hand-made elements are refused
  npe.SaveTable(made);  // the file as the controller writes it
  std::printf("npe: %d elements\n", npe.table().size());
}

void LearnerModels(const fs::path& dir) {
  epc::LwprSettings wide;
  wide.init_D = 2.0;  // a few wide receptive fields keep the seed small
  epc::Lwpr lwpr(2, 1, wide);
  epc::Issgpr issgpr(2, 2, [] {
    epc::IssgprSettings s;
    s.num_frequencies = 4;
    return s;
  }());
  for (int k = 0; k < 100; ++k) {
    Eigen::Vector2d z(std::sin(0.1 * k), std::cos(0.07 * k));
    lwpr.Update(z, Eigen::VectorXd::Constant(1, z(0) * z(1)));
    issgpr.Update(z, Eigen::Vector2d(z(0) - z(1), z(0) * z(0)));
  }
  Write(dir / "lwpr.json", lwpr.ToJson());
  Write(dir / "issgpr.json", issgpr.ToJson());
  Write(dir / "lwpr_empty.json", epc::Lwpr(3, 2).ToJson());
}

void QpSequences(const fs::path& dir) {
  fs::create_directories(dir);
  epc::WriteQpSequenceJson(epc::RecordClosedLoopQps(epc::MakeStandardMpc("pendulum", 4, true), 3),
                           (dir / "pendulum.json").string());
  epc::WriteQpSequenceJson(epc::RecordClosedLoopQps(epc::MakeStandardMpc("attitude", 2, false), 2),
                           (dir / "attitude_no_state_bounds.json").string());
}

// Explicit databases as Save writes them: an empty one and a small Markov chain.
void ExplicitDatabases(const fs::path& dir) {
  fs::create_directories(dir);
  epc::MpcProblem p =
      epc::MpcProblem::Uniform(4, 0.1, Eigen::MatrixXd::Identity(2, 2),
                               Eigen::MatrixXd::Identity(1, 1), Eigen::MatrixXd::Identity(2, 2));
  p.state_size = 2;
  p.input_size = 1;
  p.SetInputBounds(Eigen::VectorXd::Constant(1, -1.0), Eigen::VectorXd::Constant(1, 1.0));
  p.SetStateBounds({1}, Eigen::VectorXd::Constant(1, -1.0), Eigen::VectorXd::Constant(1, 1.0));
  const epc::AffineModel m{Eigen::MatrixXd::Identity(2, 2), Eigen::MatrixXd::Ones(2, 1),
                           Eigen::VectorXd::Zero(2)};
  epc::ExplicitDatabase db(epc::ExplicitProblemSignature::Of("toy", p, m, 0.1));
  db.Save((dir / "empty.json").string());
  const int a = db.Add(std::vector<int>{});
  const int b = db.Add(std::vector<int>{0});
  const int c = db.Add(std::vector<int>{0, 9});
  db.CountTransition(-1, a, 1);
  db.CountTransition(a, a, 40);
  db.CountTransition(a, b, 3);
  db.CountTransition(b, c, 2);
  db.CountTransition(c, a, 2);
  db.stats().branches = 5;
  db.stats().steps = 48;
  db.stats().growth = {{1, 1}, {3, 3}};
  db.Save((dir / "chain.json").string());
  std::printf("explicit: %d entries\n", db.size());
}

// Replay files of explicit-replay-check, each behind the fuzz target's three selector bytes
// (file kind, the host's query count, input size - 1): a host replay of three queries of two
// inputs, the firmware's answers to them, and a firmware output whose epc_init failed.
void ReplayFiles(const fs::path& dir) {
  fs::create_directories(dir);
  std::string host = {'\0', '\3', '\1'}, fw = {'\1', '\3', '\1'}, failed = {'\1', '\3', '\1'};
  const auto put = [](std::string* s, auto v) {
    s->append(reinterpret_cast<const char*>(&v), sizeof v);
  };
  for (std::uint32_t v : {epc::kReplayHostMagic, epc::kReplayVersion, 2u, 3u}) put(&host, v);
  for (double v : {-1.0, -2.0, 1.0, 2.0}) put(&host, v);
  for (std::uint32_t v :
       {epc::kReplayOutMagic, epc::kReplayVersion, 0u, 2u, 100u, 50u, 7000u, 0u}) {
    put(&fw, v);
  }
  for (std::uint32_t v :
       {epc::kReplayOutMagic, epc::kReplayVersion, 3u, 2u, 100u, 50u, 7000u, 0u}) {
    put(&failed, v);
  }
  for (int k = 0; k < 3; ++k) {
    put(&host, static_cast<std::int32_t>(k));
    put(&host, static_cast<std::int32_t>(2 + k));
    put(&host, 0.25 * k);
    put(&host, -0.5 * k);
    for (std::int32_t v : {0, k, 2 + k, 40 + k}) put(&fw, v);
    put(&fw, 0.25f * static_cast<float>(k));
    put(&fw, -0.5f * static_cast<float>(k));
  }
  for (std::uint32_t v : {epc::kReplayEndMagic, 3u, 512u, 2048u}) put(&fw, v);
  Write(dir / "host.bin", host);
  Write(dir / "firmware.bin", fw);
  Write(dir / "firmware_init_failed.bin", failed);
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: %s DIR\n", argv[0]);
    return 2;
  }
  try {
    const fs::path dir = argv[1];
    EpcDatabases(dir / "epc_database");
    NpeTables(dir / "npe_table");
    LearnerModels(dir / "learner_model");
    QpSequences(dir / "qp_sequence");
    ExplicitDatabases(dir / "explicit_database");
    ReplayFiles(dir / "replay_file");
  } catch (const std::exception& e) {
    std::fprintf(stderr, "epc_fuzz_seeds: %s\n", e.what());
    return 1;
  }
  return 0;
}
