#include "canomap/core/progress.hpp"

#include <unistd.h>

#include <algorithm>
#include <csignal>
#include <cstdio>

#include "canomap/core/error.hpp"

namespace canomap {

namespace {
std::string formatDuration(double s) {
  if (!(s >= 0) || s > 1e7) return "--";
  const long t = static_cast<long>(s + 0.5);
  char buf[32];
  if (t >= 3600) std::snprintf(buf, sizeof buf, "%ldh%02ldm", t / 3600, (t / 60) % 60);
  else if (t >= 60) std::snprintf(buf, sizeof buf, "%ldm%02lds", t / 60, t % 60);
  else std::snprintf(buf, sizeof buf, "%lds", t);
  return buf;
}

volatile std::sig_atomic_t g_interrupt_requested = 0;  // the only global: a signal handler needs it

extern "C" void onInterrupt(int sig) {
  if (g_interrupt_requested) {  // second Ctrl-C: die as usual
    std::signal(sig, SIG_DFL);
    std::raise(sig);
  }
  g_interrupt_requested = 1;
}
}  // namespace

ProgressBar::ProgressBar(std::string label, int64_t total, std::string unit, bool enabled)
    : label_(std::move(label)), unit_(std::move(unit)), total_(total), enabled_(enabled),
      tty_(::isatty(STDERR_FILENO) != 0), start_(std::chrono::steady_clock::now()), last_draw_(start_) {}

ProgressBar::~ProgressBar() {
  if (!finished_ && enabled_ && tty_) std::fputc('\n', stderr);
}

void ProgressBar::advance(int64_t n) {
  const int64_t done = done_.fetch_add(n) + n;
  if (!enabled_) return;
  std::unique_lock lock(mutex_, std::try_to_lock);
  if (!lock.owns_lock() || finished_) return;
  const auto now = std::chrono::steady_clock::now();
  if (tty_) {
    if (now - last_draw_ < std::chrono::milliseconds(200) && done < total_) return;
  } else {
    const int decile = static_cast<int>(10 * fraction(done, std::chrono::duration<double>(now - start_).count()));
    if (decile == last_decile_ || decile >= 10) return;
    last_decile_ = decile;
  }
  last_draw_ = now;
  draw(false);
}

void ProgressBar::finish() {
  std::lock_guard lock(mutex_);
  if (finished_ || !enabled_) {
    finished_ = true;
    return;
  }
  draw(true);
  finished_ = true;
}

double ProgressBar::fraction(int64_t done, double elapsed_s) const {
  double f = total_ > 0 ? std::min(1.0, double(done) / double(total_)) : 1.0;
  if (time_budget_s_ > 0) f = std::max(f, std::min(1.0, elapsed_s / time_budget_s_));
  return f;
}

void ProgressBar::draw(bool final_line) {
  const int64_t done = done_.load();
  const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  const double rate = elapsed > 0 ? done / elapsed : 0;
  double eta = rate > 0 ? (total_ - done) / rate : -1;
  if (time_budget_s_ > 0) eta = eta < 0 ? time_budget_s_ - elapsed : std::min(eta, time_budget_s_ - elapsed);
  const double fraction = this->fraction(done, elapsed);
  constexpr int width = 28;
  std::string bar(width, ' ');
  for (int i = 0; i < static_cast<int>(fraction * width + 0.5); ++i) bar[i] = '#';
  char line[256];
  std::snprintf(line, sizeof line, "%-12s [%s] %3d%% %lld/%lld %s  %.1f %s/s  %s %s", label_.c_str(), bar.c_str(),
                static_cast<int>(fraction * 100), static_cast<long long>(done), static_cast<long long>(total_),
                unit_.c_str(), rate, unit_.c_str(), final_line ? "took" : "ETA",
                formatDuration(final_line ? elapsed : eta).c_str());
  if (tty_) std::fprintf(stderr, "\r%s\x1b[K%s", line, final_line ? "\n" : "");
  else std::fprintf(stderr, "%s\n", line);
  std::fflush(stderr);
}

void installInterruptHandler() {
  std::signal(SIGINT, onInterrupt);
  std::signal(SIGTERM, onInterrupt);
}
bool interruptRequested() { return g_interrupt_requested != 0; }
void throwIfInterrupted() {
  if (interruptRequested()) throw Interrupted();
}

}  // namespace canomap
