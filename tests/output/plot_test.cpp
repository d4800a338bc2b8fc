#include <nyqvol/core/io.h>
#include <nyqvol/output/plot.h>

#include <algorithm>
#include "support/files.h"

#include <catch2/catch.hpp>
#include <cctype>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <limits>
#include <map>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

namespace fs = std::filesystem;
using namespace nyqvol;

namespace {

/// Coordinates are written with %.6g: a few hundred pixels keep 3 decimals.
constexpr double kCoordinateMargin = 0.01;
/// Tick values are i * step in double, printed with 6 significant digits.
constexpr double kTickValueEpsilon = 1e-6;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

/// An element of a parsed SVG: its name, attributes and (decoded) character content.
struct Element {
  std::string name;
  std::map<std::string, std::string> attributes;
  std::string text;
  std::string attribute(const std::string& key) const {
    const auto it = attributes.find(key);
    return it == attributes.end() ? std::string() : it->second;
  }
  double number(const std::string& key) const { return std::stod(attribute(key)); }
};

/// A deliberately small XML well-formedness check (no XML library is available): one root, tags
/// nest and match, attributes are quoted and unique, and every '&' starts a known reference.
/// Returns the elements in document order; throws std::runtime_error saying what is wrong.
class XmlChecker {
 public:
  explicit XmlChecker(const std::string& doc) : mDoc(doc) {}

  std::vector<Element> parse() {
    if (mDoc.compare(0, 5, "<?xml") == 0) {
      const std::size_t end = mDoc.find("?>");
      if (end == std::string::npos) fail("unterminated XML declaration");
      mPos = end + 2;
    }
    std::vector<std::size_t> open;
    bool sawRoot = false;
    while (mPos < mDoc.size()) {
      if (mDoc[mPos] != '<') {
        const std::size_t next = std::min(mDoc.find('<', mPos), mDoc.size());
        const std::string text = decode(mDoc.substr(mPos, next - mPos));
        if (open.empty()) {
          if (text.find_first_not_of(" \t\r\n") != std::string::npos) fail("text outside the root element");
        } else {
          mElements[open.back()].text += text;
        }
        mPos = next;
        continue;
      }
      if (mDoc.compare(mPos, 4, "<!--") == 0) {
        const std::size_t end = mDoc.find("-->", mPos);
        if (end == std::string::npos) fail("unterminated comment");
        mPos = end + 3;
        continue;
      }
      if (mDoc.compare(mPos, 2, "</") == 0) {
        mPos += 2;
        const std::string name = readName();
        skipSpace();
        expect('>');
        if (open.empty() || mElements[open.back()].name != name) fail("unexpected </" + name + ">");
        open.pop_back();
        continue;
      }
      ++mPos;
      if (open.empty() && sawRoot) fail("a second root element");
      sawRoot = true;
      Element element;
      element.name = readName();
      while (true) {
        const bool spaced = skipSpace();
        if (peek() == '/' || peek() == '>') break;
        if (!spaced) fail("attributes of <" + element.name + "> need white space between them");
        const std::string key = readName();
        skipSpace();
        expect('=');
        skipSpace();
        const char quote = peek();
        if (quote != '"' && quote != '\'') fail("unquoted attribute " + key);
        ++mPos;
        const std::size_t end = mDoc.find(quote, mPos);
        if (end == std::string::npos) fail("unterminated attribute " + key);
        const std::string raw = mDoc.substr(mPos, end - mPos);
        if (raw.find('<') != std::string::npos) fail("'<' in attribute " + key);
        if (!element.attributes.emplace(key, decode(raw)).second) fail("repeated attribute " + key);
        mPos = end + 1;
      }
      const bool selfClosing = peek() == '/';
      if (selfClosing) ++mPos;
      expect('>');
      mElements.push_back(std::move(element));
      if (!selfClosing) open.push_back(mElements.size() - 1);
    }
    if (!sawRoot) fail("no root element");
    if (!open.empty()) fail("<" + mElements[open.back()].name + "> is never closed");
    return mElements;
  }

