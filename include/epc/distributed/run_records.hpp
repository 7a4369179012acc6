#pragma once
/// @file
/// A scenario run as ranks exchange it and as `epc reproduce --resume` finds it again: the
/// RunReport in bytes (bytes.hpp), and the record file a finished run leaves in its output folder,
/// keyed by what decides the run (the scenario file's content, variant, seed, overrides, input
/// database), so that a rerun redoes only the runs whose record is missing or stale.

#include <optional>
#include <string>

#include "epc/runner/scenario_runner.hpp"

namespace epc::distributed {

/// The RunReport in bytes, and back. @throws std::runtime_error for malformed bytes.
std::string EncodeRunReport(const RunReport& report);
RunReport DecodeRunReport(const std::string& bytes);

/// What decides the run of `scenario_path` with `options` (64-bit FNV-1a of the file's content,
/// variant, seed, overrides and db_in, as text).
std::string RunKey(const std::string& scenario_path, const RunOptions& options);

/// The record file of a run: `<out_dir>/reproduce_run.bin`.
std::string RunRecordPath(const RunOptions& options);
/// Writes the record (atomically) after a successful run.
void WriteRunRecord(const std::string& key, const RunOptions& options, const RunReport& report);
/// The recorded report when the record exists and its key is `key`.
std::optional<RunReport> ReadRunRecord(const std::string& key, const RunOptions& options);

}  // namespace epc::distributed
