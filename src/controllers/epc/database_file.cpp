// Database files of Epc (--db-in / --db-out).
//
// Layout (JSON, framed and read by src/io/table_file.hpp, shared with the NPE table):
// {"format": "epc-experience-database", "version": 1, "checksum": "fnv1a64:<16 hex digits>",
//  "payload": {"model", "horizon", "constraints": {"rows", "state_rows", "variables",
//  "bounded_states"}, "elements": [{"rows", "importance", "created", "hits", "last_hit"}]}}.
// Everything is parsed and checked into local storage before the live database is touched, so a
// bad file never half-loads.

#include <climits>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

#include "../../io/table_file.hpp"
#include "epc/controllers/epc/epc.hpp"

namespace epc {
namespace {

const table_file::Format kFormat{"database file", "an EPC database", "epc-experience-database", 1};

struct LoadedElement {
  std::vector<int> rows;
  double importance = 0.0, created = 0.0, last_hit = 0.0;
  long hits = 0;
};

}  // namespace

void Epc::SaveDatabase(const std::string& path) const {
  using table_file::Json;
  Json payload;
  table_file::PutHeader(
      {setup_.model_name, state_size(), input_size(), setup_.problem.horizon,
       layout_.num_state_rows, layout_.num_variables, setup_.problem.bounded_states},
      &payload);
  payload["constraints"]["rows"] = layout_.num_rows();
  Json elements = Json::array();
  for (int slot : database_.order()) {
    const ExperienceElement& e = database_.element(slot);
    elements.push_back({{"rows", e.rows},
                        {"importance", e.importance},
                        {"created", e.created},
                        {"hits", e.hits},
                        {"last_hit", e.last_hit}});
  }
  payload["elements"] = std::move(elements);
  table_file::Write(path, kFormat, std::move(payload));
}

void Epc::LoadDatabase(const std::string& path) {
  using table_file::Json;
  const table_file::Reader file(path, kFormat);
  file.CheckHeader({setup_.model_name, state_size(), input_size(), setup_.problem.horizon,
                    layout_.num_state_rows, layout_.num_variables, setup_.problem.bounded_states});
  const long long rows = file.Integer(file.Object(file.payload(), "constraints", "payload"), "rows",
                                      "payload.constraints", 0, INT_MAX);
  if (rows != layout_.num_rows()) {
    file.Refuse("constraint layout mismatch: expected " + std::to_string(layout_.num_rows()) +
                " one-sided rows, file has " + std::to_string(rows));
  }
  const Json& elements = file.Elements(database_.capacity(), "EpcSettings.max_table_size");
  std::vector<LoadedElement> loaded;
  loaded.reserve(elements.size());
  std::map<std::vector<int>, std::size_t> first_of;  // active set -> index of its element
  for (std::size_t i = 0; i < elements.size(); ++i) {
    const Json& e = elements[i];
    const std::string field = "payload.elements[" + std::to_string(i) + "]";
    LoadedElement le;
    le.rows = file.IntegerList(e, "rows", field, 0, INT_MAX);
    const std::string bad = layout_.Check(le.rows);
    if (!bad.empty()) file.Refuse(field + ".rows: " + bad);
    le.importance = file.Finite(e, "importance", field);
    le.created = file.Finite(e, "created", field);
    le.hits = static_cast<long>(file.Integer(e, "hits", field, 0, LONG_MAX));
    le.last_hit = file.Finite(e, "last_hit", field);
    const auto [earlier, unique] = first_of.emplace(le.rows, i);
    if (!unique) {
      file.Refuse(field + " duplicates element " + std::to_string(earlier->second) +
                  " (the same active set)");
    }
    loaded.push_back(std::move(le));
  }

  // Commit: least important first, so that the front of the order is the file's first element.
  database_.Clear();
  successors_.Clear();
  for (auto it = loaded.rbegin(); it != loaded.rend(); ++it) {
    const InsertResult r = database_.Insert(it->rows, it->importance);
    ExperienceElement& e = database_.mutable_element(r.slot);
    e.created = it->created;
    e.hits = it->hits;
    e.last_hit = it->last_hit;
    if (laws_current()) query_.ComputeLaw(&e);
  }
  // The shifted candidate's source is the most important element at its importance (the last
  // hit or insertion), so that a loaded database continues as the saved one would.
  has_shift_source_ = false;
  if (database_.size() > 0) {
    const ExperienceElement& front = database_.element(database_.order()[0]);
    SetShiftSource(front.rows, front.importance);
  }
}

}  // namespace epc
