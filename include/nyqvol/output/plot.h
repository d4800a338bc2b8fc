/// @file plot.h
/// Small, dependency-free SVG line plots (for reports: SNR vs samples, spectra, profiles).
#pragma once

#include <nyqvol/core/export.h>

#include <nyqvol/core/fwd.h>

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace nyqvol {

/// One polyline with markers, drawn in the order given.
struct PlotSeries {
  std::string label;         ///< legend text (empty: not in the legend)
  std::vector<double> x, y;  ///< same length; non-finite points are skipped (a gap)
  std::string color;         ///< CSS colour; empty = the next of a fixed palette
  bool lines = true;         ///< join points with a polyline
  bool markers = true;       ///< draw a small circle per point
  bool dashed = false;
};

/// A vertical or horizontal reference line with a label (e.g. a predicted bandwidth).
struct PlotMarker {
  bool vertical = true;
  double position = 0.0;
  std::string label;
  std::string color;
};

/// A 2D plot: axes with ticks and labels, optional log scales, legend, title.
struct NYQVOL_API Plot {
  std::string title;
  std::string xLabel, yLabel;
  bool logX = false, logY = false;               ///< log10 axes (non-positive values are skipped)
  std::optional<double> xMin, xMax, yMin, yMax;  ///< default: the data's range (with a margin)
  int width = 720, height = 480;                 ///< pixels
  std::vector<PlotSeries> series;
  std::vector<PlotMarker> markers;

  /// The SVG document. @throw std::invalid_argument for mismatched x/y lengths or a size < 64 px.
  std::string toSvg() const;
};

/// Writes plot.toSvg() to path atomically (io.h). @throw InputError naming the path.
NYQVOL_API void writePlot(const Plot& plot, const std::filesystem::path& path);

}  // namespace nyqvol
