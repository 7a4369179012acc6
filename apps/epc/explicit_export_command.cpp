// `epc explicit-export DB --scenario S --out DIR [--cached]`: an explicit database as C source for
// the microcontroller runtime (embedded/, Sect. 6.3), with `--replay-s T` a recorded host run for
// the QEMU replay; `epc explicit-replay-check DIR`: the firmware's commands against the host's.
//
// Export. The database file holds the active sets and transition counts but not the problem's
// matrices; the scenario supplies them (its explicit_nmpc loop, built on the database, checks the
// problem fingerprint). Entries are re-indexed by decreasing usage, so that the runtime's
// "every other entry by usage" is "by index" and needs no table; `export.json` maps the new
// indices back. Floats are written as hexadecimal literals (exact). The written database is
// checked by the runtime's own epc_init on the host before the command returns.
//
// Replay. The scenario runs closed loop on the host (plant, trajectory, loops as `epc run` builds
// them) with the safety controller replaced by the runtime's (the unconstrained optimum of the
// same QP, `lqr`), and every query of the explicit loop is recorded: its inputs (x0, reference
// window, nominal inputs, c~, u_p) in single precision for the firmware, and the host's
// double-precision command and controller index for the check.
#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "commands.hpp"
#include "epc/controllers/epc/adaptive_epc.hpp"
#include "epc/controllers/explicit/explicit_nmpc.hpp"
#include "epc/io/atomic_file.hpp"
#include "epc/io/replay_file.hpp"
#include "epc/io/section_sizes.hpp"
#include "epc/mpc/condensed_qp.hpp"
#include "epc/runner/explicit_build.hpp"
#include "epc/runner/loop_structure.hpp"
#include "epc/runner/plant_registry.hpp"
#include "epc/runner/run_log.hpp"
#include "epc/runner/scenario_runner.hpp"
#include "epc/runner/scenario_trajectory.hpp"
#include "epc_embedded/epc_query.h"
#include "number_option.hpp"

