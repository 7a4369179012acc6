// The explicit controller database (Sect. 6.1.3) and its file.
//
// File layout (JSON, framed by src/io/table_file.hpp):
// {"format": "epc-explicit-database", "version": 1, "checksum": "fnv1a64:...",
//  "payload": {"model", "horizon", "constraints": {"state_rows", "variables", "bounded_states",
//  "rows"}, "fingerprint": "<16 hex>", "elements": [{"rows"}], "transitions": [[from, to, count]],
//  "successors": [[...], ...], "stats": {...}, "growth": [[branch, size], ...]}}.
// `successors` (Omega) is derived from `transitions` and checked against it on load.
#include "epc/controllers/explicit/explicit_database.hpp"

#include <algorithm>
#include <climits>
#include <cstdio>
#include <cstring>
#include <numeric>
#include <stdexcept>

#include "../../io/table_file.hpp"
#include "epc/core/check.hpp"

namespace epc {
namespace {

const table_file::Format kFormat{"explicit database file", "an explicit NMPC database",
                                 "epc-explicit-database", 1};

class Fnv {
 public:
  void Bytes(const void* p, std::size_t n) {
    const auto* b = static_cast<const unsigned char*>(p);
    for (std::size_t i = 0; i < n; ++i) {
      h_ ^= b[i];
      h_ *= 1099511628211ull;
    }
  }
  void Double(double v) {
    if (v == 0.0) v = 0.0;  // -0 and +0 are the same problem
    Bytes(&v, sizeof v);
  }
  void Matrix(const Eigen::MatrixXd& m) {
    const long long r = m.rows(), c = m.cols();
    Bytes(&r, sizeof r);
    Bytes(&c, sizeof c);
    for (Eigen::Index j = 0; j < m.cols(); ++j) {
      for (Eigen::Index i = 0; i < m.rows(); ++i) Double(m(i, j));
    }
  }
  std::uint64_t value() const { return h_; }

