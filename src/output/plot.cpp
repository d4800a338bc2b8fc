#include <nyqvol/core/io.h>
#include <nyqvol/core/numeric.h>
#include <nyqvol/output/plot.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace nyqvol {

namespace {

constexpr int kMinSizePx = 64;
/// Tableau 10 without its grey and olive, which read as "reference" and "faded" next to the rest.
constexpr std::array<const char*, 8> kPalette = {"#1f77b4", "#ff7f0e", "#2ca02c", "#d62728",
                                                 "#9467bd", "#8c564b", "#e377c2", "#17becf"};
constexpr const char* kMarkerColour = "#444444";
constexpr double kRangeMarginFraction = 0.05;
/// A series point far outside the range is still drawn (its line enters the plot at the right
/// angle) but its coordinate is clamped, so that renderers never see 1e300 px.
constexpr double kCoordinateLimitPx = 1e6;
/// Spans this small relative to the values are rounding noise: tick labels would all read alike.
constexpr double kRelativeZeroSpan = 1e-12;
constexpr double kTitleFontPx = 16;
constexpr double kLabelFontPx = 13;
constexpr double kTickFontPx = 11;
constexpr double kLegendFontPx = 12;
/// Average advance of a sans-serif glyph relative to its size; there is no font to measure.
constexpr double kGlyphAdvance = 0.6;
constexpr double kMajorTickPx = 5;
constexpr double kMinorTickPx = 3;
constexpr double kMarkerRadiusPx = 3;
constexpr const char* kSeriesDash = "6 4";
/// Points sampled along each line segment when looking for an empty corner for the legend.
constexpr int kLegendProbesPerSegment = 16;
constexpr const char* kReferenceDash = "4 3";

std::string escapeXml(std::string_view text) {
  std::string out;
  out.reserve(text.size());
  for (const char c : text) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      case '\'': out += "&apos;"; break;
      default:
        // XML 1.0 forbids other control characters even as references.
        if (static_cast<unsigned char>(c) < 0x20 && c != '\t' && c != '\n' && c != '\r')
          out += ' ';
        else
          out += c;
    }
  }
  return out;
}

/// formatShort without "-0".
std::string format(double v) {
  const std::string s = formatShort(v);
  return s == "-0" ? "0" : s;
}

/// Pixel coordinates: finite, bounded, and without "-0" or sub-pixel exponent noise.
std::string px(double v) {
  if (!std::isfinite(v)) v = 0.0;
  v = std::clamp(v, -kCoordinateLimitPx, kCoordinateLimitPx);
  if (std::abs(v) < 1e-4) v = 0.0;
  return format(v);
}

/// Tick text: %.6g with the exponent shortened ("1e+06" -> "1e6", "2e-05" -> "2e-5").
std::string tickText(double v) {
  std::string s = format(v);
  const std::size_t e = s.find('e');
  if (e == std::string::npos) return s;
  std::string mantissa = s.substr(0, e);
  std::string exponent = s.substr(e + 1);
  bool negative = false;
  if (!exponent.empty() && (exponent[0] == '+' || exponent[0] == '-')) {
    negative = exponent[0] == '-';
    exponent.erase(0, 1);
  }
  while (exponent.size() > 1 && exponent[0] == '0') exponent.erase(0, 1);
  return mantissa + "e" + (negative ? "-" : "") + exponent;
}

/// Glyph count of UTF-8 text, for estimating widths.
double textWidth(std::string_view text, double fontPx) {
  std::size_t glyphs = 0;
  for (const char c : text)
    if ((static_cast<unsigned char>(c) & 0xC0) != 0x80) ++glyphs;
  return double(glyphs) * fontPx * kGlyphAdvance;
}

struct Tick {
  double position;    ///< in axis space (log10 of the value on log axes)
  std::string label;  ///< empty: a minor tick
};

/// One axis: its range in axis space and where that range lies on the page.
struct Axis {
  bool log = false;
  double lo = 0.0, hi = 1.0;
  double pixelLo = 0.0, pixelHi = 1.0;

  bool accepts(double v) const { return std::isfinite(v) && (!log || v > 0.0); }
  double toAxis(double v) const { return log ? std::log10(v) : v; }
  double toPixel(double v) const { return pixelAtAxis(toAxis(v)); }
  double pixelAtAxis(double a) const { return pixelLo + (a - lo) / (hi - lo) * (pixelHi - pixelLo); }
  bool inside(double a) const {
    const double slack = (hi - lo) * 1e-9;
    return a >= lo - slack && a <= hi + slack;
  }
};

