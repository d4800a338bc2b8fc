// The fast path's transfer-function tables.
#include "render/derived/fast_tables.h"

#include <cmath>
#include <limits>

namespace nyqvol {

FastTables::FastTables(const TransferFunction& tf, double stepVoxels) {
  const auto& points = tf.points();
  const double lo = points.front().value, hi = points.back().value;
  const int n = kFastTableEntries;
  const double h = hi > lo ? (hi - lo) / double(n - 1) : 0.0;
  mLo = float(lo);
  mScale = h > 0.0 ? float(1.0 / h) : 0.0f;
  mLast = float(n - 1);
  mColourTau.resize(std::size_t(n));
  if (stepVoxels > 0.0) mStep.resize(std::size_t(n));
  mNonzeroBefore.resize(std::size_t(n) + 1, 0);
  for (int i = 0; i < n; ++i) {
    // The last entry is the last point exactly (constant beyond).
    const double v = i == n - 1 ? hi : lo + double(i) * h;
    const TfSampleD s = tf.evaluateDouble(v);
    mColourTau[std::size_t(i)] = glm::vec4(glm::vec3(s.color), float(s.extinction));
    if (stepVoxels > 0.0) {
      const double alpha = -std::expm1(-s.extinction * stepVoxels);
      mStep[std::size_t(i)] = glm::vec4(glm::vec3(s.color * alpha), float(alpha));
    }
    mNonzeroBefore[std::size_t(i) + 1] = mNonzeroBefore[std::size_t(i)] + (float(s.extinction) > 0.0f ? 1u : 0u);
  }
}

bool FastTables::zeroOver(float lo, float hi) const {
  const float a = position(lo), b = position(hi);
  const std::size_t first = std::size_t(std::min(a, b));
  // lerp at u in [i, i + 1] is t[i] + f (t[i+1] - t[i]): exactly t[i] at f = 0, so the entries
  // that matter for u in [a, b] are floor(a) .. ceil(b).
  const std::size_t last = std::min(std::size_t(std::ceil(std::max(a, b))), mColourTau.size() - 1);
  return mNonzeroBefore[last + 1] == mNonzeroBefore[first];
}

}  // namespace nyqvol
