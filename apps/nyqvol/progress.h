/// @file progress.h
/// A progress bar on stderr, shown only when stderr is a terminal and the work outlasts a second.
#pragma once

#include <chrono>
#include <cstddef>
#include <mutex>
#include <string>

namespace nyqvol::app {

class ProgressBar {
 public:
  explicit ProgressBar(std::string label);
  ~ProgressBar();
  /// Thread safe; callers that find the bar busy skip their update rather than wait.
  void update(std::size_t done, std::size_t total);
  /// Ends the bar's line if anything was drawn.
  void finish();

 private:
  std::string mLabel;
  bool mEnabled;
  bool mDrawn = false;
  std::chrono::steady_clock::time_point mStart;
  std::chrono::steady_clock::time_point mLastDraw;
  std::mutex mMutex;
};

}  // namespace nyqvol::app