 private:
  [[noreturn]] void fail(const std::string& what) const {
    throw std::runtime_error("not well-formed XML at offset " + std::to_string(mPos) + ": " + what);
  }
  char peek() const { return mPos < mDoc.size() ? mDoc[mPos] : '\0'; }
  void expect(char c) {
    if (peek() != c) fail(std::string("expected '") + c + "'");
    ++mPos;
  }
  bool skipSpace() {
    const std::size_t start = mPos;
    while (mPos < mDoc.size() && std::isspace(static_cast<unsigned char>(mDoc[mPos]))) ++mPos;
    return mPos > start;
  }
  std::string readName() {
    const std::size_t start = mPos;
    while (mPos < mDoc.size() && (std::isalnum(static_cast<unsigned char>(mDoc[mPos])) ||
                                  std::string(":_-.").find(mDoc[mPos]) != std::string::npos))
      ++mPos;
    if (mPos == start) fail("expected a name");
    return mDoc.substr(start, mPos - start);
  }
  std::string decode(const std::string& raw) const {
    static const std::map<std::string, std::string> kEntities = {
        {"amp", "&"}, {"lt", "<"}, {"gt", ">"}, {"quot", "\""}, {"apos", "'"}};
    std::string out;
    for (std::size_t i = 0; i < raw.size(); ++i) {
      if (raw[i] != '&') {
        out += raw[i];
        continue;
      }
      const std::size_t end = raw.find(';', i);
      if (end == std::string::npos) fail("bare '&'");
      const std::string name = raw.substr(i + 1, end - i - 1);
      const auto it = kEntities.find(name);
      if (it != kEntities.end())
        out += it->second;
      else if (name.size() > 1 && name[0] == '#')
        out += '?';
      else
        fail("unknown entity &" + name + ";");
      i = end;
    }
    return out;
  }

  const std::string& mDoc;
  std::size_t mPos = 0;
  std::vector<Element> mElements;
};

std::vector<Element> parseSvg(const std::string& svg) { return XmlChecker(svg).parse(); }

std::vector<Element> withClass(const std::vector<Element>& elements, const std::string& cls) {
  std::vector<Element> found;
  for (const Element& e : elements)
    if (e.attribute("class") == cls) found.push_back(e);
  return found;
}

std::vector<std::string> texts(const std::vector<Element>& elements) {
  std::vector<std::string> out;
  for (const Element& e : elements) out.push_back(e.text);
  return out;
}

std::size_t countOf(const std::string& text, const std::string& what) {
  std::size_t n = 0;
  for (std::size_t at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) ++n;
  return n;
}

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return char(std::tolower(c)); });
  return s;
}

Plot samplePlot() {
  Plot plot;
  plot.title = "SNR vs samples";
  plot.xLabel = "samples (nonzero)";
  plot.yLabel = "SNR [dB]";
  plot.series.push_back({"uniform", {1, 2, 3, 4}, {10, 20, 25, 27}, "", true, true, false});
  plot.series.push_back({"adaptive", {1, 2, 3, 4}, {15, 24, 28, 29}, "", true, true, true});
  return plot;
}

fs::path freshFolder(const std::string& name) { return test::freshFolder("plot", name); }

/// The plot area, from the clip path's rectangle.
struct Area {
  double left, top, right, bottom;
};
Area plotArea(const std::vector<Element>& elements) {
  for (std::size_t i = 0; i + 1 < elements.size(); ++i)
    if (elements[i].name == "clipPath" && elements[i + 1].name == "rect") {
      const Element& r = elements[i + 1];
      return {r.number("x"), r.number("y"), r.number("x") + r.number("width"), r.number("y") + r.number("height")};
    }
  throw std::runtime_error("no clip path");
}

}  // namespace

TEST_CASE("the structural XML check rejects broken documents", "[plot]") {
  CHECK_NOTHROW(parseSvg("<svg a=\"1\"><g/><text>x &amp; y</text></svg>"));
  CHECK_THROWS(parseSvg("<svg><g></svg>"));
  CHECK_THROWS(parseSvg("<svg><text>a & b</text></svg>"));
  CHECK_THROWS(parseSvg("<svg a=1/>"));
  CHECK_THROWS(parseSvg("<svg/><svg/>"));
  CHECK_THROWS(parseSvg("<svg><text>a</svg></text>"));
}

