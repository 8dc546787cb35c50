#include "blender_worker.hpp"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <regex>
#include <vector>

extern char** environ;

namespace canomap::generator {

namespace fs = std::filesystem;

namespace {

// A pipe whose ends are above fd 4 and close-on-exec, so that dup2 onto 3 and 4 in the child
// always makes fresh (inheritable) descriptors.
void highPipe(int fds[2]) {
  int raw[2];
  // Close-on-exec from the start (pipe2): another thread's posix_spawn between a pipe() and an
  // fcntl() would inherit the ends.
  if (::pipe2(raw, O_CLOEXEC) != 0) throw Error(std::string("pipe2: ") + std::strerror(errno));
  for (int i = 0; i < 2; ++i) {
    fds[i] = ::fcntl(raw[i], F_DUPFD_CLOEXEC, 10);
    ::close(raw[i]);
    if (fds[i] < 0) throw Error(std::string("fcntl: ") + std::strerror(errno));
  }
}

std::string waitStatusText(int status) {
  if (WIFSIGNALED(status)) return "was killed by signal " + std::to_string(WTERMSIG(status)) + " (" + strsignal(WTERMSIG(status)) + ")";
  if (WIFEXITED(status)) return "exited with code " + std::to_string(WEXITSTATUS(status));
  return "stopped";
}

}  // namespace

std::string checkBlender(const fs::path& blender) {
  int out[2];
  highPipe(out);
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_adddup2(&actions, out[1], 1);
  posix_spawn_file_actions_addopen(&actions, 2, "/dev/null", O_WRONLY, 0);
  const std::string exe = blender.string();
  std::vector<char*> argv{const_cast<char*>(exe.c_str()), const_cast<char*>("--version"), nullptr};
  pid_t pid = -1;
  const int rc = posix_spawnp(&pid, exe.c_str(), &actions, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  ::close(out[1]);
  if (rc != 0) {
    ::close(out[0]);
    throw Error("Blender not found (" + exe + ": " + std::strerror(rc) +
                "): install it with scripts/install-deps.sh (Debian package blender) or pass --blender PATH");
  }
  std::string text;
  char buf[4096];
  ssize_t n;
  while ((n = ::read(out[0], buf, sizeof buf)) > 0) text.append(buf, size_t(n));
  ::close(out[0]);
  int status = 0;
  ::waitpid(pid, &status, 0);
  std::smatch m;
  if (!std::regex_search(text, m, std::regex(R"(Blender (\d+)\.(\d+)(?:\.(\d+))?)")))
    throw Error(exe + " --version did not print a Blender version (" + waitStatusText(status) + ")");
  const int major = std::stoi(m[1]), minor = std::stoi(m[2]);
  if (major < 3) throw Error(exe + " is Blender " + m[0].str().substr(8) + "; canomap needs Blender 3.0 or newer (tested with 3.4)");
  return std::to_string(major) + "." + std::to_string(minor) + (m[3].matched ? "." + m[3].str() : "");
}

BlenderWorker::BlenderWorker(fs::path blender, fs::path script, fs::path log_file)
    : blender_(std::move(blender)), script_(std::move(script)), log_file_(std::move(log_file)) {}

BlenderWorker::~BlenderWorker() {
  try {
    stop();
  } catch (...) {
  }
}

void BlenderWorker::start() {
  if (running()) return;
  ::signal(SIGPIPE, SIG_IGN);  // a dead worker must be an error reply, not a dead driver
  int to[2], from[2];
  highPipe(to);
  highPipe(from);
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_adddup2(&actions, to[0], 3);
  posix_spawn_file_actions_adddup2(&actions, from[1], 4);
  const std::string log = log_file_.string();
  posix_spawn_file_actions_addopen(&actions, 1, log.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
  posix_spawn_file_actions_adddup2(&actions, 1, 2);
  posix_spawn_file_actions_addopen(&actions, 0, "/dev/null", O_RDONLY, 0);
  const std::string exe = blender_.string(), script = script_.string();
  std::vector<std::string> args{exe, "-b", "--factory-startup", "-noaudio", "-P", script, "--", "--in-fd", "3", "--out-fd", "4"};
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  // Blender and the script put their temporary files (Blender's blender_XXXX session folder,
  // the compositor's passes) under TMPDIR; a private one per worker is removed when the worker
  // ends, also after SIGKILL, which skips Blender's own clean-up.
  const char* tmp_base = std::getenv("TMPDIR");
  std::string tmp_template = (fs::path(tmp_base && *tmp_base ? tmp_base : "/tmp") / "canomap-worker-XXXXXX").string();
  if (!::mkdtemp(tmp_template.data())) {
    ::close(to[0]), ::close(to[1]), ::close(from[0]), ::close(from[1]);
    posix_spawn_file_actions_destroy(&actions);
    throw Error("cannot create a temporary folder " + tmp_template + ": " + std::strerror(errno));
  }
  temp_dir_ = tmp_template;
  // Blender runs its own Python: a user's PYTHONHOME/PYTHONPATH (pyenv, conda) would break it.
  std::vector<std::string> env_strings;
  for (char** e = environ; *e; ++e) {
    const std::string entry = *e;
    if (entry.rfind("PYTHONHOME=", 0) == 0 || entry.rfind("PYTHONPATH=", 0) == 0 || entry.rfind("PYTHONSTARTUP=", 0) == 0) continue;
    if (entry.rfind("TMPDIR=", 0) == 0) continue;
    env_strings.push_back(entry);
  }
  env_strings.push_back("TMPDIR=" + temp_dir_.string());
  std::vector<char*> envp;
  for (auto& e : env_strings) envp.push_back(e.data());
  envp.push_back(nullptr);
  const int rc = posix_spawnp(&pid_, exe.c_str(), &actions, nullptr, argv.data(), envp.data());
  posix_spawn_file_actions_destroy(&actions);
  ::close(to[0]);
  ::close(from[1]);
  if (rc != 0) {
    ::close(to[1]);
    ::close(from[0]);
    pid_ = -1;
    removeTempDir();
    throw Error("cannot start " + exe + ": " + std::strerror(rc));
  }
  to_worker_ = to[1];
  from_worker_ = from[0];
  buffer_.clear();
  frames_ = 0;
  request({{"cmd", "hello"}}, 120.0);
}

void BlenderWorker::kill() {
  if (pid_ > 0) {
    ::kill(pid_, SIGKILL);
    int status = 0;
    ::waitpid(pid_, &status, 0);
  }
  pid_ = -1;
  if (to_worker_ >= 0) ::close(to_worker_);
  if (from_worker_ >= 0) ::close(from_worker_);
  to_worker_ = from_worker_ = -1;
  removeTempDir();
}

void BlenderWorker::removeTempDir() {
  if (temp_dir_.empty()) return;
  std::error_code ec;  // best effort: a leftover temporary folder must not fail a render
  fs::remove_all(temp_dir_, ec);
  temp_dir_.clear();
}

void BlenderWorker::stop() {
  if (!running()) return;
  try {
    request({{"cmd", "quit"}}, 10.0);
  } catch (const std::exception&) {
  }
  // Give it a moment to exit on its own, then make sure.
  for (int i = 0; i < 50; ++i) {
    int status = 0;
    if (::waitpid(pid_, &status, WNOHANG) == pid_) {
      pid_ = -1;
      break;
    }
    ::usleep(20000);
  }
  kill();
}

std::string BlenderWorker::readLine(double timeout_s) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  for (;;) {
    const size_t nl = buffer_.find('\n');
    if (nl != std::string::npos) {
      std::string line = buffer_.substr(0, nl);
      buffer_.erase(0, nl + 1);
      return line;
    }
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now()).count();
    if (left <= 0) {
      const pid_t pid = pid_;
      kill();
      throw WorkerFailure("Blender worker " + std::to_string(pid) + " gave no reply within " + std::to_string(int(timeout_s)) +
                          " s and was killed (log: " + log_file_.string() + ")");
    }
    pollfd p{from_worker_, POLLIN, 0};
    const int r = ::poll(&p, 1, int(std::min<long long>(left, 1000)));
    if (r < 0 && errno == EINTR) continue;
    if (r <= 0) continue;
    char buf[65536];
    const ssize_t n = ::read(from_worker_, buf, sizeof buf);
    if (n > 0) {
      buffer_.append(buf, size_t(n));
      continue;
    }
    if (n < 0 && errno == EINTR) continue;
    // EOF: the worker is gone.
    int status = 0;
    const pid_t pid = pid_;
    ::waitpid(pid_, &status, 0);
    pid_ = -1;
    kill();
    throw WorkerFailure("Blender worker " + std::to_string(pid) + " " + waitStatusText(status) + " (log: " + log_file_.string() + ")");
  }
}

nlohmann::json BlenderWorker::request(const nlohmann::json& message, double timeout_s) {
  if (!running()) throw WorkerFailure("Blender worker is not running");
  const std::string line = message.dump() + "\n";
  size_t sent = 0;
  while (sent < line.size()) {
    const ssize_t n = ::write(to_worker_, line.data() + sent, line.size() - sent);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      const pid_t pid = pid_;
      kill();
      throw WorkerFailure("cannot talk to Blender worker " + std::to_string(pid) + ": " + std::strerror(errno));
    }
    sent += size_t(n);
  }
  const std::string reply_line = readLine(timeout_s);
  nlohmann::json reply;
  try {
    reply = nlohmann::json::parse(reply_line);
  } catch (const nlohmann::json::exception&) {
    kill();
    throw WorkerFailure("Blender worker sent a malformed reply: " + reply_line.substr(0, 200));
  }
  if (!reply.value("ok", false)) throw Error("Blender worker: " + reply.value("error", std::string("failed")) + "\n" + reply.value("traceback", std::string()));
  if (message.value("cmd", "") == "render") ++frames_;
  return reply;
}

}  // namespace canomap::generator
