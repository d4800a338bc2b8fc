/// @file preintegration.h
/// Pre-integrated classification (Engel, Kraus, Ertl 2001; the paper's §4.2, eqs. 26–27): a table
/// of the colour and opacity of a ray segment of fixed length for every (front value, back value),
/// with f linear along the segment, computed from the full integral with self-attenuation.
#pragma once

#include <nyqvol/core/export.h>

#include <nyqvol/theory/transfer_function.h>

#include <glm/glm.hpp>

#include <cstddef>
#include <optional>
#include <vector>

namespace nyqvol {

/// Largest sub-step count of one entry. Why 4096: at the default q = 4 it binds only when a
/// segment spans more than 4096 dv = 512 periods of the transfer function's bandwidth (1/v_g),
/// i.e. a v_g of at least 1/8 of the largest an 8192-sample estimate can report (about 4096
/// periods over the range): a near-step function. It bounds the cost of an entry, so a 1024^2
/// table never takes more than 2^32 steps.
inline constexpr int kMaxPreintegrationSubSteps = 4096;
/// Largest table resolution per axis: 8192^2 entries of 16 bytes are 1 GiB, more than any
/// quantisation this project reads (16-bit data would want 65536^2 = 64 GiB, the paper's point).
inline constexpr int kMaxPreintegrationResolution = 8192;

/// How a table is built.
struct PreintegrationOptions {
  /// Entries per axis over the transfer function's value range (front and back values).
  int resolution = 256;
  /// Oversampling q of the value-domain integration step: dv = 1 / (2 q v_g) data units (§4.2:
  /// the step follows from the transfer function's bandwidth, not a fixed count).
  double oversampling = 4.0;
  /// v_g override (cycles per data unit); default transferFunctionBandwidth(tf).
  std::optional<double> tfBandwidth;
};

/// The table for one transfer function and one segment length.
/// @note Immutable after construction; thread safe.
class NYQVOL_API PreintegrationTable {
 public:
  /// Builds the table: entry (i, j) integrates eq. 27 for front value v_i and back value v_j
  /// (v_k = lo + k (hi - lo) / (resolution - 1) over the function's value range, [lo, hi] = the
  /// domain widened to hold all points) along a segment of segmentVoxels, f linear from front to
  /// back, with subStepsFor(v_i, v_j) = max(1, ceil(|v_j - v_i| / dv)) sub-steps (capped at
  /// kMaxPreintegrationSubSteps; 1 when v_g = 0), each at its midpoint value with the exact
  /// constant-segment formula. TBB-parallel over rows; deterministic (each entry depends on
  /// (i, j) alone, so the thread count does not change a bit).
  /// @throw std::invalid_argument for segmentVoxels <= 0 or not finite, resolution outside
  ///        [2, kMaxPreintegrationResolution], oversampling <= 0 or not finite, tfBandwidth < 0 or
  ///        not finite.
  PreintegrationTable(const TransferFunction& tf, double segmentVoxels, const PreintegrationOptions& options = {});

  /// Premultiplied colour (rgb) and opacity (a) of a segment from value `front` to `back`,
  /// bilinear between table entries; values outside the range are clamped (the transfer
  /// function is constant beyond its ends); NaN reads as the low end.
  glm::vec4 operator()(float front, float back) const;
  /// Whether every segment whose front and back values both lie in [lo, hi] reads opacity 0:
  /// the entries operator() interpolates for such values are all 0 (empty-space skipping takes a
  /// segment inside such a macro-cell as the table would, so skipping changes no bit).
  bool zeroOver(float lo, float hi) const;
  /// The stored entry for nodes (front, back), no interpolation.
  /// @throw std::invalid_argument for an index outside [0, resolution - 1].
  glm::vec4 entry(int front, int back) const;
  /// The data value v_k of node k. @throw std::invalid_argument for k outside [0, resolution - 1].
  double nodeValue(int k) const;
  /// Sub-steps the table uses for a segment from value front to back (the rule above).
  int subStepsFor(double front, double back) const;

  double segmentVoxels() const { return mSegment; }
  int resolution() const { return mResolution; }
  /// The integration step dv = 1 / (2 q v_g), data units; +infinity when v_g = 0.
  double valueStep() const { return mValueStep; }
  double tfBandwidth() const { return mTfBandwidth; }  ///< v_g used, cycles per data unit
  double valueMin() const { return mLo; }
  double valueMax() const { return mHi; }
  /// Wall time of the constructor, the bandwidth estimate included.
  double buildSeconds() const { return mBuildSeconds; }
  std::size_t memoryBytes() const { return mTable.size() * sizeof(glm::vec4); }
  /// Sub-steps taken over the whole table (build cost).
  std::size_t integrationSteps() const { return mSteps; }

 private:
  /// The fractional node index operator() reads a value at (clamped to the table; NaN at 0).
  double toIndex(float v) const;

  double mSegment, mLo = 0.0, mHi = 1.0, mTfBandwidth = 0.0, mValueStep = 0.0, mBuildSeconds = 0.0;
  int mResolution;
  std::size_t mSteps = 0;
  std::vector<glm::vec4> mTable;  // row = front, column = back
};

/// One pre-integrated segment by direct integration (the slow reference, same sub-step rule
/// with `subSteps` steps): front -> back over lengthVoxels. Premultiplied rgb, opacity a.
/// @throw std::invalid_argument for a front or back value that is not finite, lengthVoxels <= 0
///        or not finite, subSteps < 1.
NYQVOL_API glm::vec4 integrateSegment(const TransferFunction& tf, double front, double back, double lengthVoxels,
                                      int subSteps);

}  // namespace nyqvol