TEST_CASE("a plot's SVG is well-formed and holds its title, axis labels and legend", "[plot]") {
  const std::string svg = samplePlot().toSvg();
  std::vector<Element> elements;
  REQUIRE_NOTHROW(elements = parseSvg(svg));
  REQUIRE(elements.front().name == "svg");
  CHECK(elements.front().attribute("xmlns") == "http://www.w3.org/2000/svg");
  CHECK(elements.front().attribute("width") == "720");
  CHECK(elements.front().attribute("height") == "480");
  CHECK(texts(withClass(elements, "title")) == std::vector<std::string>{"SNR vs samples"});
  CHECK(texts(withClass(elements, "axis-label-x")) == std::vector<std::string>{"samples (nonzero)"});
  CHECK(texts(withClass(elements, "axis-label-y")) == std::vector<std::string>{"SNR [dB]"});
  CHECK(texts(withClass(elements, "legend-label")) == std::vector<std::string>{"uniform", "adaptive"});
  // The background is white and the series are clipped to the plot area.
  CHECK(svg.find("fill=\"white\"") != std::string::npos);
  CHECK(countOf(svg, "<clipPath") == 1);
  CHECK(svg.find("clip-path=\"url(#") != std::string::npos);
  // The legend shows each series' style: the dashed one has a dashed sample.
  const std::vector<Element> legendLines = withClass(elements, "legend-line");
  REQUIRE(legendLines.size() == 2);
  CHECK(legendLines[0].attribute("stroke-dasharray").empty());
  CHECK_FALSE(legendLines[1].attribute("stroke-dasharray").empty());
  CHECK(legendLines[0].attribute("stroke") != legendLines[1].attribute("stroke"));
}

TEST_CASE("text in a plot is escaped for XML", "[plot]") {
  Plot plot = samplePlot();
  plot.title = "a <&> \"title\"";
  plot.xLabel = "x < 1 & y > 2";
  plot.series[0].label = "<&>";
  plot.markers.push_back({true, 2.5, "v_h's <edge>", "red\" onload=\"x"});
  const std::string svg = plot.toSvg();
  CHECK(svg.find("&lt;&amp;&gt;") != std::string::npos);
  CHECK(svg.find("<&>") == std::string::npos);
  std::vector<Element> elements;
  REQUIRE_NOTHROW(elements = parseSvg(svg));
  CHECK(texts(withClass(elements, "title")) == std::vector<std::string>{"a <&> \"title\""});
  CHECK(texts(withClass(elements, "axis-label-x")) == std::vector<std::string>{"x < 1 & y > 2"});
  CHECK(texts(withClass(elements, "legend-label")).front() == "<&>");
  CHECK(texts(withClass(elements, "reference-label")) == std::vector<std::string>{"v_h's <edge>"});
  // A colour cannot break out of its attribute.
  CHECK(withClass(elements, "reference").front().attribute("stroke") == "red\" onload=\"x");
}

TEST_CASE("each series with lines becomes one polyline, and markers one circle per point", "[plot]") {
  Plot plot = samplePlot();
  plot.series.push_back({"points only", {1, 2, 3}, {12, 13, 14}, "#000000", false, true, false});
  plot.series.push_back({"", {1, 4}, {5, 6}, "", true, false, false});
  const std::vector<Element> elements = parseSvg(plot.toSvg());
  const std::vector<Element> lines = withClass(elements, "series-line");
  REQUIRE(lines.size() == 3);
  CHECK(withClass(elements, "series-marker").size() == 4 + 4 + 3);
  // Dashed series are dashed; the unlabelled series is not in the legend.
  CHECK(lines[0].attribute("stroke-dasharray").empty());
  CHECK_FALSE(lines[1].attribute("stroke-dasharray").empty());
  CHECK(withClass(elements, "legend-label").size() == 3);
  // Series without a colour take distinct palette colours; a given colour is kept.
  const std::set<std::string> colours = {lines[0].attribute("stroke"), lines[1].attribute("stroke"),
                                         lines[2].attribute("stroke")};
  CHECK(colours.size() == 3);
  CHECK(withClass(elements, "series-marker")[8].attribute("fill") == "#000000");
}

