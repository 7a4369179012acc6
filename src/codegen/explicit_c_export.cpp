#include "epc/codegen/explicit_c_export.hpp"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <sstream>
#include <stdexcept>

#include "epc/controllers/baselines/linear_mpc.hpp"
#include "epc/core/check.hpp"
#include "epc/io/atomic_file.hpp"
#include "epc/io/path_for_json.hpp"
#include "epc/io/replay_file.hpp"  // the replay files' layout
#include "epc/mpc/condensed_qp.hpp"
#include "epc/planning/cl_rrt.hpp"
#include "epc/sim/random.hpp"
#include "epc_embedded/epc_query.h"

namespace epc {

/// The runtime's database as vectors (the exact float values written to the C file).
struct ExplicitCExport::Tables {
  epc_db db{};
  std::vector<float> x_nominal, u_nominal, A, B, q_diag, r_diag, state_lower, state_upper,
      input_lower, input_upper, L, W, SB;
  std::vector<std::uint8_t> bounded, set_sizes, rows, succ_counts, succ;
  std::vector<int> original;  // new index -> index in the database file
  std::vector<int> renumber;  // index in the database file -> new index
};

namespace {

using Tables = ExplicitCExport::Tables;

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

void Build(const ExplicitNmpc& nmpc, const ExplicitCExportSettings& o, Tables& b) {
  const EpcSetup& s = nmpc.setup();
  const MpcProblem& p = s.problem;
  const ExplicitDatabase& db = nmpc.database();
  const ExplicitNmpcSettings& settings = nmpc.settings();
  const int n = p.state_size, m = p.input_size, N = p.horizon, nb = p.num_bounded_states();
  const int K = db.size();
  if (settings.ordering == ExplicitOrdering::kSimple ||
      settings.ordering == ExplicitOrdering::kUsage) {
    throw std::runtime_error(
        std::string("explicit export: the embedded runtime queries in Markov order (ordering: "
                    "markov or markov_simplified), the loop has ordering: ") +
        ToString(settings.ordering));
  }
  if (K < 1 || K > 65535 || n > 255 || m > 255 || 2 * (nb * N + m * N) > 256) {
    throw std::runtime_error("explicit export: sizes beyond the runtime's layout (entries " +
                             std::to_string(K) + ", one-sided rows " +
                             std::to_string(2 * (nb * N + m * N)) + ", at most 256)");
  }
  if (settings.max_candidates > 65535) {
    throw std::runtime_error("explicit export: max_candidates beyond 65535");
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
      throw std::runtime_error("explicit export: entry " + std::to_string(old) +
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
      throw std::runtime_error("explicit export: the condensed Hessian is not positive definite");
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

ExplicitCFootprint Measure(const Tables& b) {
  ExplicitCFootprint f;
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

template <class T>
void Put(std::ostream& f, const T& v) {
  f.write(reinterpret_cast<const char*>(&v), sizeof v);
}

}  // namespace

void ExplicitCExportSettings::Validate() const {
  EPC_CHECK(primal_tolerance > 0.0 && std::isfinite(primal_tolerance),
            "explicit export: the primal tolerance must be finite and > 0");
  EPC_CHECK(dual_tolerance > 0.0 && std::isfinite(dual_tolerance),
            "explicit export: the dual tolerance must be finite and > 0");
  EPC_CHECK(dependency_tolerance > 0.0 && dependency_tolerance < 1.0,
            "explicit export: the dependency tolerance must be in (0, 1)");
}

ExplicitCExport::ExplicitCExport(const ExplicitNmpc& nmpc, const ExplicitCExportSettings& settings)
    : t_(std::make_unique<Tables>()), nmpc_(&nmpc), settings_(settings) {
  settings_.Validate();
  Build(nmpc, settings_, *t_);
  t_->renumber.assign(t_->original.size(), -1);
  for (std::size_t i = 0; i < t_->original.size(); ++i) {
    t_->renumber[static_cast<std::size_t>(t_->original[i])] = static_cast<int>(i);
  }
  if (settings_.cached) {
    cached_footprint_ = Measure(*t_);
  } else {
    ExplicitCExportSettings with = settings_;
    with.cached = true;
    Tables other;
    Build(nmpc, with, other);
    cached_footprint_ = Measure(other);
  }
}

ExplicitCExport::~ExplicitCExport() = default;
ExplicitCExport::ExplicitCExport(ExplicitCExport&&) noexcept = default;
ExplicitCExport& ExplicitCExport::operator=(ExplicitCExport&&) noexcept = default;

ExplicitCFootprint ExplicitCExport::footprint() const { return Measure(*t_); }
const std::vector<int>& ExplicitCExport::original_index() const { return t_->original; }
int ExplicitCExport::entries() const { return t_->db.num_entries; }
int ExplicitCExport::max_active() const { return t_->db.max_active; }
int ExplicitCExport::max_candidates() const { return t_->db.max_candidates; }
bool ExplicitCExport::run_encoding() const { return t_->db.encoding == EPC_ENCODING_RUNS; }
bool ExplicitCExport::cached() const { return settings_.cached; }

void ExplicitCExport::WriteSources(const std::string& dir, const std::string& source) const {
  const Tables& b = *t_;
  const ExplicitCExportSettings& o = settings_;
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
    h << "/* Generated by `epc explicit-export` from " << source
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

void ExplicitCExport::SelfCheck() const {
  const epc_db& d = t_->db;
  const bool cached = settings_.cached;
  // This host build of the runtime has the default EPC_MAX_* sizes and no cached matrices.
  if (cached || d.n > EPC_MAX_STATES || d.m > EPC_MAX_INPUTS || d.horizon > EPC_MAX_HORIZON ||
      d.num_bounded > EPC_MAX_BOUNDED_STATES || d.num_entries > EPC_MAX_ENTRIES ||
      d.max_active > EPC_MAX_ACTIVE) {
    return;
  }
  auto ws = std::make_unique<epc_workspace>();
  const epc_status st = epc_init(&d, d.fingerprint_lo, d.fingerprint_hi, ws.get());
  if (st != EPC_OK) {
    throw std::runtime_error(std::string("explicit export: the runtime refuses the export: ") +
                             epc_status_string(st));
  }
}

void ExplicitCExport::WriteReplay(const std::vector<ReplayQuery>& queries,
                                  const std::string& dir) const {
  const MpcProblem& p = nmpc_->setup().problem;
  const int n = p.state_size, m = p.input_size, N = p.horizon;
  for (const ReplayQuery& q : queries) {
    EPC_CHECK(q.x.size() == n && q.reference.rows() == n && q.reference.cols() == N &&
                  q.reference_input.rows() == m && q.reference_input.cols() == N &&
                  q.c_tilde.size() == n && q.u_p.size() == m && q.u.size() == m &&
                  q.hit < static_cast<int>(t_->renumber.size()),
              "explicit export: a replay query of the wrong size");
  }
  std::filesystem::create_directories(dir);
  const auto count = static_cast<std::uint32_t>(queries.size());
  WriteFileAtomically(dir + "/replay_in.bin", [&](std::ostream& in) {
    for (std::uint32_t v : {kReplayInMagic, kReplayVersion, static_cast<std::uint32_t>(n),
                            static_cast<std::uint32_t>(m), static_cast<std::uint32_t>(N), count,
                            t_->db.fingerprint_lo, t_->db.fingerprint_hi}) {
      Put(in, v);
    }
    std::vector<float> row;
    for (const ReplayQuery& q : queries) {
      row.clear();
      for (int i = 0; i < n; ++i) row.push_back(static_cast<float>(q.x(i)));
      for (int j = 0; j < N; ++j) {
        for (int i = 0; i < n; ++i) row.push_back(static_cast<float>(q.reference(i, j)));
      }
      for (int j = 0; j < N; ++j) {
        for (int i = 0; i < m; ++i) row.push_back(static_cast<float>(q.reference_input(i, j)));
      }
      for (int i = 0; i < n; ++i) row.push_back(static_cast<float>(q.c_tilde(i)));
      for (int i = 0; i < m; ++i) row.push_back(static_cast<float>(q.u_p(i)));
      in.write(reinterpret_cast<const char*>(row.data()),
               static_cast<std::streamsize>(row.size() * sizeof(float)));
    }
  });
  WriteFileAtomically(dir + "/replay_host.bin", [&](std::ostream& host) {
    for (std::uint32_t v :
         {kReplayHostMagic, kReplayVersion, static_cast<std::uint32_t>(m), count}) {
      Put(host, v);
    }
    for (int i = 0; i < m; ++i) Put(host, p.input_lower(i, 0));
    for (int i = 0; i < m; ++i) Put(host, p.input_upper(i, 0));
    for (const ReplayQuery& q : queries) {
      const int index = q.hit >= 0 ? t_->renumber[static_cast<std::size_t>(q.hit)] : -1;
      Put(host, static_cast<std::int32_t>(index));
      Put(host, static_cast<std::int32_t>(q.candidates));
      for (int i = 0; i < m; ++i) Put(host, q.u(i));
    }
  });
}

void ExplicitCExport::WriteSummary(
    const std::string& dir, const std::vector<std::pair<std::string, std::string>>& provenance,
    long replay_queries) const {
  const ExplicitCFootprint f = footprint();
  nlohmann::json j;
  for (const auto& [key, value] : provenance) j[key] = PathForJson(value);  // file names
  j["entries"] = t_->db.num_entries;
  j["cached_matrices"] = settings_.cached;
  j["successors_mean"] = nmpc_->Footprint().successors_mean;
  j["max_active"] = t_->db.max_active;
  j["max_candidates"] = t_->db.max_candidates;
  j["tolerances"] = {{"primal", settings_.primal_tolerance},
                     {"dual", settings_.dual_tolerance},
                     {"dependency", settings_.dependency_tolerance}};
  j["bytes"] = {{"active_sets", f.active_sets},
                {"successors", f.successors},
                {"database", f.database()},
                {"problem", f.problem},
                {"with_problem", f.with_problem()},
                {"caches", f.caches},
                {"with_caches", f.database() + f.caches + f.problem}};
  if (!settings_.cached) j["bytes"]["caches_if_exported"] = cached_footprint_.caches;
  j["original_index"] = t_->original;
  j["encoding"] = run_encoding() ? "runs" : "rows";
  if (replay_queries >= 0) j["replay_queries"] = replay_queries;
  std::filesystem::create_directories(dir);
  WriteFileAtomically(dir + "/export.json", [&](std::ostream& out) { out << j.dump(2) << "\n"; });
}

void ExplicitCExport::Write(
    const std::string& dir, const std::string& source, const std::vector<ReplayQuery>* replay,
    const std::vector<std::pair<std::string, std::string>>& provenance) const {
  SelfCheck();
  WriteSources(dir, source);
  if (replay != nullptr) WriteReplay(*replay, dir);
  WriteSummary(dir, provenance, replay != nullptr ? static_cast<long>(replay->size()) : -1);
}

std::string ExplicitCExport::Describe(const std::string& dir) const {
  const ExplicitCFootprint f = footprint();
  char buf[640];
  std::snprintf(
      buf, sizeof buf,
      "%s: %d entries (re-indexed by usage, stored as %s), %.2f successors per entry, largest "
      "active set %d\n"
      "  active sets %ld B + successor lists %ld B = %ld B; problem data (A, B, weights, bounds, "
      "header) %ld B; cached matrices (L, W, S Bcal) %ld B%s\n",
      dir.c_str(), t_->db.num_entries, run_encoding() ? "runs" : "rows",
      nmpc_->Footprint().successors_mean, t_->db.max_active, f.active_sets, f.successors,
      f.database(), f.problem, f.caches, settings_.cached ? "" : " (not exported)");
  std::string out = buf;
  if (!settings_.cached) {
    std::snprintf(buf, sizeof buf, "  with --cached the matrices would add %ld B\n",
                  cached_footprint_.caches);
    out += buf;
  }
  return out;
}

ReplayQuery CaptureQuery(const ExplicitNmpc& nmpc, const ControllerInput& in,
                         const Eigen::VectorXd& c_tilde, const Eigen::VectorXd& u_p,
                         const Eigen::VectorXd& command) {
  const MpcProblem& p = nmpc.setup().problem;
  const int m = p.input_size, N = p.horizon;
  ReplayQuery q;
  q.x = in.x;
  q.reference = in.reference.leftCols(N);
  const bool ur =
      p.track_input_reference && in.reference_input.rows() == m && in.reference_input.cols() >= N;
  q.reference_input =
      ur ? Eigen::MatrixXd(in.reference_input.leftCols(N)) : nmpc.setup().u_nominal.replicate(1, N);
  q.c_tilde = c_tilde;
  q.u_p = u_p;
  q.hit = nmpc.last_step().hit;
  q.candidates = nmpc.last_step().candidates;
  q.u = command;
  return q;
}

std::unique_ptr<ExplicitNmpc> WithRuntimeSafety(const ExplicitNmpc& nmpc) {
  const EpcSetup& s = nmpc.setup();
  auto safety = std::make_unique<FiniteHorizonLqr>(
      LinearMpcSetup{s.problem, s.model, s.x_nominal, s.u_nominal});
  return std::make_unique<ExplicitNmpc>(s, nmpc.database(), std::move(safety), nmpc.settings());
}

std::vector<ReplayQuery> RecordSetpointReplay(const ExplicitNmpc& original,
                                              const ControlLoopSpec& spec,
                                              const Eigen::VectorXd& lower,
                                              const Eigen::VectorXd& upper, double seconds,
                                              double hold_s, std::uint64_t seed) {
  EPC_CHECK(original.settings().max_query_us <= 0.0,
            "replay: max_query_us is a wall-clock budget the replay cannot reproduce; budget "
            "the search by max_candidates");
  const std::unique_ptr<ExplicitNmpc> runtime = WithRuntimeSafety(original);
  ExplicitNmpc& nmpc = *runtime;
  const MpcProblem& p = nmpc.setup().problem;
  const int n = p.state_size, N = p.horizon;
  EPC_CHECK(lower.size() == n && upper.size() == n && lower.allFinite() && upper.allFinite() &&
                (lower.array() <= upper.array()).all(),
            "replay: the setpoint box needs " << n << " finite entries with lower <= upper");
  EPC_CHECK(std::isfinite(seconds) && seconds > 0.0 && seconds <= 86400.0,
            "replay: the duration must be in (0, 86400] s, got " << seconds);
  EPC_CHECK(std::isfinite(hold_s) && hold_s > 0.0, "replay: the hold time must be > 0 s");
  const double period = spec.period > 0.0 ? spec.period : spec.dt;
  const auto simulate = spec.simulate ? spec.simulate : AffineSimulator(spec);
  const long steps = std::max(1L, std::lround(seconds / period));
  const long hold = std::max(1L, std::lround(hold_s / period));
  NormalSampler rng(seed);
  ControllerInput in;
  in.x = spec.x_nominal;
  Eigen::VectorXd target(n), next(n);
  std::vector<ReplayQuery> out;
  out.reserve(static_cast<std::size_t>(steps));
  const Eigen::VectorXd u_p = Eigen::VectorXd::Zero(p.input_size);
  for (long k = 0; k < steps; ++k) {
    if (k % hold == 0) {
      for (int i = 0; i < n; ++i) target(i) = lower(i) + (upper(i) - lower(i)) * rng.Uniform();
      in.reference = target.replicate(1, N);
    }
    in.time = static_cast<double>(k) * period;
    const Eigen::VectorXd u = nmpc.Compute(in).u;
    out.push_back(CaptureQuery(nmpc, in, nmpc.setup().model.c, u_p, u));
    simulate(in.x, u, period, &next);
    if (!next.allFinite()) {
      throw std::runtime_error(
          "replay: the simulated state became non-finite at t = " + std::to_string(in.time) + " s");
    }
    in.x = next;
  }
  return out;
}

}  // namespace epc