std::string rangeText(double lo, double hi) { return "[" + format(lo) + ", " + format(hi) + "]"; }

/// The axis range in axis space: given ends as they are, missing ones from the data with a margin.
void chooseRange(Axis& axis, const char* name, std::optional<double> min, std::optional<double> max,
                 const std::vector<double>& data) {
  for (const auto& [end, which] : {std::pair{min, "Min"}, std::pair{max, "Max"}}) {
    if (!end) continue;
    if (!std::isfinite(*end))
      throw std::invalid_argument(std::string("plot ") + name + which + " " + format(*end) + ": must be finite");
    if (axis.log && !(*end > 0.0))
      throw std::invalid_argument(std::string("plot ") + name + which + " " + format(*end) +
                                  ": a log axis needs a positive value");
  }
  if (min && max && !(*min < *max))
    throw std::invalid_argument(std::string("plot ") + name + " range " + rangeText(*min, *max) + ": " + name +
                                "Min must be less than " + name + "Max");

  double dataLo = 0.0, dataHi = 1.0;  // no data: [0, 1], or [1, 10] on a log axis
  if (!data.empty()) {
    const auto [lo, hi] = std::minmax_element(data.begin(), data.end());
    dataLo = *lo;
    dataHi = *hi;
  }
  double lo = min ? axis.toAxis(*min) : dataLo;
  double hi = max ? axis.toAxis(*max) : dataHi;
  const double magnitude = std::max(std::abs(lo), std::abs(hi));
  if (hi - lo > kRelativeZeroSpan * magnitude && std::isfinite(hi - lo)) {
    const double margin = kRangeMarginFraction * (hi - lo);
    if (!min) lo -= margin;
    if (!max) hi += margin;
  } else {
    // One value, or a given end beyond all the data: open a fixed window on the free side(s).
    const double centre = min ? lo : max ? hi : lo;
    const double pad = axis.log ? 0.5 : centre != 0.0 ? 0.1 * std::abs(centre) : 1.0;
    if (!min) lo = (max ? hi : centre) - pad;
    if (!max) hi = (min ? lo : centre) + pad;
  }
  if (!(hi > lo) || !std::isfinite(hi - lo))
    throw std::invalid_argument(std::string("plot ") + name + " range " + rangeText(lo, hi) +
                                ": cannot be drawn (values too large or too close together)");
  axis.lo = lo;
  axis.hi = hi;
}

/// 1-2-5 steps aiming at `target` intervals over [lo, hi].
std::vector<Tick> linearTicks(double lo, double hi, double target) {
  std::vector<Tick> ticks;
  const double raw = (hi - lo) / target;
  if (!(raw > 0.0) || !std::isfinite(raw)) return ticks;
  const double magnitude = std::pow(10.0, std::floor(std::log10(raw)));
  const double normalised = raw / magnitude;
  // Rounding at the geometric midpoints between 1, 2, 5 and 10 keeps the count nearest target.
  const double step = magnitude * (normalised < std::sqrt(2.0)    ? 1.0
                                   : normalised < std::sqrt(10.0) ? 2.0
                                   : normalised < std::sqrt(50.0) ? 5.0
                                                                  : 10.0);
  const double first = std::ceil(lo / step - 1e-9);
  const double last = std::floor(hi / step + 1e-9);
  for (double i = first; i <= last && ticks.size() < 100; ++i) {
    // i * step rather than repeated addition: no drift, and an exact zero.
    double v = i * step;
    if (std::abs(v) < step * 1e-9) v = 0.0;
    ticks.push_back({v, tickText(v)});
  }
  return ticks;
}

std::string decadeText(int decade) {
  // 0.001 .. 1000 read best written out; beyond that 1e4, 1e-4.
  if (decade >= -3 && decade <= 3) return format(std::pow(10.0, decade));
  return "1e" + std::to_string(decade);
}