TEST_CASE("a log axis puts its labelled ticks at powers of ten", "[plot]") {
  Plot plot;
  plot.logX = true;
  plot.logY = true;
  plot.series.push_back({"power law", {1, 10, 100, 1000, 10000}, {1e-3, 1e-2, 0.1, 1, 10}, "", true, true, false});
  const std::vector<Element> elements = parseSvg(plot.toSvg());

  const std::vector<Element> xTicks = withClass(elements, "tick-label-x");
  CHECK(texts(xTicks) == std::vector<std::string>{"1", "10", "100", "1000", "1e4"});
  const std::vector<Element> yTicks = withClass(elements, "tick-label-y");
  CHECK(texts(yTicks) == std::vector<std::string>{"0.001", "0.01", "0.1", "1", "10"});

  // Each decade label sits exactly over the data point at that power of ten.
  const std::vector<Element> circles = withClass(elements, "series-marker");
  REQUIRE(circles.size() == 5);
  REQUIRE(xTicks.size() == 5);
  for (std::size_t i = 0; i < 5; ++i)
    CHECK(xTicks[i].number("x") == Approx(circles[i].number("cx")).margin(kCoordinateMargin));
  // Decades are evenly spaced.
  const double decade = xTicks[1].number("x") - xTicks[0].number("x");
  CHECK(decade > 0.0);
  for (std::size_t i = 2; i < 5; ++i)
    CHECK(xTicks[i].number("x") - xTicks[i - 1].number("x") == Approx(decade).margin(2 * kCoordinateMargin));

  // Minor ticks 2..9 in each of the four full decades on each axis (and a few in the margins).
  std::size_t tickMarks = 0;
  for (const Element& e : elements)
    if (e.name == "line" && e.attribute("class").empty()) ++tickMarks;
  CHECK(tickMarks >= 2 * (5 + 4 * 8));
}

TEST_CASE("a log axis over less than a decade still gets labelled ticks", "[plot]") {
  Plot plot;
  plot.logY = true;
  plot.series.push_back({"", {0, 1}, {2, 7}, "", true, true, false});
  const std::vector<std::string> labels = texts(withClass(parseSvg(plot.toSvg()), "tick-label-y"));
  CHECK(labels.size() >= 2);
  plot.series[0].y = {1.01, 1.02};
  CHECK(texts(withClass(parseSvg(plot.toSvg()), "tick-label-y")).size() >= 2);
}

TEST_CASE("linear axes step by 1, 2 or 5 times a power of ten", "[plot]") {
  for (const double span : {0.37, 7.3, 42.0, 1234.0, 3e-5}) {
    Plot plot;
    plot.series.push_back({"", {0, span}, {-span, span}, "", true, true, false});
    const std::vector<Element> elements = parseSvg(plot.toSvg());
    for (const char* cls : {"tick-label-x", "tick-label-y"}) {
      const std::vector<Element> ticks = withClass(elements, cls);
      REQUIRE(ticks.size() >= 3);
      REQUIRE(ticks.size() <= 12);
      const double step = std::stod(ticks[1].text) - std::stod(ticks[0].text);
      REQUIRE(step > 0.0);
      const double mantissa = step / std::pow(10.0, std::floor(std::log10(step) + 1e-9));
      const bool niceStep =
          std::abs(mantissa - 1) < 1e-6 || std::abs(mantissa - 2) < 1e-6 || std::abs(mantissa - 5) < 1e-6;
      CHECK(niceStep);
      for (std::size_t i = 1; i < ticks.size(); ++i)
        CHECK(std::stod(ticks[i].text) - std::stod(ticks[i - 1].text) == Approx(step).epsilon(kTickValueEpsilon));
    }
  }
}

TEST_CASE("default ranges cover the data with a margin, and given ranges are kept", "[plot]") {
  Plot plot;
  plot.series.push_back({"", {0, 1, 2, 3}, {5, -5, 7, 1}, "", true, true, false});
  std::vector<Element> elements = parseSvg(plot.toSvg());
  Area area = plotArea(elements);
  for (const Element& c : withClass(elements, "series-marker")) {
    // 5% of the range is at least a few pixels inside the frame.
    CHECK(c.number("cx") > area.left + 10);
    CHECK(c.number("cx") < area.right - 10);
    CHECK(c.number("cy") > area.top + 10);
    CHECK(c.number("cy") < area.bottom - 10);
  }

  plot.xMin = 0.0;
  plot.xMax = 3.0;
  elements = parseSvg(plot.toSvg());
  area = plotArea(elements);
  const std::vector<Element> circles = withClass(elements, "series-marker");
  CHECK(circles.front().number("cx") == Approx(area.left).margin(kCoordinateMargin));
  CHECK(circles.back().number("cx") == Approx(area.right).margin(kCoordinateMargin));
}

