// A progress bar on stderr with count, rate and ETA. Thread-safe; redraws at most 5 times a
// second on a terminal and prints a line every 10% otherwise (logs stay short).
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <mutex>
#include <string>

namespace canomap {

class ProgressBar {
 public:
  ProgressBar(std::string label, int64_t total, std::string unit, bool enabled = true);
  ~ProgressBar();
  void advance(int64_t n = 1);
  void finish();  // prints the final line (idempotent)
  // Work that stops at a wall-time budget as well (train --minutes): the bar shows the larger of
  // the two fractions and the ETA the sooner end.
  void setTimeBudget(double seconds) { time_budget_s_ = seconds; }

 private:
  void draw(bool final_line);
  double fraction(int64_t done, double elapsed_s) const;
  std::string label_, unit_;
  int64_t total_;
  bool enabled_, tty_, finished_ = false;
  std::atomic<int64_t> done_{0};
  int last_decile_ = -1;
  double time_budget_s_ = 0;
  std::chrono::steady_clock::time_point start_, last_draw_;
  std::mutex mutex_;
};

// Ctrl-C handling: the first SIGINT/SIGTERM sets a flag that long loops poll; a second one
// kills the process as usual.
void installInterruptHandler();
bool interruptRequested();
void throwIfInterrupted();  // throws canomap::Interrupted

}  // namespace canomap
