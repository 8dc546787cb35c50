// A persistent headless Blender process speaking scenes/blender/worker.py's line-JSON protocol
// on its fds 3 (requests) and 4 (replies); its stdout and stderr go to a log file.
#pragma once

#include <sys/types.h>

#include <filesystem>
#include <string>

#include <nlohmann/json.hpp>

#include "canomap/core/error.hpp"

namespace canomap::generator {

// The worker died, hung past its timeout, or answered garbage: the caller restarts it and retries.
class WorkerFailure : public Error {
 public:
  using Error::Error;
};

// Runs `blender --version`; returns e.g. "3.4.1". Throws Error with a clear message when Blender
// is missing or older than 3.0.
std::string checkBlender(const std::filesystem::path& blender);

class BlenderWorker {
 public:
  BlenderWorker(std::filesystem::path blender, std::filesystem::path script, std::filesystem::path log_file);
  ~BlenderWorker();
  BlenderWorker(const BlenderWorker&) = delete;
  BlenderWorker& operator=(const BlenderWorker&) = delete;

  void start();  // spawns Blender (no shell) and waits for its hello
  void stop();   // asks it to quit, then kills it if it does not
  bool running() const { return pid_ > 0; }
  pid_t pid() const { return pid_; }
  // Sends one request and waits up to `timeout_s` for its reply; a reply with ok = false throws
  // Error (the frame is bad), a dead or silent worker throws WorkerFailure (and is killed).
  nlohmann::json request(const nlohmann::json& message, double timeout_s);
  int framesSinceStart() const { return frames_; }

 private:
  void kill();
  std::string readLine(double timeout_s);
  void removeTempDir();
  std::filesystem::path blender_, script_, log_file_;
  std::filesystem::path temp_dir_;  // TMPDIR of the running worker
  pid_t pid_ = -1;
  int to_worker_ = -1, from_worker_ = -1;
  std::string buffer_;
  int frames_ = 0;
};

}  // namespace canomap::generator