TEST_CASE("non-finite points leave gaps and never write nan or inf into the SVG", "[plot]") {
  Plot plot;
  plot.series.push_back({"gappy", {0, 1, 2, kNaN, 4, 5, 6, 7}, {1, 2, kInf, 3, 4, 5, -kInf, 6}, "", true, true, false});
  plot.series.push_back({"nothing valid", {kNaN, kInf}, {1, 2}, "", true, true, false});
  plot.markers.push_back({true, kNaN, "lost", ""});
  const std::string svg = plot.toSvg();
  CHECK(lower(svg).find("nan") == std::string::npos);
  CHECK(lower(svg).find("inf") == std::string::npos);
  const std::vector<Element> elements = parseSvg(svg);
  // Runs 0-1 and 4-5 make lines; the lone point 7 gets only its marker.
  CHECK(withClass(elements, "series-line").size() == 2);
  CHECK(withClass(elements, "series-marker").size() == 5);
  CHECK(withClass(elements, "reference").empty());
}

TEST_CASE("a log axis skips zero and negative values", "[plot]") {
  Plot plot;
  plot.logX = true;
  plot.series.push_back({"", {-1, 0, 1, 10, 100}, {1, 2, 3, 4, 5}, "", true, true, false});
  const std::string svg = plot.toSvg();
  CHECK(lower(svg).find("nan") == std::string::npos);
  CHECK(lower(svg).find("inf") == std::string::npos);
  const std::vector<Element> elements = parseSvg(svg);
  CHECK(withClass(elements, "series-marker").size() == 3);
  CHECK(withClass(elements, "series-line").size() == 1);
}

TEST_CASE("a single point, constant data or no data still give a finite plot", "[plot]") {
  std::vector<Plot> plots(5);
  plots[0].series.push_back({"one", {3}, {4}, "", true, true, false});
  plots[1].series.push_back({"flat", {1, 2, 3}, {0, 0, 0}, "", true, true, false});
  plots[2].title = "empty";
  plots[3].logX = plots[3].logY = true;
  plots[3].series.push_back({"one", {100}, {0.5}, "", true, true, false});
  plots[4].series.push_back({"huge", {0, 1}, {1e300, -1e300}, "", true, true, false});
  for (const Plot& plot : plots) {
    const std::string svg = plot.toSvg();
    CHECK(lower(svg).find("nan") == std::string::npos);
    CHECK(lower(svg).find("inf") == std::string::npos);
    std::vector<Element> elements;
    REQUIRE_NOTHROW(elements = parseSvg(svg));
    CHECK(withClass(elements, "tick-label-x").size() >= 2);
    CHECK(withClass(elements, "tick-label-y").size() >= 2);
  }
}

TEST_CASE("reference markers are dashed lines with their label", "[plot]") {
  Plot plot = samplePlot();
  plot.markers.push_back({true, 2.5, "predicted v_h", ""});
  plot.markers.push_back({false, 22.0, "truth - 10 dB", "#aa0000"});
  plot.markers.push_back({true, 1e6, "far away", ""});  // widens the default x range to show it
  plot.xMax = 5.0;                                      // ... unless the range is given
  const std::vector<Element> elements = parseSvg(plot.toSvg());
  const std::vector<Element> lines = withClass(elements, "reference");
  REQUIRE(lines.size() == 2);
  for (const Element& line : lines) CHECK_FALSE(line.attribute("stroke-dasharray").empty());
  CHECK(lines[0].number("x1") == Approx(lines[0].number("x2")).margin(kCoordinateMargin));
  CHECK(lines[1].number("y1") == Approx(lines[1].number("y2")).margin(kCoordinateMargin));
  CHECK(lines[1].attribute("stroke") == "#aa0000");
  CHECK(texts(withClass(elements, "reference-label")) == std::vector<std::string>{"predicted v_h", "truth - 10 dB"});
}