namespace epc::app {
namespace {

constexpr std::uint32_t kReplayInMagic = 0x52435045u;    // "EPCR"
constexpr std::uint32_t kReplayHostMagic = 0x48435045u;  // "EPCH"
constexpr std::uint32_t kReplayVersion = 1u;

struct ExportOptions {
  std::string database, scenario, out;
  std::vector<std::string> overrides;
  bool cached = false;
  double primal_tolerance = 1e-5;
  double dual_tolerance = 1e-5;
  double dependency_tolerance = 1e-3;
  double replay_s = 0.0;
};

/// The scenario with its explicit loop on `database` (the build block dropped).
struct LoadedScenario {
  explicit LoadedScenario(ConfigNode r) : root(std::move(r)) {}
  ConfigNode root;
  std::string loop;
  PlantSetup plant;
  ScenarioTrajectory trajectory;
  std::unique_ptr<LoopStructure> structure;
  ControlLoop* control_loop = nullptr;
  ExplicitNmpc* nmpc = nullptr;
  const AdaptiveEpc* adaptive = nullptr;
};

std::unique_ptr<LoadedScenario> LoadScenario(const ExportOptions& o, bool lqr_safety) {
  auto s = std::make_unique<LoadedScenario>(
      LoadScenarioConfig(ResolveScenario(o.scenario), "", o.overrides));
  const std::vector<std::string> loops = ExplicitLoopSettings(s->root);
  if (loops.empty()) {
    throw std::runtime_error(o.scenario +
                             ": the scenario has no loop with controller explicit_nmpc");
  }
  const std::string settings = loops.back();
  s->loop = settings.substr(8, settings.size() - 8 - 9);  // control.X.settings
  s->root.Override(settings + ".build=null");
  s->root.Override(settings + ".database=" + nlohmann::json(o.database).dump());
  if (lqr_safety) {
    // The runtime's safety controller: the unconstrained optimum of the same QP.
    const ConfigNode ls = s->root.Child("control").Child(s->loop).Child("settings");
    ConfigNode safety = ConfigNode::LoadString("{controller: lqr, settings: {}}", "replay");
    for (const char* key : {"horizon", "Q", "R", "Qf", "input_bounds", "state_bounds",
                            "track_reference_input", "step_s"}) {
      if (ls.Has(key)) safety.Override(std::string("settings.") + key, ls.Child(key));
    }
    s->root.Override(settings + ".safety", safety);
  }
  const long file_seed = s->root.Get<long>("seed", 0);
  const std::uint64_t seed = static_cast<std::uint64_t>(file_seed < 0 ? 0 : file_seed);
  const ConfigNode metrics =
      s->root.Has("metrics") ? s->root.Child("metrics") : ConfigNode::LoadString("{}", "metrics");
  std::unique_ptr<ConfigNode> dist;
  if (s->root.Has("disturbances")) {
    dist = std::make_unique<ConfigNode>(s->root.Child("disturbances"));
  }
  s->plant = PlantRegistry::Instance().Create(
      PlantContext{s->root.Child("plant"), dist.get(), metrics, seed});
  s->trajectory = BuildScenarioTrajectory(s->root.Child("trajectory"), seed);
  const ConfigNode control = s->root.Child("control");
  const std::string structure = control.Get<std::string>("structure", s->plant.default_structure);
  s->structure = StructureRegistry::Instance().Create(
      structure, StructureContext{control, s->plant, *s->trajectory.trajectory});
  for (ControlLoop* l : s->structure->loops()) {
    if (l->name() != s->loop) continue;
    Controller* c = &l->controller();
    s->adaptive = dynamic_cast<const AdaptiveEpc*>(c);
    s->nmpc = s->adaptive != nullptr ? const_cast<ExplicitNmpc*>(s->adaptive->explicit_nmpc())
                                     : dynamic_cast<ExplicitNmpc*>(c);
    s->control_loop = l;
  }
  if (s->nmpc == nullptr) {
    throw std::runtime_error(o.scenario + ": the " + s->loop + " loop built no explicit NMPC");
  }
  if (s->control_loop->relinearize()) {
    throw std::runtime_error(o.scenario + ": the " + s->loop +
                             " loop relinearizes each step; the embedded runtime keeps (A, B) "
                             "fixed and adapts c~ only");
  }
  return s;
}

/// The runtime's database as vectors (the exact float values written to the C file).
struct Blob {
  epc_db db{};
  std::vector<float> x_nominal, u_nominal, A, B, q_diag, r_diag, state_lower, state_upper,
      input_lower, input_upper, L, W, SB;
  std::vector<std::uint8_t> bounded, set_sizes, rows, succ_counts, succ;
  std::vector<int> original;  // new index -> index in the database file
};

std::vector<float> Floats(const Eigen::MatrixXd& m) {  // row-major
  std::vector<float> out;
  out.reserve(static_cast<std::size_t>(m.size()));
  for (Eigen::Index i = 0; i < m.rows(); ++i) {
    for (Eigen::Index j = 0; j < m.cols(); ++j) out.push_back(static_cast<float>(m(i, j)));
  }
  return out;
}

void Diagonal(const std::vector<Eigen::MatrixXd>& weights, const char* name,
              std::vector<float>* out) {
  for (std::size_t k = 0; k < weights.size(); ++k) {
    const Eigen::MatrixXd& w = weights[k];
    const Eigen::MatrixXd off = w - Eigen::MatrixXd(w.diagonal().asDiagonal());
    if (off.cwiseAbs().maxCoeff() > 0.0) {
      throw std::runtime_error(std::string("explicit-export: ") + name + "_" + std::to_string(k) +
                               " is not diagonal; the embedded runtime stores diagonal weights");
    }
    for (Eigen::Index i = 0; i < w.rows(); ++i) out->push_back(static_cast<float>(w(i, i)));
  }
}

Blob MakeBlob(const ExplicitNmpc& nmpc, const ExportOptions& o) {
  Blob b;
  const EpcSetup& s = nmpc.setup();
  const MpcProblem& p = s.problem;
  const ExplicitDatabase& db = nmpc.database();
  const ExplicitNmpcSettings& settings = nmpc.settings();
  const int n = p.state_size, m = p.input_size, N = p.horizon, nb = p.num_bounded_states();
  const int K = db.size();
  if (settings.ordering == ExplicitOrdering::kSimple ||
      settings.ordering == ExplicitOrdering::kUsage) {
    throw std::runtime_error(
        std::string("explicit-export: the embedded runtime queries in Markov order (ordering: "
                    "markov or markov_simplified), the loop has ordering: ") +
        ToString(settings.ordering));
  }
  if (K < 1 || K > 65535 || n > 255 || m > 255 || 2 * (nb * N + m * N) > 256) {
    throw std::runtime_error("explicit-export: sizes beyond the runtime's layout (entries " +
                             std::to_string(K) + ", one-sided rows " +
                             std::to_string(2 * (nb * N + m * N)) + ", at most 256)");
  }
  if (settings.max_candidates > 65535) {
    throw std::runtime_error("explicit-export: max_candidates beyond 65535");
  }
  b.original = db.usage_order();
  std::vector<int> renumber(static_cast<std::size_t>(K), -1);
  for (int i = 0; i < K; ++i) renumber[static_cast<std::size_t>(b.original[i])] = i;
  const int index_bytes = K <= 256 ? 1 : 2;
  const ConstraintLayout layout{nb * N, m * N};
  // The runs of an active set (epc_query.h, epc_encoding): (group << 4 | first step, length - 1).
  const auto runs_of = [&](const std::vector<int>& rows) {
    std::vector<std::vector<int>> steps(static_cast<std::size_t>(2 * (nb + m)));
    for (int r : rows) {
      const int pair = layout.PairOf(r);
      const int side = layout.IsUpper(r) ? 0 : 1;
      const int channel = pair < nb * N ? pair % nb : nb + (pair - nb * N) % m;
      const int step = pair < nb * N ? pair / nb : (pair - nb * N) / m;
      steps[static_cast<std::size_t>(side * (nb + m) + channel)].push_back(step);
    }
    std::vector<std::uint8_t> out;
    for (std::size_t g = 0; g < steps.size(); ++g) {
      std::vector<int>& k = steps[g];
      std::sort(k.begin(), k.end());
      for (std::size_t a = 0; a < k.size();) {
        std::size_t e = a + 1;
        while (e < k.size() && k[e] == k[e - 1] + 1 && e - a < 16) ++e;
        out.push_back(static_cast<std::uint8_t>(g << 4 | static_cast<std::size_t>(k[a])));
        out.push_back(static_cast<std::uint8_t>(e - a - 1));
        a = e;
      }
    }
    return out;
  };
  bool runs = nb + m <= 8 && N <= 16;
  int max_active = 0;
  for (int i = 0; i < K && runs; ++i) {
    const int old = b.original[i];
    const std::vector<int>& succ = nmpc.successors(old);
    const bool self = !succ.empty() && renumber[static_cast<std::size_t>(succ[0])] == i;
    runs = runs_of(db.active_set(old)).size() <= 2 * 7 && succ.size() - (self ? 1 : 0) <= 15;
  }
  for (int i = 0; i < K; ++i) {
    const int old = b.original[i];
    const std::vector<int>& rows = db.active_set(old);
    const std::vector<int>& succ = nmpc.successors(old);
    if (rows.size() > 255 || succ.size() > 255) {
      throw std::runtime_error("explicit-export: entry " + std::to_string(old) +
                               " has more than 255 active rows or successors");
    }
    max_active = std::max(max_active, static_cast<int>(rows.size()));
    std::size_t first = 0;
    if (runs) {
      const std::vector<std::uint8_t> r = runs_of(rows);
      const bool self = !succ.empty() && renumber[static_cast<std::size_t>(succ[0])] == i;
      first = self ? 1 : 0;
      b.set_sizes.push_back(
          static_cast<std::uint8_t>(r.size() / 2 | (self ? 8u : 0u) | (succ.size() - first) << 4));
      b.rows.insert(b.rows.end(), r.begin(), r.end());
    } else {
      b.set_sizes.push_back(static_cast<std::uint8_t>(rows.size()));
      for (int r : rows) b.rows.push_back(static_cast<std::uint8_t>(r));
      b.succ_counts.push_back(static_cast<std::uint8_t>(succ.size()));
    }
    for (std::size_t t = first; t < succ.size(); ++t) {
      const int nj = renumber[static_cast<std::size_t>(succ[t])];
      b.succ.push_back(static_cast<std::uint8_t>(nj & 0xff));
      if (index_bytes == 2) b.succ.push_back(static_cast<std::uint8_t>(nj >> 8));
    }
  }
  b.x_nominal = Floats(s.x_nominal.transpose());
  b.u_nominal = Floats(s.u_nominal.transpose());
  b.A = Floats(s.model.A);
  b.B = Floats(s.model.B);
  Diagonal(p.Q, "Q", &b.q_diag);
  Diagonal(p.R, "R", &b.r_diag);
  for (int i : p.bounded_states) b.bounded.push_back(static_cast<std::uint8_t>(i));
  b.state_lower = Floats(p.state_lower.transpose());
  b.state_upper = Floats(p.state_upper.transpose());
  b.input_lower = Floats(p.input_lower.transpose());
  b.input_upper = Floats(p.input_upper.transpose());
  // Weights and bounds that are the same at every step are stored once (EPC_CONSTANT_*).
  const auto constant = [N](const std::vector<float>& v) {
    const std::size_t row = v.size() / static_cast<std::size_t>(N);
    for (std::size_t i = row; i < v.size(); ++i) {
      if (v[i] != v[i % row]) return false;
    }
    return true;
  };
  const auto keep_first_row = [N](std::vector<float>* v) {
    v->resize(v->size() / static_cast<std::size_t>(N));
  };
  unsigned constant_rows = 0;
  if (constant(b.q_diag)) {
    constant_rows |= EPC_CONSTANT_Q;
    keep_first_row(&b.q_diag);
  }
  if (constant(b.r_diag)) {
    constant_rows |= EPC_CONSTANT_R;
    keep_first_row(&b.r_diag);
  }
  if (nb > 0 && constant(b.state_lower) && constant(b.state_upper)) {
    constant_rows |= EPC_CONSTANT_STATE_BOUNDS;
    keep_first_row(&b.state_lower);
    keep_first_row(&b.state_upper);
  }
  if (constant(b.input_lower) && constant(b.input_upper)) {
    constant_rows |= EPC_CONSTANT_INPUT_BOUNDS;
    keep_first_row(&b.input_lower);
    keep_first_row(&b.input_upper);
  }

  epc_db& d = b.db;
  d.magic = EPC_DB_MAGIC;
  d.version = EPC_DB_VERSION;
  const std::uint64_t fp = db.signature().fingerprint;
  d.fingerprint_lo = static_cast<std::uint32_t>(fp & 0xffffffffu);
  d.fingerprint_hi = static_cast<std::uint32_t>(fp >> 32);
  d.n = static_cast<std::uint16_t>(n);
  d.m = static_cast<std::uint16_t>(m);
  d.horizon = static_cast<std::uint16_t>(N);
  d.num_bounded = static_cast<std::uint16_t>(nb);
  d.num_entries = static_cast<std::uint16_t>(K);
  d.max_active = static_cast<std::uint16_t>(max_active);
  d.ordering = settings.ordering == ExplicitOrdering::kMarkov ? EPC_ORDER_MARKOV
                                                              : EPC_ORDER_MARKOV_SIMPLIFIED;
  d.max_candidates = static_cast<std::uint16_t>(settings.max_candidates);
  d.track_input_reference = p.track_input_reference ? 1 : 0;
  d.successor_index_bytes = static_cast<std::uint16_t>(index_bytes);
  d.encoding = runs ? EPC_ENCODING_RUNS : EPC_ENCODING_ROWS;
  d.constant_rows = static_cast<std::uint16_t>(constant_rows);
  d.primal_tolerance = static_cast<float>(o.primal_tolerance);
  d.dual_tolerance = static_cast<float>(o.dual_tolerance);
  d.dependency_tolerance = static_cast<float>(o.dependency_tolerance);

  if (o.cached) {
    // H, its factor, W = (L^-1 G')' and S Bcal for the fixed (A, B), in double.
    CondensedQpBuilder builder(p);
    MpcStepData data;
    data.model = &s.model;
    data.x0 = s.x_nominal;
    data.x_nominal = s.x_nominal;
    data.u_nominal = s.u_nominal;
    data.reference = s.x_nominal.replicate(1, N);
    data.u_compensation = Eigen::VectorXd::Zero(m);
    CondensedQp qp;
    builder.Build(data, &qp);
    const Eigen::LLT<Eigen::MatrixXd> llt(qp.H);
    if (llt.info() != Eigen::Success) {
      throw std::runtime_error("explicit-export: the condensed Hessian is not positive definite");
    }
    const Eigen::MatrixXd Lm = llt.matrixL();
    const int nv = m * N, ns = nb * N;
    Eigen::MatrixXd G(ns + nv, nv);
    G.topRows(ns) = qp.SB;
    G.bottomRows(nv).setIdentity();
    const Eigen::MatrixXd Wt = llt.matrixL().solve(G.transpose());  // nv x np
    b.L = Floats(Lm);
    b.W = Floats(Wt.transpose());
    b.SB = Floats(qp.SB);
    d.h_diag_max = static_cast<float>(qp.H.diagonal().cwiseAbs().maxCoeff());
  }
  d.x_nominal = b.x_nominal.data();
  d.u_nominal = b.u_nominal.data();
  d.A = b.A.data();
  d.B = b.B.data();
  d.q_diag = b.q_diag.data();
  d.r_diag = b.r_diag.data();
  d.bounded_states = nb > 0 ? b.bounded.data() : nullptr;
  d.state_lower = nb > 0 ? b.state_lower.data() : nullptr;
  d.state_upper = nb > 0 ? b.state_upper.data() : nullptr;
  d.input_lower = b.input_lower.data();
  d.input_upper = b.input_upper.data();
  d.active_set_sizes = b.set_sizes.data();
  d.active_rows = b.rows.data();
  d.successor_counts = runs ? nullptr : b.succ_counts.data();
  d.successors = b.succ.data();
  d.L = o.cached ? b.L.data() : nullptr;
  d.W = o.cached ? b.W.data() : nullptr;
  d.SB = o.cached ? b.SB.data() : nullptr;
  d.checksum = epc_db_checksum(&d);
  return b;
}

std::string FloatLiteral(float x) {
  if (std::isinf(x)) return x > 0 ? "INFINITY" : "-INFINITY";
  char buf[48];
  std::snprintf(buf, sizeof buf, "%af", static_cast<double>(x));
  return buf;
}

void WriteFloats(std::ostream& os, const char* name, const std::vector<float>& v) {
  os << "static const float " << name << "[" << std::max<std::size_t>(v.size(), 1) << "] = {";
  for (std::size_t i = 0; i < v.size(); ++i) {
    os << (i % 6 == 0 ? "\n    " : " ") << FloatLiteral(v[i]) << ",";
  }
  if (v.empty()) os << "0";
  os << "\n};\n";
}

void WriteBytes(std::ostream& os, const char* name, const std::vector<std::uint8_t>& v) {
  os << "static const uint8_t " << name << "[" << std::max<std::size_t>(v.size(), 1) << "] = {";
  for (std::size_t i = 0; i < v.size(); ++i) {
    os << (i % 16 == 0 ? "\n    " : " ") << static_cast<int>(v[i]) << ",";
  }
  if (v.empty()) os << "0";
  os << "\n};\n";
}

/// Bytes of each part of the exported database.
struct Footprint {
  long active_sets = 0, successors = 0, problem = 0, caches = 0;
  long database() const { return active_sets + successors; }
  long with_problem() const { return database() + problem; }
  long with_caches() const { return with_problem() + caches; }
};

Footprint Measure(const Blob& b) {
  Footprint f;
  f.active_sets = static_cast<long>(b.set_sizes.size() + b.rows.size());
  f.successors = static_cast<long>(b.succ_counts.size() + b.succ.size());
  const std::size_t floats = b.x_nominal.size() + b.u_nominal.size() + b.A.size() + b.B.size() +
                             b.q_diag.size() + b.r_diag.size() + b.state_lower.size() +
                             b.state_upper.size() + b.input_lower.size() + b.input_upper.size();
  // epc_db itself on a 32-bit target: 5 words, 12 half-words, 4 floats and 18 pointers.
  constexpr long kHeaderBytes32 = 5 * 4 + 12 * 2 + 4 * 4 + 18 * 4;
  f.problem = static_cast<long>(4 * floats + b.bounded.size()) + kHeaderBytes32;
  f.caches = static_cast<long>(4 * (b.L.size() + b.W.size() + b.SB.size()));
  return f;
}

void WriteSources(const Blob& b, const ExportOptions& o, const std::string& dir) {
  const epc_db& d = b.db;
  std::filesystem::create_directories(dir);
  const auto hex = [](std::uint32_t v) {
    char buf[16];
    std::snprintf(buf, sizeof buf, "0x%08Xu", v);
    return std::string(buf);
  };
  WriteFileAtomically(dir + "/epc_database_config.h", [&](std::ostream& h) {
    h << "/* Generated by `epc explicit-export`: workspace sizes of the exported database. */\n"
      << "#ifndef EPC_DATABASE_CONFIG_H_\n#define EPC_DATABASE_CONFIG_H_\n"
      << "#define EPC_MAX_STATES " << d.n << "\n#define EPC_MAX_INPUTS " << d.m
      << "\n#define EPC_MAX_HORIZON " << d.horizon << "\n#define EPC_MAX_BOUNDED_STATES "
      << std::max<int>(d.num_bounded, 1) << "\n#define EPC_MAX_ENTRIES " << d.num_entries
      << "\n#define EPC_MAX_ACTIVE " << std::max<int>(d.max_active, 1)
      << "\n#define EPC_CACHED_MATRICES " << (o.cached ? 1 : 0) << "\n#endif\n";
  });
  WriteFileAtomically(dir + "/epc_database.h", [&](std::ostream& h) {
    h << "/* Generated by `epc explicit-export` from "
      << std::filesystem::path(o.database).filename().string()
      << ": the explicit database of Ch. 6 in flash. */\n"
      << "#ifndef EPC_DATABASE_H_\n#define EPC_DATABASE_H_\n#include \"epc_embedded/epc_query.h\"\n"
      << "/** The problem fingerprint (pass to epc_init). */\n"
      << "#define EPC_DATABASE_FINGERPRINT_LO " << hex(d.fingerprint_lo) << "\n"
      << "#define EPC_DATABASE_FINGERPRINT_HI " << hex(d.fingerprint_hi) << "\n"
      << "/** The database: " << d.num_entries << " entries. */\n"
      << "extern const epc_db epc_database;\n#endif\n";
  });
  WriteFileAtomically(dir + "/epc_database.c", [&](std::ostream& c) {
    c << "/* Generated by `epc explicit-export`: do not edit. Entries are ordered by decreasing "
         "usage. */\n#include <math.h>\n#include <stdint.h>\n\n#include \"epc_database.h\"\n\n";
    WriteFloats(c, "kXNominal", b.x_nominal);
    WriteFloats(c, "kUNominal", b.u_nominal);
    WriteFloats(c, "kA", b.A);
    WriteFloats(c, "kB", b.B);
    WriteFloats(c, "kQDiag", b.q_diag);
    WriteFloats(c, "kRDiag", b.r_diag);
    WriteBytes(c, "kBounded", b.bounded);
    WriteFloats(c, "kStateLower", b.state_lower);
    WriteFloats(c, "kStateUpper", b.state_upper);
    WriteFloats(c, "kInputLower", b.input_lower);
    WriteFloats(c, "kInputUpper", b.input_upper);
    WriteBytes(c, "kActiveSetSizes", b.set_sizes);
    WriteBytes(c, "kActiveRows", b.rows);
    if (d.encoding == EPC_ENCODING_ROWS) WriteBytes(c, "kSuccessorCounts", b.succ_counts);
    WriteBytes(c, "kSuccessors", b.succ);
    if (o.cached) {
      WriteFloats(c, "kL", b.L);
      WriteFloats(c, "kW", b.W);
      WriteFloats(c, "kSB", b.SB);
    }
    const bool nb = d.num_bounded > 0;
    c << "\nconst epc_db epc_database = {\n"
      << "    " << hex(d.magic) << ", " << hex(d.version) << ", " << hex(d.fingerprint_lo) << ", "
      << hex(d.fingerprint_hi) << ", " << hex(d.checksum) << ",\n"
      << "    " << d.n << ", " << d.m << ", " << d.horizon << ", " << d.num_bounded << ", "
      << d.num_entries << ", " << d.max_active << ", " << d.ordering << ", " << d.max_candidates
      << ", " << d.track_input_reference << ", " << d.successor_index_bytes << ", " << d.encoding
      << ", " << d.constant_rows << ",\n"
      << "    " << FloatLiteral(d.primal_tolerance) << ", " << FloatLiteral(d.dual_tolerance)
      << ", " << FloatLiteral(d.dependency_tolerance) << ",\n"
      << "    kXNominal, kUNominal, kA, kB, kQDiag, kRDiag, " << (nb ? "kBounded" : "0") << ", "
      << (nb ? "kStateLower, kStateUpper" : "0, 0") << ", kInputLower, kInputUpper,\n"
      << "    kActiveSetSizes, kActiveRows, "
      << (d.encoding == EPC_ENCODING_ROWS ? "kSuccessorCounts" : "0") << ", kSuccessors,\n"
      << "    " << (o.cached ? "kL, kW, kSB" : "0, 0, 0") << ", " << FloatLiteral(d.h_diag_max)
      << "};\n";
  });
}

/// Runs the runtime's epc_init on the host on the blob. @throws naming the status.
void SelfCheck(const Blob& b, bool cached) {
  const epc_db& d = b.db;
  // This host build of the runtime has the default EPC_MAX_* sizes and no cached matrices.
  if (cached || d.n > EPC_MAX_STATES || d.m > EPC_MAX_INPUTS || d.horizon > EPC_MAX_HORIZON ||
      d.num_bounded > EPC_MAX_BOUNDED_STATES || d.num_entries > EPC_MAX_ENTRIES ||
      d.max_active > EPC_MAX_ACTIVE) {
    return;
  }
  auto ws = std::make_unique<epc_workspace>();
  const epc_status st = epc_init(&d, d.fingerprint_lo, d.fingerprint_hi, ws.get());
  if (st != EPC_OK) {
    throw std::runtime_error(std::string("explicit-export: the runtime refuses the export: ") +
                             epc_status_string(st));
  }
}

template <class T>
void Put(std::ostream& f, const T& v) {
  f.write(reinterpret_cast<const char*>(&v), sizeof v);
}

/// Runs the scenario for `seconds` and records every query of the explicit loop.
long RecordReplay(LoadedScenario& s, const Blob& b, double seconds, const std::string& dir) {
  const ExplicitNmpc& nmpc = *s.nmpc;
  if (nmpc.settings().max_query_us > 0.0) {
    throw std::runtime_error(
        "explicit-export --replay-s: the loop's max_query_us is a wall-clock budget the replay "
        "cannot reproduce; budget it by max_candidates");
  }
  const MpcProblem& p = nmpc.setup().problem;
  const int n = p.state_size, m = p.input_size, N = p.horizon;
  std::vector<int> renumber(b.original.size());
  for (std::size_t i = 0; i < b.original.size(); ++i) {
    renumber[static_cast<std::size_t>(b.original[i])] = static_cast<int>(i);
  }
  std::vector<ControlLoop*> loops = s.structure->loops();
  const double dt = loops.back()->period();
  const long steps = static_cast<long>(std::round(seconds / dt));
  RunLog log;
  s.structure->AddColumns(&log);
  log.Reserve(static_cast<std::size_t>(steps));
  const FlatState f0 = s.trajectory.trajectory->Evaluate(0.0);
  s.plant.plant->Reset(s.plant.initial_state(f0), 0.0);
  if (s.plant.prepare) s.plant.prepare(*s.plant.plant);

  struct Record {
    std::vector<float> in;
    int index = -1, candidates = 0;
    std::vector<double> u;
  };
  std::vector<Record> records;
  Eigen::VectorXd u = s.plant.u_nominal;
  const Eigen::VectorXd& c_nominal = nmpc.setup().model.c;
  for (long k = 0; k < steps; ++k) {
    const double t = static_cast<double>(k) * dt;
    const long before = nmpc.totals().queries;
    double* row = log.BeginRow();
    s.structure->Step(k, t, s.plant.plant->state(), BeliefView{}, &u, row);
    if (nmpc.totals().queries > before) {
      const ControllerInput& in = s.control_loop->input();
      Record r;
      for (int i = 0; i < n; ++i) r.in.push_back(static_cast<float>(in.x(i)));
      for (int j = 0; j < N; ++j) {
        for (int i = 0; i < n; ++i) r.in.push_back(static_cast<float>(in.reference(i, j)));
      }
      const bool ur = p.track_input_reference && in.reference_input.rows() == m &&
                      in.reference_input.cols() >= N;
      for (int j = 0; j < N; ++j) {
        for (int i = 0; i < m; ++i) {
          r.in.push_back(
              static_cast<float>(ur ? in.reference_input(i, j) : nmpc.setup().u_nominal(i)));
        }
      }
      Eigen::VectorXd c_tilde = c_nominal, u_p = Eigen::VectorXd::Zero(m);
      if (s.adaptive != nullptr) {
        c_tilde = c_nominal + s.adaptive->perturbation_estimate();
        u_p = s.adaptive->compensation();
      }
      for (int i = 0; i < n; ++i) r.in.push_back(static_cast<float>(c_tilde(i)));
      for (int i = 0; i < m; ++i) r.in.push_back(static_cast<float>(u_p(i)));
      const int hit = nmpc.last_step().hit;
      r.index = hit >= 0 ? renumber[static_cast<std::size_t>(hit)] : -1;
      r.candidates = nmpc.last_step().candidates;
      const Eigen::VectorXd& cmd = s.control_loop->command();
      r.u.assign(cmd.data(), cmd.data() + m);
      records.push_back(std::move(r));
    }
    if (s.plant.plant->Step(u, dt) != PlantStatus::kOk) {
      throw std::runtime_error("explicit-export --replay-s: the plant failed at t = " +
                               std::to_string(t));
    }
  }
  const std::uint32_t fp_lo = b.db.fingerprint_lo, fp_hi = b.db.fingerprint_hi;
  const std::uint32_t count = static_cast<std::uint32_t>(records.size());
  WriteFileAtomically(dir + "/replay_in.bin", [&](std::ostream& in) {
    for (std::uint32_t v :
         {kReplayInMagic, kReplayVersion, static_cast<std::uint32_t>(n),
          static_cast<std::uint32_t>(m), static_cast<std::uint32_t>(N), count, fp_lo, fp_hi}) {
      Put(in, v);
    }
    for (const Record& r : records) {
      in.write(reinterpret_cast<const char*>(r.in.data()),
               static_cast<std::streamsize>(r.in.size() * sizeof(float)));
    }
  });
  WriteFileAtomically(dir + "/replay_host.bin", [&](std::ostream& host) {
    for (std::uint32_t v :
         {kReplayHostMagic, kReplayVersion, static_cast<std::uint32_t>(m), count}) {
      Put(host, v);
    }
    for (int i = 0; i < m; ++i) Put(host, p.input_lower(i, 0));
    for (int i = 0; i < m; ++i) Put(host, p.input_upper(i, 0));
    for (const Record& r : records) {
      Put(host, static_cast<std::int32_t>(r.index));
      Put(host, static_cast<std::int32_t>(r.candidates));
      for (double v : r.u) Put(host, v);
    }
  });
  return static_cast<long>(records.size());
}

void RunExport(const ExportOptions& o) {
  if (!(o.primal_tolerance > 0.0) || !(o.dual_tolerance > 0.0) ||
      !(o.dependency_tolerance > 0.0 && o.dependency_tolerance < 1.0) || !(o.replay_s >= 0.0)) {
    throw std::runtime_error(
        "explicit-export: tolerances must be > 0 (dependency in (0, 1)) and --replay-s >= 0");
  }
  if (!std::filesystem::exists(o.database)) {
    throw std::runtime_error("explicit-export: no database file '" + o.database + "'");
  }
  std::unique_ptr<LoadedScenario> s = LoadScenario(o, o.replay_s > 0.0);
  const Blob b = MakeBlob(*s->nmpc, o);
  SelfCheck(b, o.cached);
  WriteSources(b, o, o.out);
  const Footprint f = Measure(b);
  const ExplicitFootprint host = s->nmpc->Footprint();
  nlohmann::json j;
  j["database"] = o.database;
  j["scenario"] = o.scenario;
  j["entries"] = b.db.num_entries;
  j["cached_matrices"] = o.cached;
  j["successors_mean"] = host.successors_mean;
  j["max_active"] = b.db.max_active;
  j["max_candidates"] = b.db.max_candidates;
  j["tolerances"] = {{"primal", o.primal_tolerance},
                     {"dual", o.dual_tolerance},
                     {"dependency", o.dependency_tolerance}};
  j["bytes"] = {{"active_sets", f.active_sets},
                {"successors", f.successors},
                {"database", f.database()},
                {"problem", f.problem},
                {"with_problem", f.with_problem()},
                {"caches", f.caches},
                {"with_caches", f.database() + f.caches + f.problem}};
  j["original_index"] = b.original;
  j["encoding"] = b.db.encoding == EPC_ENCODING_RUNS ? "runs" : "rows";
  std::printf(
      "%s: %d entries (re-indexed by usage, stored as %s), %.2f successors per entry, largest "
      "active set %d\n"
      "  active sets %ld B + successor lists %ld B = %ld B; problem data (A, B, weights, bounds, "
      "header) %ld B; cached matrices (L, W, S Bcal) %ld B%s\n",
      o.out.c_str(), b.db.num_entries, b.db.encoding == EPC_ENCODING_RUNS ? "runs" : "rows",
      host.successors_mean, b.db.max_active, f.active_sets, f.successors, f.database(), f.problem,
      f.caches, o.cached ? "" : " (not exported)");
  if (!o.cached) {
    const ExportOptions with = [&] {
      ExportOptions w = o;
      w.cached = true;
      return w;
    }();
    const Footprint fc = Measure(MakeBlob(*s->nmpc, with));
    j["bytes"]["caches_if_exported"] = fc.caches;
    std::printf("  with --cached the matrices would add %ld B\n", fc.caches);
  }
  if (o.replay_s > 0.0) {
    const long count = RecordReplay(*s, b, o.replay_s, o.out);
    j["replay_queries"] = count;
    std::printf("  recorded %ld queries of %.2f s closed loop (replay_in.bin, replay_host.bin)\n",
                count, o.replay_s);
  }
  WriteFileAtomically(o.out + "/export.json", [&](std::ostream& f) { f << j.dump(2) << "\n"; });
}

// ---- replay check ----

// The replay files are read by the library (io/replay_file.hpp, sizes checked before
// allocating); this is the comparison and its report.

/// The footprint line of the check, or what is missing when the size reports are absent.
std::string DescribeFootprint(const std::optional<SectionSizes>& firmware,
                              const std::optional<SectionSizes>& database,
                              const std::optional<SectionSizes>& runtime) {
  if (!firmware || !database || !runtime) {
    return "footprint not measured: size_firmware.txt, size_database.txt or size_runtime.txt "
           "is missing (arm-none-eabi-size was not run; scripts/install_deps.sh installs "
           "gcc-arm-none-eabi)";
  }
  return "firmware: text " + std::to_string(firmware->text) + " B, data " +
         std::to_string(firmware->data) + " B, bss " + std::to_string(firmware->bss) +
         " B; database object " + std::to_string(database->text + database->data) +
         " B (flash), runtime code " + std::to_string(runtime->text) + " B";
}

double Percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const std::size_t i = static_cast<std::size_t>(std::ceil(q * static_cast<double>(v.size()))) - 1;
  return v[std::min(i, v.size() - 1)];
}

int RunCheck(const std::string& dir, double rtol, double max_instructions) {
  const HostReplay host = ReadHostReplay(dir + "/replay_host.bin");
  const int m = host.input_size();
  const long steps = static_cast<long>(host.queries.size());
  const FirmwareReplay fw = ReadFirmwareReplay(dir + "/replay_out.bin", m, host.queries.size());
  const auto init_status = static_cast<epc_status>(fw.init_status);
  if (init_status != EPC_OK) {
    std::printf("explicit-replay-check: the firmware's epc_init failed: %s\n",
                epc_status_string(init_status));
    return 1;
  }
  const double calib_ticks = fw.calibration_ticks;
  const double calib_insns = fw.calibration_instructions;
  const double init_ticks = fw.init_ticks;
  const bool cached = fw.cached;
  const std::vector<double>& lo = host.input_lower;
  const std::vector<double>& hi = host.input_upper;
  const double ticks_per_insn = calib_ticks / calib_insns;
  long index_mismatch = 0, command_mismatch = 0, hits = 0, safety = 0;
  double max_abs = 0.0, max_rel_range = 0.0, max_rel = 0.0;
  long candidates_total = 0, candidates_max = 0;
  std::vector<double> insns;
  for (long k = 0; k < steps; ++k) {
    const HostReplayQuery& hq = host.queries[static_cast<std::size_t>(k)];
    const FirmwareReplayQuery& fq = fw.queries[static_cast<std::size_t>(k)];
    const int h_index = hq.index;
    const int h_candidates = hq.candidates;
    const std::vector<double>& hu = hq.u;
    const int status = fq.status;
    const int index = fq.index;
    const int candidates = fq.candidates;
    const double ticks = fq.ticks;
    insns.push_back(ticks / ticks_per_insn);
    candidates_total += candidates;
    candidates_max = std::max<long>(candidates_max, candidates);
    bool bad = false;
    // The same walk evaluates the same candidates: the counts must agree as well.
    if (index != h_index || candidates != h_candidates || (status == EPC_OK) != (index >= 0) ||
        (status != EPC_OK && status != EPC_SAFETY)) {
      ++index_mismatch;
      bad = true;
    }
    index >= 0 ? ++hits : ++safety;
    for (int i = 0; i < m; ++i) {
      const float u = fq.u[static_cast<std::size_t>(i)];
      const double d = std::abs(static_cast<double>(u) - hu[static_cast<std::size_t>(i)]);
      const double range = hi[static_cast<std::size_t>(i)] - lo[static_cast<std::size_t>(i)];
      max_abs = std::max(max_abs, d);
      max_rel_range = std::max(max_rel_range, d / range);
      max_rel = std::max(max_rel, d / std::max(std::abs(hu[static_cast<std::size_t>(i)]), 1e-12));
      if (!std::isfinite(u) || d > rtol * range) {
        if (!bad) ++command_mismatch;
        bad = true;
      }
    }
    if (bad && index_mismatch + command_mismatch <= 10) {
      std::printf(
          "  step %ld: host entry %d after %d candidates, firmware entry %d after %d "
          "(status %d)\n",
          k, h_index, h_candidates, index, candidates, status);
    }
  }
  const long stack = fw.stack_bytes;
  const long workspace = fw.workspace_bytes;
  double mean = 0.0;
  for (double v : insns) mean += v;
  mean /= static_cast<double>(std::max<std::size_t>(insns.size(), 1));
  const double p99 = Percentile(insns, 0.99);
  const double max = insns.empty() ? 0.0 : *std::max_element(insns.begin(), insns.end());
  const auto ms = [](double instructions) { return instructions / 168e3; };
  const std::optional<SectionSizes> fw_size = ReadSectionSizes(dir + "/size_firmware.txt");
  const std::optional<SectionSizes> db_size = ReadSectionSizes(dir + "/size_database.txt");
  const std::optional<SectionSizes> rt_size = ReadSectionSizes(dir + "/size_runtime.txt");
  std::printf(
      "explicit-replay-check: %ld queries, %ld hits (coverage %.3f%%), %ld safety calls; "
      "%ld index and %ld command mismatches (tolerance %.0e of each input's range)\n"
      "  max |u_fw - u_host| %.3g (%.3g of the range, %.3g relative)\n"
      "  instructions per query: mean %.0f, p99 %.0f, max %.0f (at 168 MHz and one instruction "
      "per cycle: %.4f / %.4f / %.4f ms; QEMU -icount counts instructions, it models neither "
      "flash wait states nor the FPU pipeline); candidates per query mean %.2f, max %ld; "
      "epc_init %.0f instructions\n"
      "  %s; epc_workspace %ld B (RAM); stack high-water %ld B; %s\n",
      steps, hits, 100.0 * static_cast<double>(hits) / static_cast<double>(std::max(steps, 1L)),
      safety, index_mismatch, command_mismatch, rtol, max_abs, max_rel_range, max_rel, mean, p99,
      max, ms(mean), ms(p99), ms(max),
      static_cast<double>(candidates_total) / static_cast<double>(std::max(steps, 1L)),
      candidates_max, init_ticks / ticks_per_insn,
      DescribeFootprint(fw_size, db_size, rt_size).c_str(), workspace, stack,
      cached ? "cached matrices in flash" : "matrices built at start-up in RAM");
  nlohmann::json j;
  j["queries"] = steps;
  j["hits"] = hits;
  j["coverage"] = static_cast<double>(hits) / static_cast<double>(std::max(steps, 1L));
  j["safety_calls"] = safety;
  j["index_mismatches"] = index_mismatch;
  j["command_mismatches"] = command_mismatch;
  j["command_tolerance_of_range"] = rtol;
  j["max_command_difference"] = max_abs;
  j["max_command_difference_of_range"] = max_rel_range;
  j["instructions_per_query"] = {{"mean", mean}, {"p99", p99}, {"max", max}};
  j["ms_at_168mhz"] = {{"mean", ms(mean)}, {"p99", ms(p99)}, {"max", ms(max)}};
  j["candidates"] = {
      {"mean", static_cast<double>(candidates_total) / static_cast<double>(std::max(steps, 1L))},
      {"max", candidates_max}};
  j["init_instructions"] = init_ticks / ticks_per_insn;
  j["ticks_per_instruction"] = ticks_per_insn;
  // null when the size reports are missing (the cross tools were not installed).
  j["firmware_bytes"] = nullptr;
  if (fw_size) {
    j["firmware_bytes"] = {{"text", fw_size->text}, {"data", fw_size->data}, {"bss", fw_size->bss}};
  }
  j["database_object_bytes"] = db_size ? nlohmann::json(db_size->text + db_size->data) : nullptr;
  j["runtime_code_bytes"] = rt_size ? nlohmann::json(rt_size->text) : nullptr;
  j["stack_high_water_bytes"] = stack;
  j["workspace_bytes"] = workspace;
  j["cached_matrices"] = cached;
  WriteFileAtomically(dir + "/replay_summary.json",
                      [&](std::ostream& f) { f << j.dump(2) << "\n"; });
  // Instruction counts under -icount are deterministic: the budget's bound is checkable.
  const bool counted = calib_insns > 1.0;
  if (counted && max > max_instructions) {
    std::printf("explicit-replay-check: a query took %.0f instructions, more than %.0f\n", max,
                max_instructions);
    return 1;
  }
  return index_mismatch == 0 && command_mismatch == 0 && steps > 0 ? 0 : 1;
}

}  // namespace

