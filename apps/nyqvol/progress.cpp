#include "progress.h"

#include <cstdio>

#include <unistd.h>

namespace nyqvol::app {

using Clock = std::chrono::steady_clock;

ProgressBar::ProgressBar(std::string label)
    : mLabel(std::move(label)), mEnabled(::isatty(STDERR_FILENO) == 1), mStart(Clock::now()), mLastDraw(mStart) {}

ProgressBar::~ProgressBar() { finish(); }

void ProgressBar::update(std::size_t done, std::size_t total) {
  if (!mEnabled || total == 0) return;
  std::unique_lock<std::mutex> lock(mMutex, std::try_to_lock);
  if (!lock.owns_lock()) return;
  const auto now = Clock::now();
  if (now - mStart < std::chrono::seconds(1)) return;
  if (mDrawn && now - mLastDraw < std::chrono::milliseconds(100) && done != total) return;
  mLastDraw = now;
  mDrawn = true;
  constexpr int kWidth = 40;
  const double fraction = double(done) / double(total);
  const int filled = int(fraction * kWidth);
  const double elapsed = std::chrono::duration<double>(now - mStart).count();
  const double eta = fraction > 0.0 ? elapsed * (1.0 - fraction) / fraction : 0.0;
  std::fprintf(stderr, "\r%s [%-*s] %3d%%  %.1fs elapsed, ~%.1fs left ", mLabel.c_str(), kWidth,
               std::string(std::size_t(filled), '#').c_str(), int(fraction * 100.0), elapsed, eta);
  std::fflush(stderr);
}

void ProgressBar::finish() {
  std::lock_guard<std::mutex> lock(mMutex);
  if (mDrawn) std::fputc('\n', stderr);
  mDrawn = false;
  mEnabled = false;
}

}  // namespace nyqvol::app