 private:
  std::uint64_t h_ = 1469598103934665603ull;
};

std::string Hex(std::uint64_t v) {
  char b[17];
  std::snprintf(b, sizeof b, "%016llx", static_cast<unsigned long long>(v));
  return b;
}

}  // namespace

ExplicitProblemSignature ExplicitProblemSignature::Of(const std::string& model_name,
                                                      const MpcProblem& problem,
                                                      const AffineModel& model, double dt) {
  ExplicitProblemSignature s;
  s.model_name = model_name;
  s.state_size = problem.state_size;
  s.input_size = problem.input_size;
  s.horizon = problem.horizon;
  s.layout = ConstraintLayout{problem.num_state_rows(), problem.num_variables()};
  Fnv f;
  for (const auto& q : problem.Q) f.Matrix(q);
  for (const auto& r : problem.R) f.Matrix(r);
  for (int i : problem.bounded_states) f.Bytes(&i, sizeof i);
  f.Matrix(problem.state_lower);
  f.Matrix(problem.state_upper);
  f.Matrix(problem.input_lower);
  f.Matrix(problem.input_upper);
  const char track = problem.track_input_reference ? 1 : 0;
  f.Bytes(&track, 1);
  f.Double(dt);
  f.Matrix(model.A);
  f.Matrix(model.B);
  s.fingerprint = f.value();
  return s;
}

std::string ExplicitProblemSignature::Difference(const ExplicitProblemSignature& o) const {
  if (model_name != o.model_name)
    return "model '" + o.model_name + "', expected '" + model_name + "'";
  if (state_size != o.state_size || input_size != o.input_size) {
    return "model sizes " + std::to_string(o.state_size) + "x" + std::to_string(o.input_size) +
           ", expected " + std::to_string(state_size) + "x" + std::to_string(input_size);
  }
  if (horizon != o.horizon) {
    return "horizon " + std::to_string(o.horizon) + ", expected " + std::to_string(horizon);
  }
  if (layout.num_state_rows != o.layout.num_state_rows ||
      layout.num_variables != o.layout.num_variables) {
    return "constraint layout " + std::to_string(o.layout.num_state_rows) + " state rows and " +
           std::to_string(o.layout.num_variables) + " variables, expected " +
           std::to_string(layout.num_state_rows) + " and " + std::to_string(layout.num_variables);
  }
  if (fingerprint != o.fingerprint) {
    return "problem fingerprint " + Hex(o.fingerprint) + ", expected " + Hex(fingerprint) +
           " (the weights, bounds, prediction step or nominal model differ)";
  }
  return "";
}

ExplicitDatabase::ExplicitDatabase(ExplicitProblemSignature signature)
    : signature_(std::move(signature)) {
  EPC_CHECK(signature_.layout.num_variables > 0,
            "ExplicitDatabase: the problem must have at least one variable");
}

int ExplicitDatabase::Find(std::span<const int> rows) const {
  const auto it = index_.find(std::vector<int>(rows.begin(), rows.end()));
  return it == index_.end() ? -1 : it->second;
}

int ExplicitDatabase::Add(std::span<const int> rows) {
  std::vector<int> key(rows.begin(), rows.end());
  const auto it = index_.find(key);
  if (it != index_.end()) return it->second;
  const std::string bad = signature_.layout.Check(rows);
  EPC_CHECK(bad.empty(), "ExplicitDatabase::Add: " << bad);
  const int i = size();
  index_.emplace(key, i);
  active_sets_.push_back(std::move(key));
  rows_.emplace_back();
  usage_.push_back(0);
  return i;
}

void ExplicitDatabase::CountTransition(int from, int to, long count) {
  EPC_CHECK(from >= -1 && from < size() && to >= 0 && to < size() && count >= 0,
            "ExplicitDatabase::CountTransition: bad transition " << from << " -> " << to);
  if (count == 0) return;
  rows_[static_cast<std::size_t>(from + 1)][to] += count;
  usage_[static_cast<std::size_t>(to)] += count;
  total_ += count;
}

long ExplicitDatabase::transitions(int from, int to) const {
  const auto& row = rows_[static_cast<std::size_t>(from + 1)];
  const auto it = row.find(to);
  return it == row.end() ? 0 : it->second;
}

long ExplicitDatabase::outgoing(int from) const {
  long s = 0;
  for (const auto& [to, c] : rows_[static_cast<std::size_t>(from + 1)]) s += c;
  return s;
}

std::vector<int> ExplicitDatabase::Successors(int from) const {
  if (from < 0) return usage_order();
  std::vector<std::pair<long, int>> s;
  for (const auto& [to, c] : rows_[static_cast<std::size_t>(from + 1)]) s.emplace_back(-c, to);
  std::sort(s.begin(), s.end());
  std::vector<int> out;
  out.reserve(s.size());
  for (const auto& p : s) out.push_back(p.second);
  return out;
}

std::vector<int> ExplicitDatabase::SuccessorsCovering(int from, double rho) const {
  EPC_CHECK(rho > 0.0 && rho <= 1.0, "ExplicitDatabase: rho must be in (0, 1], got " << rho);
  std::vector<int> all = Successors(from);
  if (from < 0) return all;
  const double total = static_cast<double>(outgoing(from));
  double covered = 0.0;
  std::size_t keep = 0;
  while (keep < all.size() && covered < rho * total * (1.0 - 1e-12)) {
    covered += static_cast<double>(transitions(from, all[keep]));
    ++keep;
  }
  all.resize(keep);
  return all;
}

std::vector<int> ExplicitDatabase::usage_order() const {
  std::vector<int> order(static_cast<std::size_t>(size()));
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(),
                   [this](int a, int b) { return usage_[a] > usage_[b]; });
  return order;
}

ExplicitDatabase ExplicitDatabase::KeepMostUsed(int count) const {
  EPC_CHECK(count >= 1, "ExplicitDatabase::KeepMostUsed: count must be >= 1, got " << count);
  std::vector<int> order = usage_order();
  if (count < size()) order.resize(static_cast<std::size_t>(count));
  std::vector<int> map(static_cast<std::size_t>(size()), -1);
  ExplicitDatabase out(signature_);
  for (int i : order) map[i] = out.Add(active_sets_[i]);
  for (int from = -1; from < size(); ++from) {
    if (from >= 0 && map[from] < 0) continue;
    for (const auto& [to, c] : rows_[static_cast<std::size_t>(from + 1)]) {
      if (map[to] >= 0) out.CountTransition(from < 0 ? -1 : map[from], map[to], c);
    }
  }
  out.stats_ = stats_;
  return out;
}