/// Decades (labelled) with minor ticks at 2..9; for a range under two decades, the 1..9 ticks
/// labelled; under a factor of two, linear ticks placed on the log scale.
std::vector<Tick> logTicks(double lo, double hi, double target) {
  std::vector<Tick> ticks;
  const double firstDecade = std::ceil(lo - 1e-9);
  const double lastDecade = std::floor(hi + 1e-9);
  const double decades = lastDecade - firstDecade + 1.0;
  if (decades >= 2.0 && decades < 1e4) {
    const int every = static_cast<int>(std::ceil(decades / target));
    for (int d = static_cast<int>(firstDecade); d <= static_cast<int>(lastDecade); ++d)
      ticks.push_back({double(d), d % every == 0 ? decadeText(d) : ""});
    if (every == 1) {
      for (int d = static_cast<int>(firstDecade) - 1; d <= static_cast<int>(lastDecade); ++d)
        for (int m = 2; m <= 9; ++m) {
          const double a = d + std::log10(double(m));
          if (a > lo && a < hi) ticks.push_back({a, ""});
        }
    }
    return ticks;
  }
  if (decades >= 1e4) return ticks;

  std::vector<Tick> ones;
  int oneTwoFive = 0;
  for (int d = static_cast<int>(std::floor(lo)); d <= static_cast<int>(std::ceil(hi)); ++d)
    for (int m = 1; m <= 9; ++m) {
      const double a = d + std::log10(double(m));
      if (a < lo - 1e-9 || a > hi + 1e-9) continue;
      ones.push_back({a, tickText(m * std::pow(10.0, d))});
      if (m == 1 || m == 2 || m == 5) ++oneTwoFive;
    }
  if (ones.size() >= 2) {
    if (double(ones.size()) > target && oneTwoFive >= 2)
      for (Tick& t : ones) {
        const double mantissa = std::pow(10.0, t.position - std::floor(t.position + 1e-9));
        const long m = std::lround(mantissa);
        if (m != 1 && m != 2 && m != 5) t.label.clear();
      }
    return ones;
  }
  for (const Tick& t : linearTicks(std::pow(10.0, lo), std::pow(10.0, hi), target))
    if (t.position > 0.0) ticks.push_back({std::log10(t.position), t.label});
  return ticks;
}

std::vector<Tick> ticksFor(const Axis& axis, double lengthPx, double spacingPx) {
  const double target = std::clamp(lengthPx / spacingPx, 2.0, 10.0);
  std::vector<Tick> ticks = axis.log ? logTicks(axis.lo, axis.hi, target) : linearTicks(axis.lo, axis.hi, target);
  ticks.erase(std::remove_if(ticks.begin(), ticks.end(), [&](const Tick& t) { return !axis.inside(t.position); }),
              ticks.end());
  return ticks;
}

class SvgWriter {
 public:
  void line(const std::string& text) {
    mText += text;
    mText += '\n';
  }
  std::string take() { return std::move(mText); }

 private:
  std::string mText;
};

std::string attr(const char* name, const std::string& value) { return std::string(" ") + name + "=\"" + value + "\""; }

}  // namespace

