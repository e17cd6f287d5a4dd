#pragma once
// A progress line on stderr: "label  epoch 3/50  step 120/400  loss 0.0123  ETA 1m20s".
// On a terminal it rewrites one line in place (at most 10 times a second); when stderr is not a
// terminal it prints one line per call to finish_line() (one per epoch); under quiet it prints nothing.
#include <chrono>
#include <cstdio>
#include <string>
#include <unistd.h>

namespace mg {

class Progress {
 public:
  explicit Progress(std::string label, bool quiet = false)
      : label_(std::move(label)),
        quiet_(quiet),
        tty_(isatty(fileno(stderr)) != 0),
        start_(Clock::now()),
        last_(start_ - std::chrono::seconds(1)) {}

  // fraction_done in [0, 1] of the whole job (for the ETA); text is the middle of the line.
  void update(double fraction_done, const std::string& text) {
    last_text_ = text;
    fraction_ = fraction_done;
    if (quiet_ || !tty_) return;
    auto now = Clock::now();
    if (now - last_ < std::chrono::milliseconds(100)) return;
    last_ = now;
    std::fprintf(stderr, "\r\033[K%s  %s  ETA %s", label_.c_str(), text.c_str(), eta(now).c_str());
    std::fflush(stderr);
  }

  // Ends a unit of work (an epoch): a terminal keeps the final line, a log gets exactly one line.
  void finish_line(const std::string& text) {
    if (quiet_) return;
    auto now = Clock::now();
    std::fprintf(stderr, "%s%s  %s  elapsed %s  ETA %s\n", tty_ ? "\r\033[K" : "", label_.c_str(), text.c_str(),
                 format_seconds(seconds(now)).c_str(), eta(now).c_str());
    std::fflush(stderr);
  }

  double seconds() const { return seconds(Clock::now()); }

  static std::string format_seconds(double s) {
    char b[32];
    if (s < 60) std::snprintf(b, sizeof b, "%.1fs", s);
    else if (s < 3600) std::snprintf(b, sizeof b, "%dm%02ds", int(s) / 60, int(s) % 60);
    else std::snprintf(b, sizeof b, "%dh%02dm", int(s) / 3600, (int(s) % 3600) / 60);
    return b;
  }

 private:
  using Clock = std::chrono::steady_clock;
  double seconds(Clock::time_point t) const { return std::chrono::duration<double>(t - start_).count(); }
  std::string eta(Clock::time_point now) const {
    if (fraction_ <= 0) return "?";
    return format_seconds(seconds(now) * (1 - fraction_) / fraction_);
  }
  std::string label_, last_text_;
  bool quiet_, tty_;
  double fraction_ = 0;
  Clock::time_point start_, last_;
};

}  // namespace mg