void ExplicitDatabase::Merge(const ExplicitDatabase& other) {
  const std::string diff = signature_.Difference(other.signature_);
  EPC_CHECK(diff.empty(), "ExplicitDatabase::Merge: the other database has " << diff);
  std::vector<int> map(static_cast<std::size_t>(other.size()));
  for (int i = 0; i < other.size(); ++i) map[i] = Add(other.active_sets_[i]);
  for (int from = -1; from < other.size(); ++from) {
    for (const auto& [to, c] : other.rows_[static_cast<std::size_t>(from + 1)]) {
      CountTransition(from < 0 ? -1 : map[from], map[to], c);
    }
  }
  const ExplicitBuildStats& o = other.stats_;
  for (const auto& [branch, n] : o.growth) {
    (void)n;
    stats_.growth.emplace_back(stats_.branches + branch, size());
  }
  stats_.branches += o.branches;
  stats_.steps += o.steps;
  stats_.qp_solves += o.qp_solves;
  stats_.infeasible_steps += o.infeasible_steps;
  stats_.truncated_branches += o.truncated_branches;
  stats_.seconds += o.seconds;
  stats_.runs += o.runs;
}

void ExplicitDatabase::Save(const std::string& path) const {
  using table_file::Json;
  Json payload;
  table_file::PutHeader({signature_.model_name,
                         signature_.state_size,
                         signature_.input_size,
                         signature_.horizon,
                         signature_.layout.num_state_rows,
                         signature_.layout.num_variables,
                         {}},
                        &payload);
  payload["constraints"].erase("bounded_states");
  payload["constraints"]["rows"] = signature_.layout.num_rows();
  payload["fingerprint"] = Hex(signature_.fingerprint);
  Json elements = Json::array();
  for (const auto& rows : active_sets_) elements.push_back({{"rows", rows}});
  payload["elements"] = std::move(elements);
  Json transitions = Json::array();
  for (int from = -1; from < size(); ++from) {
    for (const auto& [to, c] : rows_[static_cast<std::size_t>(from + 1)]) {
      transitions.push_back({from, to, c});
    }
  }
  payload["transitions"] = std::move(transitions);
  Json successors = Json::array();
  for (int i = 0; i < size(); ++i) successors.push_back(Successors(i));
  payload["successors"] = std::move(successors);
  payload["stats"] = {{"branches", stats_.branches},
                      {"steps", stats_.steps},
                      {"qp_solves", stats_.qp_solves},
                      {"runs", stats_.runs},
                      {"infeasible_steps", stats_.infeasible_steps},
                      {"truncated_branches", stats_.truncated_branches},
                      {"seconds", stats_.seconds}};
  Json growth = Json::array();
  for (const auto& [b, n] : stats_.growth) growth.push_back({b, n});
  payload["growth"] = std::move(growth);
  table_file::Write(path, kFormat, std::move(payload));
}