namespace {

/// Where the plot area lies on the page and the two axes mapped onto it.
struct Frame {
  double w = 0, h = 0;
  double left = 0, right = 0, top = 0, bottom = 0;
  Axis x, y;
};

/// A reference line's label, written after the clipped group so that it is never cut off.
struct Note {
  double x, y;
  const char* anchor;
  std::string text, colour;
};

/// Points sampled along the drawn lines and markers: where ink is, for placing the legend.
using Ink = std::vector<std::pair<double, double>>;

void validate(const Plot& plot) {
  if (plot.width < kMinSizePx || plot.height < kMinSizePx)
    throw std::invalid_argument("plot size " + std::to_string(plot.width) + "x" + std::to_string(plot.height) +
                                ": width and height must be at least " + std::to_string(kMinSizePx) + " px");
  for (std::size_t i = 0; i < plot.series.size(); ++i) {
    const PlotSeries& s = plot.series[i];
    if (s.x.size() != s.y.size())
      throw std::invalid_argument("plot series " + std::to_string(i) + " ('" + s.label + "'): x has " +
                                  std::to_string(s.x.size()) + " values but y has " + std::to_string(s.y.size()) +
                                  "; they must have the same length");
  }
}

/// The plot area's margins and both axes' ranges (from the data, the markers and the given ends).
Frame layOut(const Plot& plot) {
  Frame f;
  f.w = plot.width;
  f.h = plot.height;
  f.left = std::min(80.0, 0.25 * f.w);
  f.right = f.w - std::min(24.0, 0.08 * f.w);
  f.top = plot.title.empty() ? std::min(20.0, 0.08 * f.h) : std::min(40.0, 0.15 * f.h);
  f.bottom = f.h - std::min(60.0, 0.2 * f.h);
  f.x.log = plot.logX;
  f.y.log = plot.logY;
  f.x.pixelLo = f.left;
  f.x.pixelHi = f.right;
  f.y.pixelLo = f.bottom;
  f.y.pixelHi = f.top;

  std::vector<double> xData, yData;
  for (const PlotSeries& s : plot.series)
    for (std::size_t i = 0; i < s.x.size(); ++i)
      if (f.x.accepts(s.x[i]) && f.y.accepts(s.y[i])) {
        xData.push_back(f.x.toAxis(s.x[i]));
        yData.push_back(f.y.toAxis(s.y[i]));
      }
  // Reference lines are usually the point of the plot: keep them in view.
  for (const PlotMarker& m : plot.markers) {
    const Axis& axis = m.vertical ? f.x : f.y;
    if (axis.accepts(m.position)) (m.vertical ? xData : yData).push_back(axis.toAxis(m.position));
  }
  chooseRange(f.x, "x", plot.xMin, plot.xMax, xData);
  chooseRange(f.y, "y", plot.yMin, plot.yMax, yData);
  return f;
}

void writeHeader(SvgWriter& svg, const Plot& plot, const Frame& f, const std::string& clipId) {
  const std::string width = std::to_string(plot.width), height = std::to_string(plot.height);
  svg.line("<?xml version=\"1.0\" encoding=\"UTF-8\"?>");
  svg.line("<svg xmlns=\"http://www.w3.org/2000/svg\"" + attr("width", width) + attr("height", height) +
           attr("viewBox", "0 0 " + width + " " + height) + attr("font-family", "sans-serif") + ">");
  svg.line("<defs><clipPath" + attr("id", clipId) + "><rect" + attr("x", px(f.left)) + attr("y", px(f.top)) +
           attr("width", px(f.right - f.left)) + attr("height", px(f.bottom - f.top)) + "/></clipPath></defs>");
  svg.line("<rect x=\"0\" y=\"0\"" + attr("width", width) + attr("height", height) + " fill=\"white\"/>");
}

void writeGrid(SvgWriter& svg, const Frame& f, const std::vector<Tick>& xTicks, const std::vector<Tick>& yTicks) {
  svg.line("<g stroke-width=\"1\">");
  for (const Tick& t : xTicks) {
    const std::string x = px(f.x.pixelAtAxis(t.position));
    svg.line("<line" + attr("x1", x) + attr("y1", px(f.top)) + attr("x2", x) + attr("y2", px(f.bottom)) +
             attr("stroke", t.label.empty() ? "#f2f2f2" : "#e0e0e0") + "/>");
  }
  for (const Tick& t : yTicks) {
    const std::string y = px(f.y.pixelAtAxis(t.position));
    svg.line("<line" + attr("x1", px(f.left)) + attr("y1", y) + attr("x2", px(f.right)) + attr("y2", y) +
             attr("stroke", t.label.empty() ? "#f2f2f2" : "#e0e0e0") + "/>");
  }
  svg.line("</g>");
}

/// The series' points in pixels, split into runs at the points an axis cannot show.
std::vector<std::vector<std::pair<double, double>>> pixelRuns(const PlotSeries& s, const Frame& f, Ink& points) {
  std::vector<std::vector<std::pair<double, double>>> runs(1);
  for (std::size_t i = 0; i < s.x.size(); ++i) {
    if (f.x.accepts(s.x[i]) && f.y.accepts(s.y[i])) {
      const std::pair<double, double> p{f.x.toPixel(s.x[i]), f.y.toPixel(s.y[i])};
      points.push_back(p);
      runs.back().push_back(p);
    } else if (!runs.back().empty()) {
      runs.emplace_back();
    }
  }
  return runs;
}

void writeSeriesLine(SvgWriter& svg, const PlotSeries& s, const std::string& colour,
                     const std::vector<std::pair<double, double>>& run, Ink& drawn) {
  if (run.size() < 2) return;  // a lone point is shown by its marker, if any
  for (std::size_t i = 1; i < run.size(); ++i)
    for (int k = 0; k <= kLegendProbesPerSegment; ++k) {
      const double f = double(k) / kLegendProbesPerSegment;
      drawn.push_back({run[i - 1].first + f * (run[i].first - run[i - 1].first),
                       run[i - 1].second + f * (run[i].second - run[i - 1].second)});
    }
  std::string coordinates;
  for (const auto& [x, y] : run) coordinates += (coordinates.empty() ? "" : " ") + px(x) + "," + px(y);
  svg.line("<polyline class=\"series-line\" fill=\"none\"" + attr("stroke", colour) + " stroke-width=\"1.5\"" +
           " stroke-linejoin=\"round\"" + (s.dashed ? attr("stroke-dasharray", kSeriesDash) : "") +
           attr("points", coordinates) + "/>");
}

/// Draws every series; returns their colours, in order, and adds where they drew to `drawn`.
std::vector<std::string> writeSeries(SvgWriter& svg, const Plot& plot, const Frame& f, Ink& drawn) {
  std::size_t nextPalette = 0;
  std::vector<std::string> colours;
  for (const PlotSeries& s : plot.series) {
    const std::string colour = escapeXml(s.color.empty() ? kPalette[nextPalette++ % kPalette.size()] : s.color);
    colours.push_back(colour);
    Ink points;
    const auto runs = pixelRuns(s, f, points);
    if (s.markers) drawn.insert(drawn.end(), points.begin(), points.end());
    if (s.lines)
      for (const auto& run : runs) writeSeriesLine(svg, s, colour, run, drawn);
    if (s.markers)
      for (const auto& [x, y] : points)
        svg.line("<circle class=\"series-marker\"" + attr("cx", px(x)) + attr("cy", px(y)) +
                 attr("r", format(kMarkerRadiusPx)) + attr("fill", colour) + "/>");
  }
  return colours;
}

/// Draws the reference lines that fall inside the plot; returns their labels, to be drawn unclipped.
std::vector<Note> writeMarkers(SvgWriter& svg, const Plot& plot, const Frame& f) {
  std::vector<Note> notes;
  for (const PlotMarker& m : plot.markers) {
    const Axis& axis = m.vertical ? f.x : f.y;
    if (!axis.accepts(m.position) || !axis.inside(axis.toAxis(m.position))) continue;
    const std::string colour = escapeXml(m.color.empty() ? kMarkerColour : m.color);
    const double p = axis.toPixel(m.position);
    if (m.vertical) {
      svg.line("<line class=\"reference\"" + attr("x1", px(p)) + attr("y1", px(f.top)) + attr("x2", px(p)) +
               attr("y2", px(f.bottom)) + attr("stroke", colour) + " stroke-width=\"1.2\"" +
               attr("stroke-dasharray", kReferenceDash) + "/>");
      // Labels go on the side with room: left of lines in the right quarter of the plot.
      const bool flip = p > f.left + 0.75 * (f.right - f.left);
      notes.push_back({flip ? p - 4 : p + 4, f.top + 14, flip ? "end" : "start", m.label, colour});
    } else {
      svg.line("<line class=\"reference\"" + attr("x1", px(f.left)) + attr("y1", px(p)) + attr("x2", px(f.right)) +
               attr("y2", px(p)) + attr("stroke", colour) + " stroke-width=\"1.2\"" +
               attr("stroke-dasharray", kReferenceDash) + "/>");
      notes.push_back({f.left + 6, p - f.top < 16 ? p + 14 : p - 4, "start", m.label, colour});
    }
  }
  return notes;
}

void writeNotes(SvgWriter& svg, const std::vector<Note>& notes) {
  for (const Note& n : notes)
    if (!n.text.empty())
      svg.line("<text class=\"reference-label\"" + attr("x", px(n.x)) + attr("y", px(n.y)) +
               attr("text-anchor", n.anchor) + attr("font-size", format(kTickFontPx)) + attr("fill", n.colour) + ">" +
               escapeXml(n.text) + "</text>");
}

/// The plot area's border, the tick marks and the tick labels.
void writeAxes(SvgWriter& svg, const Frame& f, const std::vector<Tick>& xTicks, const std::vector<Tick>& yTicks) {
  svg.line("<rect" + attr("x", px(f.left)) + attr("y", px(f.top)) + attr("width", px(f.right - f.left)) +
           attr("height", px(f.bottom - f.top)) + " fill=\"none\" stroke=\"#333333\" stroke-width=\"1\"/>");

  svg.line("<g stroke=\"#333333\" stroke-width=\"1\">");
  for (const Tick& t : xTicks) {
    const std::string x = px(f.x.pixelAtAxis(t.position));
    svg.line("<line" + attr("x1", x) + attr("y1", px(f.bottom)) + attr("x2", x) +
             attr("y2", px(f.bottom + (t.label.empty() ? kMinorTickPx : kMajorTickPx))) + "/>");
  }
  for (const Tick& t : yTicks) {
    const std::string y = px(f.y.pixelAtAxis(t.position));
    svg.line("<line" + attr("x1", px(f.left)) + attr("y1", y) +
             attr("x2", px(f.left - (t.label.empty() ? kMinorTickPx : kMajorTickPx))) + attr("y2", y) + "/>");
  }
  svg.line("</g>");

  svg.line("<g" + attr("font-size", format(kTickFontPx)) + " fill=\"#222222\">");
  for (const Tick& t : xTicks)
    if (!t.label.empty())
      svg.line("<text class=\"tick-label-x\"" + attr("x", px(f.x.pixelAtAxis(t.position))) +
               attr("y", px(f.bottom + kMajorTickPx + 13)) + " text-anchor=\"middle\">" + escapeXml(t.label) +
               "</text>");
  for (const Tick& t : yTicks)
    if (!t.label.empty())
      svg.line("<text class=\"tick-label-y\"" + attr("x", px(f.left - kMajorTickPx - 3)) +
               attr("y", px(f.y.pixelAtAxis(t.position) + 4)) + " text-anchor=\"end\">" + escapeXml(t.label) +
               "</text>");
  svg.line("</g>");
}

void writeLabels(SvgWriter& svg, const Plot& plot, const Frame& f) {
  if (!plot.title.empty())
    svg.line("<text class=\"title\"" + attr("x", px(f.w / 2)) + attr("y", px(f.top * 0.6)) + " text-anchor=\"middle\"" +
             attr("font-size", format(kTitleFontPx)) + " font-weight=\"bold\" fill=\"#111111\">" +
             escapeXml(plot.title) + "</text>");
  if (!plot.xLabel.empty())
    svg.line("<text class=\"axis-label-x\"" + attr("x", px((f.left + f.right) / 2)) +
             attr("y", px(f.bottom + 0.72 * (f.h - f.bottom))) + " text-anchor=\"middle\"" +
             attr("font-size", format(kLabelFontPx)) + " fill=\"#111111\">" + escapeXml(plot.xLabel) + "</text>");
  if (!plot.yLabel.empty()) {
    const std::string x = px(0.22 * f.left), y = px((f.top + f.bottom) / 2);
    svg.line("<text class=\"axis-label-y\"" + attr("x", x) + attr("y", y) +
             attr("transform", "rotate(-90 " + x + " " + y + ")") + " text-anchor=\"middle\"" +
             attr("font-size", format(kLabelFontPx)) + " fill=\"#111111\">" + escapeXml(plot.yLabel) + "</text>");
  }
}

constexpr double kLegendRowPx = 18, kLegendSamplePx = 28, kLegendPadPx = 8;

/// The corner for a legend box of this size that hides the least of the data, preferring top right on a tie.
std::pair<double, double> legendCorner(const Frame& f, double boxWidth, double boxHeight, const Ink& drawn) {
  const std::array<std::pair<double, double>, 4> corners = {{{f.right - 10 - boxWidth, f.top + 10},
                                                             {f.left + 10, f.top + 10},
                                                             {f.right - 10 - boxWidth, f.bottom - 10 - boxHeight},
                                                             {f.left + 10, f.bottom - 10 - boxHeight}}};
  std::pair<double, double> best = corners[0];
  std::size_t fewest = std::numeric_limits<std::size_t>::max();
  for (const auto& corner : corners) {
    const double cx = corner.first, cy = corner.second;  // not a structured binding: clang 14 cannot capture one
    const std::size_t hidden = std::count_if(drawn.begin(), drawn.end(), [&](const auto& p) {
      return p.first >= cx && p.first <= cx + boxWidth && p.second >= cy && p.second <= cy + boxHeight;
    });
    if (hidden < fewest) {
      fewest = hidden;
      best = corner;
    }
  }
  return best;
}

void writeLegendRow(SvgWriter& svg, const PlotSeries& s, const std::string& colour, double sx, double rowY) {
  if (s.lines)
    svg.line("<line class=\"legend-line\"" + attr("x1", px(sx)) + attr("y1", px(rowY)) +
             attr("x2", px(sx + kLegendSamplePx)) + attr("y2", px(rowY)) + attr("stroke", colour) +
             " stroke-width=\"1.5\"" + (s.dashed ? attr("stroke-dasharray", kSeriesDash) : "") + "/>");
  if (s.markers)
    svg.line("<circle class=\"legend-marker\"" + attr("cx", px(sx + kLegendSamplePx / 2)) + attr("cy", px(rowY)) +
             attr("r", format(kMarkerRadiusPx)) + attr("fill", colour) + "/>");
  svg.line("<text class=\"legend-label\"" + attr("x", px(sx + kLegendSamplePx + kLegendPadPx)) +
           attr("y", px(rowY + 4)) + " fill=\"#111111\">" + escapeXml(s.label) + "</text>");
}

void writeLegend(SvgWriter& svg, const Plot& plot, const Frame& f, const std::vector<std::string>& colours,
                 const Ink& drawn) {
  double legendText = 0.0;
  std::size_t entries = 0;
  for (const PlotSeries& s : plot.series)
    if (!s.label.empty()) {
      legendText = std::max(legendText, textWidth(s.label, kLegendFontPx));
      ++entries;
    }
  if (entries == 0) return;
  const double boxWidth = kLegendPadPx + kLegendSamplePx + kLegendPadPx + legendText + kLegendPadPx;
  const double boxHeight = kLegendPadPx + kLegendRowPx * double(entries) + kLegendPadPx / 2;
  const auto [bx, by] = legendCorner(f, boxWidth, boxHeight, drawn);
  svg.line("<g class=\"legend\"" + attr("font-size", format(kLegendFontPx)) + ">");
  svg.line("<rect" + attr("x", px(bx)) + attr("y", px(by)) + attr("width", px(boxWidth)) +
           attr("height", px(boxHeight)) + " fill=\"white\" fill-opacity=\"0.85\" stroke=\"#999999\"/>");
  double rowY = by + kLegendPadPx + kLegendRowPx / 2;
  for (std::size_t i = 0; i < plot.series.size(); ++i) {
    if (plot.series[i].label.empty()) continue;
    writeLegendRow(svg, plot.series[i], colours[i], bx + kLegendPadPx, rowY);
    rowY += kLegendRowPx;
  }
  svg.line("</g>");
}

}  // namespace