void RegisterExplicitExportCommands(CLI::App& app) {
  auto o = std::make_shared<ExportOptions>();
  CLI::App* ex = app.add_subcommand(
      "explicit-export",
      "Write an explicit database as C source for the microcontroller runtime (embedded/)");
  ex->add_option("database", o->database, "database file (from epc explicit-build)")->required();
  ex->add_option("--scenario", o->scenario, "the scenario it was built for (file or name)")
      ->required();
  ex->add_option("--out", o->out, "directory for epc_database.{c,h}, its config and export.json")
      ->required();
  ex->add_flag("--cached", o->cached,
               "also store H's factor L, W and S Bcal in flash (else built at start-up in RAM)");
  ex->add_option("--set", o->overrides, "override a scenario key: key=value (repeatable)")
      ->expected(1)
      ->allow_extra_args(false)
      ->multi_option_policy(CLI::MultiOptionPolicy::TakeAll);
  ex->add_option("--primal-tolerance", o->primal_tolerance,
                 "single-precision primal KKT tolerance (relative to the row norm)")
      ->check(FiniteIn(0.0, 1.0, false, false));
  ex->add_option("--dual-tolerance", o->dual_tolerance,
                 "single-precision dual KKT tolerance (relative to 1 + max H_ii)")
      ->check(FiniteIn(0.0, 1.0, false, false));
  ex->add_option("--dependency-tolerance", o->dependency_tolerance,
                 "sine below which active rows count as dependent (single precision)")
      ->check(FiniteIn(0.0, 1.0, false, false));
  ex->add_option("--replay-s", o->replay_s,
                 "also record this many seconds of the closed loop for the QEMU replay")
      ->check(FiniteIn(0.0, 3600.0));
  ex->callback([o] { RunExport(*o); });

  auto dir = std::make_shared<std::string>();
  auto rtol = std::make_shared<double>(1e-4);
  CLI::App* check = app.add_subcommand(
      "explicit-replay-check",
      "Compare the firmware's replay (replay_out.bin) with the host's queries; exit 1 on a "
      "mismatch");
  check->add_option("dir", *dir, "the export directory holding the replay files")->required();
  check
      ->add_option("--tolerance", *rtol,
                   "largest command difference as a share of each input's range")
      ->check(FiniteIn(0.0, 1.0, false, true));
  auto max_insns = std::make_shared<double>(1.68e6);
  check
      ->add_option("--max-instructions", *max_insns,
                   "most instructions a query may take (default: 10 ms at 168 MHz, the 100 Hz "
                   "period)")
      ->check(FiniteIn(1.0, 1e12));
  check->callback([dir, rtol, max_insns] {
    if (RunCheck(*dir, *rtol, *max_insns) != 0) {
      throw std::runtime_error(
          "explicit-replay-check: the firmware's commands differ from the host's");
    }
  });
}

}  // namespace epc::app