ExplicitDatabase ExplicitDatabase::Load(const std::string& path) {
  using table_file::Json;
  const table_file::Reader file(path, kFormat);
  const Json& p = file.payload();
  const Json& model = file.Object(p, "model", "payload");
  const Json& cons = file.Object(p, "constraints", "payload");
  ExplicitProblemSignature s;
  s.model_name = file.String(model, "name", "payload.model");
  s.state_size = static_cast<int>(file.Integer(model, "state_size", "payload.model", 1, 100000));
  s.input_size = static_cast<int>(file.Integer(model, "input_size", "payload.model", 1, 100000));
  s.horizon = static_cast<int>(file.Integer(p, "horizon", "payload", 1, 100000));
  s.layout.num_state_rows =
      static_cast<int>(file.Integer(cons, "state_rows", "payload.constraints", 0, 10000000));
  s.layout.num_variables =
      static_cast<int>(file.Integer(cons, "variables", "payload.constraints", 1, 10000000));
  if (file.Integer(cons, "rows", "payload.constraints", 0, INT_MAX) != s.layout.num_rows()) {
    file.Refuse("payload.constraints.rows is not 2 (state_rows + variables)");
  }
  const std::string fp = file.String(p, "fingerprint", "payload");
  if (fp.size() != 16 || fp.find_first_not_of("0123456789abcdef") != std::string::npos) {
    file.Refuse("payload.fingerprint: expected 16 hex digits");
  }
  s.fingerprint = std::stoull(fp, nullptr, 16);
  ExplicitDatabase db(s);

  const Json& elements = file.Elements(INT_MAX, "the database size");
  for (std::size_t i = 0; i < elements.size(); ++i) {
    const std::string field = "payload.elements[" + std::to_string(i) + "]";
    const std::vector<int> rows = file.IntegerList(elements[i], "rows", field, 0, INT_MAX);
    const std::string bad = s.layout.Check(rows);
    if (!bad.empty()) file.Refuse(field + ".rows: " + bad);
    if (db.Find(rows) >= 0) file.Refuse(field + " duplicates an earlier element");
    db.Add(rows);
  }
  const Json& tr = file.Member(p, "transitions", "payload");
  if (!tr.is_array()) file.Refuse("payload.transitions: expected an array");
  std::vector<std::vector<char>> seen;
  for (std::size_t i = 0; i < tr.size(); ++i) {
    const Json& t = tr[i];
    const std::string field = "payload.transitions[" + std::to_string(i) + "]";
    if (!t.is_array() || t.size() != 3 || !t[0].is_number_integer() || !t[1].is_number_integer() ||
        !t[2].is_number_integer()) {
      file.Refuse(field + ": expected [from, to, count] integers");
    }
    const long long from = t[0].get<long long>(), to = t[1].get<long long>();
    const long long c = t[2].get<long long>();
    if (from < -1 || from >= db.size() || to < 0 || to >= db.size() || c < 1 || c > LONG_MAX / 4) {
      file.Refuse(field + ": out of range");
    }
    if (db.transitions(static_cast<int>(from), static_cast<int>(to)) != 0) {
      file.Refuse(field + " repeats a transition");
    }
    db.CountTransition(static_cast<int>(from), static_cast<int>(to), static_cast<long>(c));
  }
  const Json& succ = file.Member(p, "successors", "payload");
  if (!succ.is_array() || succ.size() != static_cast<std::size_t>(db.size())) {
    file.Refuse("payload.successors: expected one list per element");
  }
  for (int i = 0; i < db.size(); ++i) {
    const Json& l = succ[static_cast<std::size_t>(i)];
    std::vector<int> got;
    if (l.is_array()) {
      for (const Json& v : l) got.push_back(v.is_number_integer() ? v.get<int>() : -2);
    }
    if (got != db.Successors(i)) {
      file.Refuse("payload.successors[" + std::to_string(i) +
                  "] does not follow from the transitions");
    }
  }
  const Json& st = file.Object(p, "stats", "payload");
  ExplicitBuildStats& bs = db.stats_;
  bs.branches = static_cast<long>(file.Integer(st, "branches", "payload.stats", 0, LONG_MAX));
  bs.steps = static_cast<long>(file.Integer(st, "steps", "payload.stats", 0, LONG_MAX));
  bs.qp_solves = static_cast<long>(file.Integer(st, "qp_solves", "payload.stats", 0, LONG_MAX));
  bs.infeasible_steps =
      static_cast<long>(file.Integer(st, "infeasible_steps", "payload.stats", 0, LONG_MAX));
  if (st.contains("truncated_branches")) {  // absent from files written before it was counted
    bs.truncated_branches =
        static_cast<long>(file.Integer(st, "truncated_branches", "payload.stats", 0, LONG_MAX));
  }
  bs.runs = static_cast<int>(file.Integer(st, "runs", "payload.stats", 1, INT_MAX));
  bs.seconds = file.Finite(st, "seconds", "payload.stats");
  const Json& g = file.Member(p, "growth", "payload");
  if (!g.is_array()) file.Refuse("payload.growth: expected an array");
  for (const Json& e : g) {
    if (!e.is_array() || e.size() != 2 || !e[0].is_number_integer() || !e[1].is_number_integer()) {
      file.Refuse("payload.growth: expected [branch, size] integer pairs");
    }
    bs.growth.emplace_back(e[0].get<long>(), e[1].get<int>());
  }
  return db;
}

}  // namespace epc
