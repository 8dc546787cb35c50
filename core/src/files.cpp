#include "canomap/core/files.hpp"

#include <fcntl.h>
#include <signal.h>
#include <openssl/evp.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstring>

#include <fstream>
#include <random>
#include <sstream>

#include "canomap/core/error.hpp"

namespace canomap {

namespace fs = std::filesystem;

namespace {
const std::string& hostTag() {
  static const std::string host = [] {
    char name[256] = {0};
    std::string h = ::gethostname(name, sizeof name - 1) == 0 && name[0] ? std::string(name) : std::string("host");
    for (char& c : h)
      if (c == '/' || c == ' ') c = '_';
    return h.substr(0, 64);
  }();
  return host;
}
}  // namespace

const std::string& processTag() {
  // PIDs alone repeat across hosts writing one shared folder (shards of `generate` on a
  // cluster's NFS or Lustre), hence the host name.
  static const std::string tag = hostTag() + "-" + std::to_string(::getpid());
  return tag;
}

bool isDeadProcessTag(const std::string& tag) {
  const std::string& host = hostTag();
  if (tag.size() <= host.size() + 1 || tag.compare(0, host.size(), host) != 0 || tag[host.size()] != '-') return false;
  const std::string pid_text = tag.substr(host.size() + 1);
  if (pid_text.empty() || pid_text.size() > 9 || pid_text.find_first_not_of("0123456789") != std::string::npos) return false;
  const pid_t pid = pid_t(std::stol(pid_text));
  if (pid <= 0 || pid == ::getpid()) return false;
  // A PID since reused by a live process keeps the folder: only ESRCH says the process is gone.
  return ::kill(pid, 0) != 0 && errno == ESRCH;
}

fs::path temporaryPathFor(const fs::path& path) {
  thread_local std::mt19937_64 rng(std::random_device{}() ^ (uint64_t(::getpid()) << 32) ^
                                   uint64_t(std::chrono::steady_clock::now().time_since_epoch().count()));
  char random_part[17];
  std::snprintf(random_part, sizeof random_part, "%016llx", static_cast<unsigned long long>(rng()));
  return path.parent_path() / (".tmp-" + processTag() + "-" + random_part + "-" + path.filename().string());
}

void writeFileAtomic(const fs::path& path, const std::string& contents, bool durable) {
  const fs::path tmp = temporaryPathFor(path);
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) throw Error("cannot write " + tmp.string() + ": " + std::strerror(errno));
  size_t done = 0;
  while (done < contents.size()) {
    const ssize_t n = ::write(fd, contents.data() + done, contents.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) break;
    done += size_t(n);
  }
  // A file that marks completion must be on disk before its name says so.
  const bool ok = done == contents.size() && (!durable || ::fsync(fd) == 0);
  const int saved = errno;
  ::close(fd);
  if (!ok) {
    std::error_code ec;
    fs::remove(tmp, ec);
    throw Error("write failed (disk full?): " + path.string() + ": " + std::strerror(saved));
  }
  fs::rename(tmp, path);
}

std::string readFile(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path, "", fs::exists(path) ? "cannot be read" : "does not exist");
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::string sha256File(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path, "", "cannot be read");
  EVP_MD_CTX* ctx = EVP_MD_CTX_new();
  EVP_DigestInit_ex(ctx, EVP_sha256(), nullptr);
  std::vector<char> buffer(1 << 20);
  while (in) {
    in.read(buffer.data(), static_cast<std::streamsize>(buffer.size()));
    if (in.gcount() > 0) EVP_DigestUpdate(ctx, buffer.data(), static_cast<size_t>(in.gcount()));
  }
  unsigned char digest[EVP_MAX_MD_SIZE];
  unsigned int len = 0;
  EVP_DigestFinal_ex(ctx, digest, &len);
  EVP_MD_CTX_free(ctx);
  static const char* hex = "0123456789abcdef";
  std::string s;
  for (unsigned int i = 0; i < len; ++i) {
    s += hex[digest[i] >> 4];
    s += hex[digest[i] & 15];
  }
  return s;
}

}  // namespace canomap
