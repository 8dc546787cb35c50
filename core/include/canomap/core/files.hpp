// Small file utilities: atomic writes, checksums.
#pragma once

#include <filesystem>
#include <string>

namespace canomap {

// Writes `contents` to `path` through a temporary file in the same folder and a rename,
// so that a crash never leaves a half-written file that looks whole.
// `durable`: fsync before the rename, for files whose presence marks work as complete.
void writeFileAtomic(const std::filesystem::path& path, const std::string& contents, bool durable = false);

// The path writes go to before they are renamed into place: unique across processes and hosts
// (host name, PID, a random part), so that shards on several machines can share a folder.
std::filesystem::path temporaryPathFor(const std::filesystem::path& path);

// "<host>-<pid>": names what belongs to this process in a folder other processes share.
const std::string& processTag();
// Whether a processTag() names a process of this host that no longer runs (what it left behind
// is then nobody's). Another host's tag is never stale: its PIDs cannot be checked from here.
bool isDeadProcessTag(const std::string& tag);

// Reads a whole file; throws InputError naming it when it cannot be read.
std::string readFile(const std::filesystem::path& path);

// Hex SHA-256 of a file's bytes (same as `sha256sum`).
std::string sha256File(const std::filesystem::path& path);

}  // namespace canomap