TEST_CASE("bad plot parameters throw invalid_argument naming them", "[plot]") {
  Plot plot = samplePlot();
  plot.series[1].y.pop_back();
  REQUIRE_THROWS_AS(plot.toSvg(), std::invalid_argument);
  REQUIRE_THROWS_WITH(plot.toSvg(),
                      Catch::Contains("adaptive") && Catch::Contains("x has 4") && Catch::Contains("y has 3"));

  plot = samplePlot();
  plot.width = 63;
  REQUIRE_THROWS_AS(plot.toSvg(), std::invalid_argument);
  REQUIRE_THROWS_WITH(plot.toSvg(), Catch::Contains("63x480") && Catch::Contains("64"));
  plot.width = 64;
  plot.height = 64;
  CHECK_NOTHROW(parseSvg(plot.toSvg()));

  plot = samplePlot();
  plot.xMin = 3.0;
  plot.xMax = 3.0;
  REQUIRE_THROWS_AS(plot.toSvg(), std::invalid_argument);
  REQUIRE_THROWS_WITH(plot.toSvg(), Catch::Contains("xMin"));

  plot = samplePlot();
  plot.logY = true;
  plot.yMin = 0.0;
  REQUIRE_THROWS_AS(plot.toSvg(), std::invalid_argument);
  REQUIRE_THROWS_WITH(plot.toSvg(), Catch::Contains("yMin") && Catch::Contains("log"));

  plot = samplePlot();
  plot.xMax = kInf;
  REQUIRE_THROWS_AS(plot.toSvg(), std::invalid_argument);
}

TEST_CASE("one given end beyond the data still gives a drawable range", "[plot]") {
  Plot plot = samplePlot();
  plot.xMin = 10.0;  // all the data (x <= 4) lies left of it
  CHECK_NOTHROW(parseSvg(plot.toSvg()));
  plot.xMin.reset();
  plot.yMax = -100.0;
  CHECK_NOTHROW(parseSvg(plot.toSvg()));
}

TEST_CASE("the same plot gives the same bytes every time", "[plot]") {
  Plot plot = samplePlot();
  plot.logX = true;
  plot.markers.push_back({true, 2.0, "m", ""});
  const std::string first = plot.toSvg();
  const Plot copy = plot;
  CHECK(copy.toSvg() == first);
  CHECK(plot.toSvg() == first);
}

TEST_CASE("writePlot writes the SVG atomically, and a missing folder throws InputError leaving nothing", "[plot]") {
  const fs::path dir = freshFolder("write");
  const Plot plot = samplePlot();
  writePlot(plot, dir / "snr.svg");
  CHECK(readFile(dir / "snr.svg") == plot.toSvg());
  std::vector<fs::path> entries(fs::directory_iterator(dir), fs::directory_iterator{});
  CHECK(entries.size() == 1);  // no temporary left beside it

  const fs::path missing = dir / "missing";
  REQUIRE_THROWS_AS(writePlot(plot, missing / "snr.svg"), InputError);
  REQUIRE_THROWS_WITH(writePlot(plot, missing / "snr.svg"), Catch::Contains("missing"));
  CHECK_FALSE(fs::exists(missing));

  Plot bad = plot;
  bad.width = 10;
  REQUIRE_THROWS_AS(writePlot(bad, dir / "bad.svg"), std::invalid_argument);
  CHECK_FALSE(fs::exists(dir / "bad.svg"));
  entries.assign(fs::directory_iterator(dir), fs::directory_iterator{});
  CHECK(entries.size() == 1);
}

TEST_CASE("the legend goes to a corner that hides none of the data", "[plot]") {
  Plot plot;
  plot.series.push_back({"rising", {0, 1, 2, 3, 4}, {0, 1, 2, 3, 4}, "", true, true, false});
  const std::vector<Element> elements = parseSvg(plot.toSvg());
  const Area area = plotArea(elements);
  const std::vector<Element> labels = withClass(elements, "legend-label");
  REQUIRE(labels.size() == 1);
  // The diagonal fills the top-right and bottom-left corners: top left is the free one.
  CHECK(labels[0].number("x") < (area.left + area.right) / 2);
  CHECK(labels[0].number("y") < (area.top + area.bottom) / 2);
}