std::string Plot::toSvg() const {
  validate(*this);
  const Frame f = layOut(*this);
  // Every plot of one size has the same plot area, so a shared id is harmless when several SVGs
  // are inlined into one page.
  const std::string clipId = "nyqvol-plot-area-" + std::to_string(width) + "x" + std::to_string(height);
  SvgWriter svg;
  writeHeader(svg, *this, f, clipId);
  const std::vector<Tick> xTicks = ticksFor(f.x, f.right - f.left, 80.0);
  const std::vector<Tick> yTicks = ticksFor(f.y, f.bottom - f.top, 50.0);
  writeGrid(svg, f, xTicks, yTicks);

  svg.line("<g" + attr("clip-path", "url(#" + clipId + ")") + ">");
  Ink drawn;
  const std::vector<std::string> colours = writeSeries(svg, *this, f, drawn);
  const std::vector<Note> notes = writeMarkers(svg, *this, f);
  svg.line("</g>");
  writeNotes(svg, notes);

  writeAxes(svg, f, xTicks, yTicks);
  writeLabels(svg, *this, f);
  writeLegend(svg, *this, f, colours, drawn);
  svg.line("</svg>");
  return svg.take();
}

void writePlot(const Plot& plot, const std::filesystem::path& path) {
  // Bad parameters are reported before any file is touched.
  const std::string text = plot.toSvg();
  writeTextFile(path, text);
}

}  // namespace nyqvol
