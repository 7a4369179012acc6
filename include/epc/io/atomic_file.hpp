#pragma once
/// @file
/// Writing files so that readers never see a half-written one: write to a temporary file beside
/// the target, flush and fsync it, rename it over the target (rename is atomic on POSIX file
/// systems), then fsync the folder so that the rename itself survives a crash.
///
/// The temporary is `<target>.tmp.<pid>` (or `<target>.tmp.<pid>.<k>` if that name is taken),
/// created with O_CREAT | O_EXCL | O_NOFOLLOW: a file or symlink planted under that name is never
/// opened, followed or overwritten. Temporaries `<target>.tmp.<pid>[.<k>]` left by processes that
/// no longer exist (a crash, a kill -9) are removed before writing.

#include <functional>
#include <ostream>
#include <string>

namespace epc {

/// Checks, before any work whose result goes to `path`, that the file can be written there: an
/// existing `path` must be a regular file (a symbolic link, device node, folder or pipe is
/// refused, never replaced or followed) and the nearest existing folder on the way must be a
/// writable folder. Also removes the temporaries of `path` left by processes that no longer
/// exist, so a killed run leaves none behind even when no later write of the file comes.
/// @throws std::runtime_error naming `path` and the reason.
void CheckWritableTarget(const std::string& path);

/// Calls `write` with a stream to a temporary file and renames it to `path` on success.
/// Creates missing parent directories. Refuses a target that is not a regular file
/// (CheckWritableTarget).
/// @throws std::runtime_error naming `path`, the step that failed and the system's reason (e.g.
///   "cannot write /x/db.json.tmp.42: No space left on device"); the target is left untouched
///   then, except when only the final fsync of the folder fails (the message says so).
///   Exceptions thrown by `write` propagate (after the temporary is removed).
void WriteFileAtomically(const std::string& path, const std::function<void(std::ostream&)>& write);

}  // namespace epc
