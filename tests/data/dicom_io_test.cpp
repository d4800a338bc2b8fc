// The DICOM reader: pydicom's real test files (skipped when python3-pydicom is absent) and series
// written here with GDCM from a bundled volume (values, spacing, orientation, slice order).
#include "support/files.h"

#include <nyqvol/core/fwd.h>
#include <nyqvol/data/dicom.h>
#include <nyqvol/data/vdb_grid.h>
#include <nyqvol/data/volume.h>
#include <nyqvol/render/camera.h>
#include <nyqvol/render/ray_caster.h>
#include <nyqvol/theory/presets.h>
#include <nyqvol/theory/transfer_function.h>

#include <gdcmAttribute.h>
#include <gdcmImageWriter.h>
#include <gdcmItem.h>
#include <gdcmReader.h>
#include <gdcmSequenceOfFragments.h>
#include <gdcmSequenceOfItems.h>
#include <gdcmTrace.h>
#include <gdcmWriter.h>

#include <catch2/catch.hpp>

#include <algorithm>
#include <array>
#include <cstdint>
#include <functional>
#include <optional>
#include <random>
#include <set>

using namespace nyqvol;
using namespace nyqvol::test;
using Catch::Matchers::Contains;

namespace {

const fs::path kPydicom = "/usr/lib/python3/dist-packages/pydicom/data/test_files";

/// pydicom's files, or a skip message (Catch2 v2 has no SKIP).
bool havePydicom() {
  if (fs::is_directory(kPydicom)) return true;
  WARN("skipped: " << kPydicom << " is absent (install python3-pydicom)");
  return false;
}

/// Positions and spacings below are multiples of 1/4 written as short decimals, so DS strings
/// hold them exactly and world placements compare exactly.
constexpr double kExact = 0.0;
/// Origins reached by adding (n-1) * spacing back (a mirrored axis): rounding of a few ulps.
constexpr double kOriginMm = 1e-9;

std::string q(const fs::path& p) { return "'" + p.string() + "'"; }

float valueAt(const Volume& v, glm::ivec3 p) {
  return v.data().grid->getConstAccessor().getValue(openvdb::Coord(p.x, p.y, p.z));
}

/// One slice of a CT series: int16 pixels (x fastest), stored = (HU - intercept) / slope.
struct Slice {
  int cols = 0, rows = 0;
  std::vector<std::int16_t> pixels;
  glm::dvec3 position{0.0};
  glm::dvec3 rowDir{1, 0, 0}, colDir{0, 1, 0};
  glm::dvec2 spacing{1.0};  ///< column spacing (x), row spacing (y)
  double slope = 1.0, intercept = 0.0;
  int instance = 1;
  std::string seriesUid = "1.2.826.0.1.3680043.9.7777.1";
  std::string description = "nyqvol test";
  gdcm::TransferSyntax::TSType syntax = gdcm::TransferSyntax::ExplicitVRLittleEndian;
};

void writeSlice(const fs::path& file, const Slice& s) {
  gdcm::Trace::SetWarning(false);  // "No PhotometricInterpretation found" while it fills in the header
  gdcm::ImageWriter w;
  gdcm::Image& im = w.GetImage();
  im.SetNumberOfDimensions(2);
  im.SetDimension(0, unsigned(s.cols));
  im.SetDimension(1, unsigned(s.rows));
  im.SetPixelFormat(gdcm::PixelFormat::INT16);
  im.SetPhotometricInterpretation(gdcm::PhotometricInterpretation::MONOCHROME2);
  im.SetSpacing(0, s.spacing.x);
  im.SetSpacing(1, s.spacing.y);
  im.SetSpacing(2, 1.0);
  // Image::SetOrigin(const double*) keeps only as many values as the image has dimensions (2).
  for (unsigned a = 0; a < 3; ++a) im.SetOrigin(a, s.position[int(a)]);
  const double cosines[6] = {s.rowDir.x, s.rowDir.y, s.rowDir.z, s.colDir.x, s.colDir.y, s.colDir.z};
  im.SetDirectionCosines(cosines);
  im.SetSlope(s.slope);
  im.SetIntercept(s.intercept);
  im.SetTransferSyntax(s.syntax);
  gdcm::DataElement px(gdcm::Tag(0x7fe0, 0x0010));
  px.SetByteValue(reinterpret_cast<const char*>(s.pixels.data()), std::uint32_t(s.pixels.size() * 2));
  im.SetDataElement(px);
  gdcm::DataSet& ds = w.GetFile().GetDataSet();
  gdcm::Attribute<0x0008, 0x0016> sop;
  sop.SetValue("1.2.840.10008.5.1.4.1.1.2");  // CT Image Storage
  ds.Replace(sop.GetAsDataElement());
  gdcm::Attribute<0x0008, 0x0060> modality;
  modality.SetValue("CT");
  ds.Replace(modality.GetAsDataElement());
  gdcm::Attribute<0x0020, 0x000E> series;
  series.SetValue(s.seriesUid);
  ds.Replace(series.GetAsDataElement());
  gdcm::Attribute<0x0008, 0x103E> description;
  description.SetValue(s.description);
  ds.Replace(description.GetAsDataElement());
  gdcm::Attribute<0x0020, 0x0013> instance;
  instance.SetValue(s.instance);
  ds.Replace(instance.GetAsDataElement());
  w.SetFileName(file.c_str());
  REQUIRE(w.Write());
}

/// A corner of the tooth (uint8 0..255) with spacing and origin: the source of written series.
Volume toothCorner() {
  const Volume tooth = loadVolume(dataFile("tooth_103x94x161_uint8.raw"));
  const glm::ivec3 d(24, 20, 12), at(40, 36, 70);
  std::vector<float> v;
  for (int k = 0; k < d.z; ++k)
    for (int j = 0; j < d.y; ++j)
      for (int i = 0; i < d.x; ++i) v.push_back(valueAt(tooth, at + glm::ivec3(i, j, k)));
  // HU-like values through slope 2 and intercept -1000 (exact in float)
  for (float& x : v) x = 2.0f * x - 1000.0f;
  return makeDenseVolume(d, v, "tooth_corner", glm::dvec3(0.5, 0.75, 1.25), glm::dvec3(-100.0, 20.0, 7.5));
}

/// The source's world positions as one axial series (rows along +y, slices along +z), one file
/// per slice with shuffled names and instance numbers, so neither gives the order.
void writeAxialSeries(const Volume& src, const fs::path& dir, std::uint32_t seed = 7) {
  const glm::ivec3 d = src.dims();
  std::vector<int> names(std::size_t(d.z));
  for (int k = 0; k < d.z; ++k) names[std::size_t(k)] = k;
  std::shuffle(names.begin(), names.end(), std::mt19937(seed));
  for (int k = 0; k < d.z; ++k) {
    Slice s;
    s.cols = d.x;
    s.rows = d.y;
    s.slope = 2.0;
    s.intercept = -1000.0;
    for (int j = 0; j < d.y; ++j)
      for (int i = 0; i < d.x; ++i) s.pixels.push_back(std::int16_t((valueAt(src, {i, j, k}) + 1000.0f) / 2.0f));
    s.position = src.origin() + glm::dvec3(0, 0, k * src.spacing().z);
    s.spacing = glm::dvec2(src.spacing().x, src.spacing().y);
    s.instance = 100 - names[std::size_t(k)];
    writeSlice(dir / ("IM" + std::to_string(names[std::size_t(k)])), s);
  }
}

/// An axial series of n 4x3 slices 2 mm apart (slice k: pixels 100 k + n), files D0 .. D<n-1>.
void writeSmallSeries(const fs::path& dir, int n, gdcm::TransferSyntax::TSType syntax) {
  for (int k = 0; k < n; ++k) {
    Slice s;
    s.cols = 4;
    s.rows = 3;
    for (int p = 0; p < 12; ++p) s.pixels.push_back(std::int16_t(100 * k + p));
    s.position = glm::dvec3(0.0, 0.0, 2.0 * k);
    s.spacing = glm::dvec2(0.5, 0.75);
    s.syntax = syntax;
    writeSlice(dir / ("D" + std::to_string(k)), s);
  }
}

/// Reads a file with GDCM, lets change edit its data set and writes it back as it was encoded.
void rewrite(const fs::path& file, const std::function<void(gdcm::DataSet&)>& change) {
  gdcm::Reader r;
  r.SetFileName(file.c_str());
  REQUIRE(r.Read());
  gdcm::Writer w;
  w.SetFile(r.GetFile());
  change(w.GetFile().GetDataSet());
  w.SetFileName(file.c_str());
  REQUIRE(w.Write());
}

/// The data set of a file GDCM wrote, without the 128-byte preamble, "DICM" and the meta group:
/// what old archives hold (here implicit VR little endian, starting with group 0008).
std::string withoutPreamble(const std::string& bytes) {
  REQUIRE(bytes.size() > 144);
  REQUIRE(bytes.compare(128, 4, "DICM") == 0);
  REQUIRE(bytes.compare(132, 6, std::string("\x02\x00\x00\x00UL", 6)) == 0);  // (0002,0000) group length
  std::uint32_t length = 0;
  for (int b = 3; b >= 0; --b) length = length << 8 | std::uint8_t(bytes[140 + std::size_t(b)]);
  return bytes.substr(144 + length);
}

gdcm::DataElement sequenceOf(gdcm::Tag tag, const std::vector<gdcm::DataSet>& items) {
  gdcm::SmartPointer<gdcm::SequenceOfItems> sq = new gdcm::SequenceOfItems;
  sq->SetLengthToUndefined();
  for (const gdcm::DataSet& ds : items) {
    gdcm::Item item;
    item.SetVLToUndefined();
    item.SetNestedDataSet(ds);
    sq->AddItem(item);
  }
  gdcm::DataElement de(tag);
  de.SetVR(gdcm::VR::SQ);
  de.SetValue(*sq);
  de.SetVLToUndefined();
  return de;
}

template <std::uint16_t G, std::uint16_t E, typename V>
void put(gdcm::DataSet& ds, const V& value) {
  gdcm::Attribute<G, E> a;
  a.SetValue(value);
  ds.Replace(a.GetAsDataElement());
}

template <std::uint16_t G, std::uint16_t E, std::size_t N>
void putNumbers(gdcm::DataSet& ds, const std::array<double, N>& values) {
  gdcm::Attribute<G, E> a;
  a.SetValues(values.data(), unsigned(N));
  ds.Replace(a.GetAsDataElement());
}

/// A greyscale int16 file written element by element (gdcm::Writer: nothing filled in or
/// checked), with frames of cols x rows pixels; pixelBytes may hold less than the header says.
struct RawImage {
  std::string sopClass = "1.2.840.10008.5.1.4.1.1.2";  // CT Image Storage
  int cols = 0, rows = 0, frames = 1;
  std::string pixelBytes;
  std::function<void(gdcm::DataSet&)> more;  ///< further elements (functional groups)
};

void writeRawImage(const fs::path& file, const RawImage& im) {
  gdcm::Writer w;
  gdcm::DataSet& ds = w.GetFile().GetDataSet();
  put<0x0008, 0x0016>(ds, im.sopClass.c_str());
  put<0x0008, 0x0018>(ds, "1.2.826.0.1.3680043.9.7777.2.1");
  put<0x0008, 0x0060>(ds, "CT");
  put<0x0020, 0x000D>(ds, "1.2.826.0.1.3680043.9.7777.3");
  put<0x0020, 0x000E>(ds, "1.2.826.0.1.3680043.9.7777.4");
  put<0x0028, 0x0002>(ds, std::uint16_t(1));
  put<0x0028, 0x0004>(ds, "MONOCHROME2");
  if (im.frames != 1 || im.more) put<0x0028, 0x0008>(ds, im.frames);
  put<0x0028, 0x0010>(ds, std::uint16_t(im.rows));
  put<0x0028, 0x0011>(ds, std::uint16_t(im.cols));
  put<0x0028, 0x0100>(ds, std::uint16_t(16));
  put<0x0028, 0x0101>(ds, std::uint16_t(16));
  put<0x0028, 0x0102>(ds, std::uint16_t(15));
  put<0x0028, 0x0103>(ds, std::uint16_t(1));
  if (im.more) im.more(ds);
  gdcm::DataElement px(gdcm::Tag(0x7fe0, 0x0010));
  px.SetVR(gdcm::VR::OW);
  px.SetByteValue(im.pixelBytes.data(), std::uint32_t(im.pixelBytes.size()));
  ds.Replace(px);
  w.GetFile().GetHeader().SetDataSetTransferSyntax(gdcm::TransferSyntax::ExplicitVRLittleEndian);
  w.SetFileName(file.c_str());
  REQUIRE(w.Write());
}

/// The source's slices as the frames of one Enhanced CT file, listed from the top slice down,
/// placed by per-frame PlanePositionSequence items and the shared PixelMeasures and
/// PlaneOrientation items; editFrame may change a frame's position (or drop it: std::nullopt).
void writeEnhancedCt(const fs::path& file, const Volume& src,
                     const std::function<std::optional<glm::dvec3>(int, glm::dvec3)>& editFrame = {}) {
  const glm::ivec3 d = src.dims();
  RawImage im;
  im.sopClass = "1.2.840.10008.5.1.4.1.1.2.1";  // Enhanced CT Image Storage
  im.cols = d.x;
  im.rows = d.y;
  im.frames = d.z;
  for (int f = 0; f < d.z; ++f)
    for (int j = 0; j < d.y; ++j)
      for (int i = 0; i < d.x; ++i) {
        const auto v = std::int16_t(valueAt(src, {i, j, d.z - 1 - f}));
        im.pixelBytes.append(reinterpret_cast<const char*>(&v), 2);
      }
  im.more = [&](gdcm::DataSet& ds) {
    gdcm::DataSet measures, orientation, shared;
    putNumbers<0x0028, 0x0030>(measures, std::array<double, 2>{src.spacing().y, src.spacing().x});
    put<0x0018, 0x0050>(measures, src.spacing().z);
    putNumbers<0x0020, 0x0037>(orientation, std::array<double, 6>{1, 0, 0, 0, 1, 0});
    shared.Replace(sequenceOf(gdcm::Tag(0x0028, 0x9110), {measures}));
    shared.Replace(sequenceOf(gdcm::Tag(0x0020, 0x9116), {orientation}));
    ds.Replace(sequenceOf(gdcm::Tag(0x5200, 0x9229), {shared}));
    std::vector<gdcm::DataSet> frames;
    for (int f = 0; f < d.z; ++f) {
      std::optional<glm::dvec3> p = src.origin() + glm::dvec3(0, 0, (d.z - 1 - f) * src.spacing().z);
      if (editFrame) p = editFrame(f, *p);
      gdcm::DataSet frame;
      if (p) {
        gdcm::DataSet plane;
        putNumbers<0x0020, 0x0032>(plane, std::array<double, 3>{p->x, p->y, p->z});
        frame.Replace(sequenceOf(gdcm::Tag(0x0020, 0x9113), {plane}));
      }
      frames.push_back(frame);
    }
    ds.Replace(sequenceOf(gdcm::Tag(0x5200, 0x9230), frames));
  };
  writeRawImage(file, im);
}

void requireSameVoxels(const Volume& a, const Volume& b) {
  REQUIRE(a.dims() == b.dims());
  std::size_t differ = 0;
  for (int k = 0; k < a.dims().z; ++k)
    for (int j = 0; j < a.dims().y; ++j)
      for (int i = 0; i < a.dims().x; ++i)
        differ += valueAt(a, a.indexMin() + glm::ivec3(i, j, k)) != valueAt(b, b.indexMin() + glm::ivec3(i, j, k));
  CHECK(differ == 0);
}

}  // namespace

TEST_CASE("a CT series from pydicom's files loads in Hounsfield units with its spacing", "[dicom]") {
  if (!havePydicom()) return;
  const fs::path series = kPydicom / "dicomdirtests/98892001/CT5N";
  const Volume v = loadVolume(series);
  CHECK(v.dims() == glm::ivec3(16, 16, 5));
  CHECK(v.spacing().x == Approx(0.488281).epsilon(1e-12));
  CHECK(v.spacing().y == Approx(0.488281).epsilon(1e-12));
  CHECK(v.spacing().z == Approx(2.5).epsilon(1e-9));
  // Slices sorted by position (-1.2375 first), not by file name (2062 is the top slice at 8.7625)
  CHECK(v.origin().x == Approx(-72.199997).epsilon(1e-12));
  CHECK(v.origin().y == Approx(-143.0).epsilon(1e-12));
  CHECK(v.origin().z == Approx(-1.2375).epsilon(1e-9));
  // pydicom: pixel_array * RescaleSlope + RescaleIntercept, sorted by ImagePositionPatient z
  CHECK(valueAt(v, {0, 0, 0}) == -33.0f);
  CHECK(valueAt(v, {3, 8, 2}) == 23.0f);
  CHECK(valueAt(v, {9, 15, 4}) == -570.0f);
  CHECK(v.minValue() == -888.0f);
  CHECK(v.maxValue() == 85.0f);
  CHECK(v.name() == "CT5N");
}

TEST_CASE("a single CT file loads with its rescale, spacing and position", "[dicom]") {
  if (!havePydicom()) return;
  const Volume v = loadVolume(kPydicom / "CT_small.dcm");
  CHECK(v.dims() == glm::ivec3(128, 128, 1));
  CHECK(v.spacing().x == Approx(0.661468).epsilon(1e-12));
  CHECK(v.origin().x == Approx(-158.135803).epsilon(1e-12));
  CHECK(v.origin().z == Approx(-75.699997).epsilon(1e-12));
  CHECK(valueAt(v, {0, 0, 0}) == -849.0f);
  CHECK(valueAt(v, {32, 64, 0}) == 354.0f);
  CHECK(valueAt(v, {100, 10, 0}) == 203.0f);
}

TEST_CASE("every lossless transfer syntax of MR_small decodes to the same voxels", "[dicom]") {
  if (!havePydicom()) return;
  const Volume ref = loadVolume(kPydicom / "MR_small.dcm");
  CHECK(valueAt(ref, {20, 32, 0}) == 213.0f);
  CHECK(ref.minValue() == 127.0f);
  CHECK(ref.maxValue() == 2145.0f);
  for (const char* name : {"MR_small_bigendian.dcm", "MR_small_implicit.dcm", "MR_small_expb.dcm", "MR_small_RLE.dcm",
                           "MR_small_jpeg_ls_lossless.dcm", "MR_small_jp2klossless.dcm"}) {
    INFO(name);
    requireSameVoxels(loadVolume(kPydicom / name), ref);
  }
}

TEST_CASE("a folder of several series is listed and needs --series to load", "[dicom]") {
  if (!havePydicom()) return;
  const fs::path folder = kPydicom / "dicomdirtests/98892001";
  const std::vector<DicomSeriesInfo> list = listDicomSeries(folder);
  REQUIRE(list.size() == 2);
  const auto ct5 = std::find_if(list.begin(), list.end(), [](const DicomSeriesInfo& s) { return s.files == 5; });
  REQUIRE(ct5 != list.end());
  CHECK(ct5->modality == "CT");
  CHECK(ct5->dims == glm::ivec3(16, 16, 5));
  CHECK(ct5->spacingMm.z == Approx(2.5).epsilon(1e-9));
  CHECK(ct5->problem.empty());
  CHECK_THAT(ct5->transferSyntax, Contains("Explicit VR Little Endian"));
  const auto ct2 = std::find_if(list.begin(), list.end(), [](const DicomSeriesInfo& s) { return s.files == 2; });
  REQUIRE(ct2 != list.end());
  CHECK_THAT(ct2->problem, Contains("different orientations"));

  REQUIRE_THROWS_WITH(loadVolume(folder), Contains("--series") && Contains(ct5->uid));
  LoadOptions options;
  options.seriesUid = ct5->uid;
  CHECK(loadVolume(folder, options).dims() == glm::ivec3(16, 16, 5));
  options.seriesUid = ct2->uid;
  REQUIRE_THROWS_AS(loadVolume(folder, options), InputError);
  options.seriesUid = "1.2.3";
  REQUIRE_THROWS_WITH(loadVolume(folder, options), Contains("no series 1.2.3"));
}

TEST_CASE("a DICOMDIR lists the series of the files it references", "[dicom]") {
  if (!havePydicom()) return;
  const std::vector<DicomSeriesInfo> list = listDicomSeries(kPydicom / "dicomdirtests/DICOMDIR");
  CHECK(list.size() == 13);  // pydicom: 31 records with files, 13 image series
  LoadOptions options;
  for (const DicomSeriesInfo& s : list)
    if (s.files == 5) options.seriesUid = s.uid;
  REQUIRE(!options.seriesUid.empty());
  const Volume v = loadVolume(kPydicom / "dicomdirtests/DICOMDIR", options);
  CHECK(v.dims() == glm::ivec3(16, 16, 5));
  CHECK(valueAt(v, {3, 8, 2}) == 23.0f);
}

TEST_CASE("a series with uneven slice spacing is refused by name", "[dicom]") {
  if (!havePydicom()) return;
  // Slices at z -99.48, 103.02, 104.27, 105.52
  REQUIRE_THROWS_WITH(loadVolume(kPydicom / "dicomdirtests/77654033/CT2"),
                      Contains("not uniform") && Contains("does not resample"));
  const std::vector<DicomSeriesInfo> list = listDicomSeries(kPydicom / "dicomdirtests/77654033/CT2");
  REQUIRE(list.size() == 1);
  CHECK_THAT(list[0].problem, Contains("not uniform"));
}

TEST_CASE("pydicom's broken and non-image files are input errors, not crashes", "[dicom]") {
  if (!havePydicom()) return;
  REQUIRE_THROWS_WITH(loadVolume(kPydicom / "MR_truncated.dcm"), Contains("MR_truncated.dcm"));
  // (SC_rgb_jpeg.dcm, also colour, takes GDCM itself ~10 s to parse: not used here)
  REQUIRE_THROWS_WITH(loadVolume(kPydicom / "SC_rgb_rle.dcm"), Contains("colour"));
  REQUIRE_THROWS_WITH(loadVolume(kPydicom / "rtplan.dcm"), Contains("without an image"));
  REQUIRE_THROWS_WITH(loadVolume(kPydicom / "liver_1frame.dcm"), Contains("SINGLEBIT"));
}

TEST_CASE("a shuffled series written with GDCM loads back as its source volume", "[dicom]") {
  const fs::path dir = freshFolder("dicom_io", "axial");
  const Volume src = toothCorner();
  writeAxialSeries(src, dir);
  const Volume v = loadVolume(dir);
  CHECK(v.dims() == src.dims());
  CHECK(v.indexToWorld() == src.indexToWorld());
  requireSameVoxels(v, src);

  // The same picture, bit for bit.
  const TransferFunction tf = TransferFunction::load(resolveTransferFunction("ct_lung"));
  const glm::dvec3 lo = src.origin(), hi = src.origin() + glm::dvec3(src.dims() - 1) * src.spacing();
  const Camera camera = Camera::orbit(lo, hi, 30.0, 20.0, 1.0);
  RenderOptions options;
  options.step = UniformStep{0.5};
  const Image a = RayCaster(src, tf).render(camera, 32, 32, options).image;
  const Image b = RayCaster(v, tf).render(camera, 32, 32, options).image;
  REQUIRE(a.width() == b.width());
  std::size_t differ = 0, lit = 0;
  for (int y = 0; y < 32; ++y)
    for (int x = 0; x < 32; ++x) {
      differ += a.at(x, y) != b.at(x, y);
      lit += a.at(x, y).a > 0.0f;
    }
  CHECK(differ == 0);
  CHECK(lit > 100);  // the picture is not empty
}

TEST_CASE("a sagittal series with mirrored axes is reordered onto the world axes", "[dicom]") {
  const fs::path dir = freshFolder("dicom_io", "sagittal");
  const Volume src = toothCorner();
  const glm::ivec3 d = src.dims();
  const glm::dvec3 sp = src.spacing();
  // Columns along +y, rows along -z, slices along -x (normal = row x column = -x).
  for (int a = 0; a < d.x; ++a) {
    Slice s;
    s.cols = d.y;
    s.rows = d.z;
    s.rowDir = {0, 1, 0};
    s.colDir = {0, 0, -1};
    s.slope = 2.0;
    s.intercept = -1000.0;
    for (int j = 0; j < d.z; ++j)
      for (int i = 0; i < d.y; ++i)
        s.pixels.push_back(std::int16_t((valueAt(src, {a, i, d.z - 1 - j}) + 1000.0f) / 2.0f));
    s.position = src.origin() + glm::dvec3(a * sp.x, 0.0, (d.z - 1) * sp.z);
    s.spacing = glm::dvec2(sp.y, sp.z);
    writeSlice(dir / ("s" + std::to_string(a) + ".dcm"), s);
  }
  const std::vector<DicomSeriesInfo> list = listDicomSeries(dir);
  REQUIRE(list.size() == 1);
  CHECK(list[0].dims == glm::ivec3(d.y, d.z, d.x));  // file order
  const Volume v = loadVolume(dir);
  CHECK(v.dims() == d);
  for (int a = 0; a < 3; ++a) {
    CHECK(v.spacing()[a] == Approx(sp[a]).margin(kExact));
    CHECK(v.origin()[a] == Approx(src.origin()[a]).margin(kOriginMm));
  }
  const glm::dmat3 m(v.indexToWorld());
  CHECK(m == glm::dmat3(glm::dvec3(sp.x, 0, 0), glm::dvec3(0, sp.y, 0), glm::dvec3(0, 0, sp.z)));
  requireSameVoxels(v, src);
}

TEST_CASE("an oblique series keeps its orientation in the affine index-to-world map", "[dicom]") {
  const fs::path dir = freshFolder("dicom_io", "oblique");
  const double c = std::cos(0.5), s = std::sin(0.5);
  const glm::dvec3 r(c, s, 0.0), col(-s, c, 0.0);
  for (int k = 0; k < 3; ++k) {
    Slice sl;
    sl.cols = 4;
    sl.rows = 3;
    for (int n = 0; n < 12; ++n) sl.pixels.push_back(std::int16_t(100 * k + n));
    sl.rowDir = r;
    sl.colDir = col;
    sl.spacing = glm::dvec2(0.5, 0.75);
    sl.position = glm::dvec3(10.0, -5.0, 2.0 * k);
    writeSlice(dir / ("o" + std::to_string(2 - k)), sl);
  }
  const Volume v = loadVolume(dir);
  CHECK(v.dims() == glm::ivec3(4, 3, 3));
  const glm::dmat4& m = v.indexToWorld();
  constexpr double kCosineDigits = 1e-6;  // GDCM writes the cosines as DS strings
  for (int a = 0; a < 3; ++a) {
    CHECK(m[0][a] == Approx(0.5 * r[a]).margin(kCosineDigits));
    CHECK(m[1][a] == Approx(0.75 * col[a]).margin(kCosineDigits));
  }
  CHECK(glm::dvec3(m[2]) == glm::dvec3(0.0, 0.0, 2.0));
  CHECK(glm::dvec3(m[3]) == glm::dvec3(10.0, -5.0, 0.0));
  CHECK(valueAt(v, {1, 2, 0}) == 9.0f);
  CHECK(valueAt(v, {3, 0, 2}) == 203.0f);
}

TEST_CASE("written series with gaps, duplicates or mixed sizes are refused by name", "[dicom]") {
  const Volume src = toothCorner();
  SECTION("a missing slice") {
    const fs::path dir = freshFolder("dicom_io", "gap");
    writeAxialSeries(src, dir);
    fs::remove(dir / "IM5");
    REQUIRE_THROWS_WITH(loadVolume(dir), Contains("not uniform"));
  }
  SECTION("two slices at one position") {
    const fs::path dir = freshFolder("dicom_io", "duplicate");
    writeAxialSeries(src, dir);
    fs::copy_file(dir / "IM5", dir / "IM5copy");
    REQUIRE_THROWS_WITH(loadVolume(dir), Contains("same position"));
  }
  SECTION("a slice of another size") {
    const fs::path dir = freshFolder("dicom_io", "sizes");
    writeAxialSeries(src, dir);
    Slice s;
    s.cols = 2;
    s.rows = 2;
    s.pixels.assign(4, 0);
    s.position = src.origin() + glm::dvec3(0, 0, 100.0);
    writeSlice(dir / "odd", s);
    REQUIRE_THROWS_WITH(loadVolume(dir), Contains("differ in size"));
  }
  SECTION("an empty folder") {
    const fs::path dir = freshFolder("dicom_io", "empty");
    writeText(dir / "notes.txt", "no images here");
    REQUIRE_THROWS_WITH(loadVolume(dir), Contains("no DICOM image files"));
  }
}

TEST_CASE("truncated files and undecodable transfer syntaxes are input errors naming the file", "[dicom]") {
  const fs::path dir = freshFolder("dicom_io", "broken");
  Slice s;
  s.cols = 8;
  s.rows = 8;
  for (int n = 0; n < 64; ++n) s.pixels.push_back(std::int16_t(n));
  writeSlice(dir / "whole.dcm", s);
  const std::string bytes = slurp(dir / "whole.dcm");
  for (std::size_t keep : {bytes.size() - 10, bytes.size() / 2, std::size_t(300), std::size_t(140)}) {
    INFO("kept " << keep << " of " << bytes.size() << " bytes");
    writeText(dir / "cut.dcm", bytes.substr(0, keep));
    REQUIRE_THROWS_AS(loadVolume(dir / "cut.dcm"), InputError);
    REQUIRE_THROWS_WITH(loadVolume(dir / "cut.dcm"), Contains("cut.dcm"));
  }

  // MPEG-2 video: GDCM has no decoder for it
  gdcm::Trace::SetWarning(false);
  gdcm::ImageWriter w;
  gdcm::Image& im = w.GetImage();
  im.SetNumberOfDimensions(2);
  im.SetDimension(0, 8);
  im.SetDimension(1, 8);
  im.SetPixelFormat(gdcm::PixelFormat::UINT8);
  im.SetPhotometricInterpretation(gdcm::PhotometricInterpretation::MONOCHROME2);
  im.SetTransferSyntax(gdcm::TransferSyntax::MPEG2MainProfile);
  gdcm::SmartPointer<gdcm::SequenceOfFragments> frags = new gdcm::SequenceOfFragments;
  gdcm::Fragment frag;
  const std::string junk(64, '\x42');
  frag.SetByteValue(junk.data(), std::uint32_t(junk.size()));
  frags->AddFragment(frag);
  gdcm::DataElement px(gdcm::Tag(0x7fe0, 0x0010));
  px.SetValue(*frags);
  px.SetVLToUndefined();
  im.SetDataElement(px);
  w.SetFileName((dir / "mpeg.dcm").c_str());
  REQUIRE(w.Write());
  REQUIRE_THROWS_WITH(loadVolume(dir / "mpeg.dcm"), Contains("mpeg.dcm") && Contains("MPEG2"));
}

TEST_CASE("DICOM inputs are recognised by folder, name, extension or preamble", "[dicom]") {
  const fs::path dir = freshFolder("dicom_io", "detect");
  Slice s;
  s.cols = 2;
  s.rows = 2;
  s.pixels.assign(4, 7);
  writeSlice(dir / "noext", s);
  CHECK(isDicomInput(dir));
  CHECK(isDicomInput(dir / "noext"));
  CHECK(isDicomInput(dir / "DICOMDIR"));
  CHECK(isDicomInput(dir / "x.dcm"));
  CHECK(!isDicomInput(dir / "x.nrrd"));
  CHECK(!isDicomInput(dataFile("tooth_103x94x161_uint8.raw")));
  CHECK(loadVolume(dir / "noext").maxValue() == 7.0f);
  LoadOptions options;
  options.spacing = glm::dvec3(2.0);
  REQUIRE_THROWS_AS(loadVolume(dir / "noext", options), std::invalid_argument);
  LoadOptions series;
  series.seriesUid = "1.2";
  REQUIRE_THROWS_AS(loadVolume(dataFile("tooth_103x94x161_uint8.raw"), series), std::invalid_argument);
  REQUIRE_THROWS_AS(loadVolume(dir / "missing.dcm"), InputError);
}

TEST_CASE("a multi-frame RT dose file loads its frames with GDCM's grid offsets and dose scaling", "[dicom]") {
  if (!havePydicom()) return;
  const Volume v = loadVolume(kPydicom / "rtdose.dcm");
  CHECK(v.dims() == glm::ivec3(10, 10, 15));
  CHECK(v.spacing() == glm::dvec3(10.0, 10.0, 5.0));  // GridFrameOffsetVector 0, 5, ... 70
  CHECK(v.origin().z == Approx(-761.87).epsilon(1e-12));
  // pydicom: pixel_array * DoseGridScaling (1e-6), frames along z
  constexpr double kFloat = 1e-6;  // float32 voxels
  CHECK(valueAt(v, {0, 0, 0}) == Approx(1.249).epsilon(kFloat));
  CHECK(valueAt(v, {5, 3, 7}) == Approx(1.073).epsilon(kFloat));
  CHECK(v.minValue() == Approx(0.795).epsilon(kFloat));
  CHECK(v.maxValue() == Approx(1.254).epsilon(kFloat));
}

TEST_CASE("a deflated series places every file, and a deflated file that cannot be inflated is refused by name",
          "[dicom]") {
  const fs::path dir = freshFolder("dicom_io", "deflated");
  writeSmallSeries(dir, 12, gdcm::TransferSyntax::DeflatedExplicitVRLittleEndian);
  const Volume v = loadVolume(dir);
  CHECK(v.dims() == glm::ivec3(4, 3, 12));
  CHECK(v.spacing() == glm::dvec3(0.5, 0.75, 2.0));
  CHECK(valueAt(v, {1, 2, 11}) == 1109.0f);
  // The top slice's data set (after the meta group) replaced by bytes that do not inflate:
  // leaving it out would load 11 slices without a word.
  const std::string bytes = slurp(dir / "D11");
  const std::string inflatable = withoutPreamble(bytes);
  writeText(dir / "D11", bytes.substr(0, bytes.size() - inflatable.size()) + std::string(inflatable.size(), '\xFF'));
  REQUIRE_THROWS_WITH(loadVolume(dir), Contains(q(dir / "D11") + ": not a readable DICOM file"));
}

TEST_CASE("a corrupt or empty slice file in a series folder is refused by name unless skipped on request", "[dicom]") {
  const fs::path dir = freshFolder("dicom_io", "bad_files");
  const Volume src = toothCorner();
  writeAxialSeries(src, dir);
  writeText(dir / "IM_empty.dcm", "");
  REQUIRE_THROWS_WITH(loadVolume(dir),
                      Contains(q(dir / "IM_empty.dcm") + ": not a readable DICOM file (an empty file"));
  REQUIRE_THROWS_WITH(listDicomSeries(dir), Contains(q(dir / "IM_empty.dcm") + ": not a readable DICOM file"));
  fs::remove(dir / "IM_empty.dcm");
  // The preamble and "DICM", then bytes that are no data set.
  writeText(dir / "IM_corrupt", std::string(128, '\0') + "DICM" + std::string(200, '\xEE'));
  REQUIRE_THROWS_WITH(loadVolume(dir), Contains(q(dir / "IM_corrupt") + ": not a readable DICOM file ("));
  writeText(dir / "IM_empty.dcm", "");
  // A slice cut short inside its header: GDCM aborts on it (the scan goes on after it when skipping).
  writeText(dir / "IM_cut.dcm", slurp(dir / "IM3").substr(0, 300));
  REQUIRE_THROWS_WITH(loadVolume(dir), Contains(q(dir / "IM_cut.dcm") + ": GDCM stopped while reading it"));

  LoadOptions skip;
  skip.skipBadDicomFiles = true;
  const Volume v = loadVolume(dir, skip);
  CHECK(v.dims() == src.dims());
  requireSameVoxels(v, src);
  CHECK_THAT(v.loadNote(), Contains("skipped 3 unreadable DICOM files") && Contains("IM_empty.dcm") &&
                               Contains("IM_corrupt") && Contains("IM_cut.dcm' (GDCM stopped"));
  CHECK(listDicomSeries(dir, true).size() == 1);
}

TEST_CASE("an enhanced CT file's frames are placed by their functional groups whichever way they are listed",
          "[dicom]") {
  const fs::path dir = freshFolder("dicom_io", "enhanced");
  const Volume src = toothCorner();
  writeEnhancedCt(dir / "enhanced.dcm", src);  // frames from the top slice down
  const Volume v = loadVolume(dir / "enhanced.dcm");
  CHECK(v.dims() == src.dims());
  CHECK(v.indexToWorld() == src.indexToWorld());  // positive spacing, origin at the lowest frame
  CHECK(v.loadNote().empty());
  requireSameVoxels(v, src);
  CHECK(loadVolume(dir).dims() == src.dims());  // its folder too
}

TEST_CASE("enhanced files with uneven, unplaced or missing frame positions are refused by name", "[dicom]") {
  const fs::path dir = freshFolder("dicom_io", "enhanced_bad");
  const Volume src = toothCorner();
  const fs::path file = dir / "enhanced.dcm";
  SECTION("uneven frames") {
    writeEnhancedCt(file, src, [](int f, glm::dvec3 p) -> std::optional<glm::dvec3> {
      return f == 4 ? p + glm::dvec3(0, 0, 0.5) : p;
    });
    REQUIRE_THROWS_WITH(loadVolume(file), Contains(q(file)) && Contains("not uniform") && Contains("frame 5"));
  }
  SECTION("two frames at one position") {
    writeEnhancedCt(file, src, [&](int f, glm::dvec3 p) -> std::optional<glm::dvec3> {
      return f == 4 ? p + glm::dvec3(0, 0, src.spacing().z) : p;
    });
    REQUIRE_THROWS_WITH(loadVolume(file), Contains("same position"));
  }
  SECTION("a frame without a position") {
    writeEnhancedCt(file, src, [](int f, glm::dvec3 p) -> std::optional<glm::dvec3> {
      if (f == 2) return std::nullopt;
      return p;
    });
    REQUIRE_THROWS_WITH(loadVolume(file), Contains(q(file) + ": frame 3 has no usable ImagePositionPatient") &&
                                              Contains("cannot be placed"));
  }
  SECTION("no per-frame functional groups") {
    RawImage im;
    im.sopClass = "1.2.840.10008.5.1.4.1.1.4.1";  // Enhanced MR Image Storage
    im.cols = 2;
    im.rows = 2;
    im.frames = 3;
    im.pixelBytes.assign(24, '\0');
    writeRawImage(file, im);
    REQUIRE_THROWS_WITH(loadVolume(file),
                        Contains(q(file)) && Contains("without a PerFrameFunctionalGroupsSequence (5200,9230)"));
  }
}

TEST_CASE("files without the preamble are recognised and a folder of them loads as a series", "[dicom]") {
  const fs::path written = freshFolder("dicom_io", "with_preamble"), dir = freshFolder("dicom_io", "no_preamble");
  const Volume src = toothCorner();
  const glm::ivec3 d = src.dims();
  for (int k = 0; k < d.z; ++k) {
    Slice s;
    s.cols = d.x;
    s.rows = d.y;
    for (int j = 0; j < d.y; ++j)
      for (int i = 0; i < d.x; ++i) s.pixels.push_back(std::int16_t(valueAt(src, {i, j, k})));
    s.position = src.origin() + glm::dvec3(0, 0, k * src.spacing().z);
    s.spacing = glm::dvec2(src.spacing().x, src.spacing().y);
    s.syntax = gdcm::TransferSyntax::ImplicitVRLittleEndian;
    writeSlice(written / ("s" + std::to_string(k)), s);
    const std::string bare = withoutPreamble(slurp(written / ("s" + std::to_string(k))));
    REQUIRE(bare.compare(0, 2, std::string("\x08\x00", 2)) == 0);  // starts with group 0008
    writeText(dir / ("mr." + std::to_string(100 + k).substr(1)), bare);
  }
  CHECK(isDicomInput(dir / "mr.00"));
  const Volume one = loadVolume(dir / "mr.03");
  CHECK(one.dims() == glm::ivec3(d.x, d.y, 1));
  CHECK(valueAt(one, {5, 7, 0}) == valueAt(src, {5, 7, 3}));
  const Volume v = loadVolume(dir);
  CHECK(v.indexToWorld() == src.indexToWorld());
  requireSameVoxels(v, src);

  // Other files are not taken for DICOM.
  writeText(dir / "notes", "slice thickness 1.25 mm\n");
  CHECK(!isDicomInput(dir / "notes"));
  std::string binary;
  for (int n = 0; n < 600; ++n) binary += char(std::uint8_t(n * 37 + 8));
  writeText(dir / "binary", std::string("\x08\x00", 2) + binary);
  CHECK(!isDicomInput(dir / "binary"));
  CHECK(loadVolume(dir).dims() == d);  // neither is a candidate of the folder
}

TEST_CASE("a header of far more pixels than its pixel data holds names the mismatch", "[dicom]") {
  const fs::path dir = freshFolder("dicom_io", "huge_header");
  RawImage im;
  im.cols = 65535;
  im.rows = 65535;
  im.pixelBytes.assign(8, '\x01');
  writeRawImage(dir / "huge.dcm", im);
  REQUIRE_THROWS_WITH(loadVolume(dir / "huge.dcm"),
                      Contains(q(dir / "huge.dcm") + ": pixel data holds 8 bytes, but 65535x65535x1 of 16-bit needs " +
                               std::to_string(65535ull * 65535ull * 2ull)));
}

TEST_CASE("a series without PixelSpacing loads at 1 mm and says so in its load note", "[dicom]") {
  const fs::path dir = freshFolder("dicom_io", "no_spacing");
  writeSmallSeries(dir, 3, gdcm::TransferSyntax::ExplicitVRLittleEndian);
  CHECK(loadVolume(dir).loadNote().empty());
  for (int k = 0; k < 3; ++k)
    rewrite(dir / ("D" + std::to_string(k)), [](gdcm::DataSet& ds) { ds.Remove(gdcm::Tag(0x0028, 0x0030)); });
  const Volume v = loadVolume(dir);
  CHECK(v.spacing() == glm::dvec3(1.0, 1.0, 2.0));
  CHECK_THAT(v.loadNote(), Contains("PixelSpacing missing: 1 mm assumed"));
  CHECK_THAT(loadVolume(dir / "D1").loadNote(), Contains("PixelSpacing missing: 1 mm assumed"));
}

TEST_CASE("every file a DICOM load reads is one of the volume's input files", "[dicom]") {
  const fs::path dir = freshFolder("dicom_io", "inputs");
  writeSmallSeries(dir, 4, gdcm::TransferSyntax::ExplicitVRLittleEndian);
  std::set<fs::path> expected;
  for (int k = 0; k < 4; ++k) expected.insert(dir / ("D" + std::to_string(k)));
  const std::vector<fs::path> files = loadVolume(dir).inputFiles();
  CHECK(std::set<fs::path>(files.begin(), files.end()) == expected);
  CHECK(loadVolume(dir / "D2").inputFiles() == std::vector<fs::path>{dir / "D2"});

  if (!havePydicom()) return;
  const fs::path dicomdir = kPydicom / "dicomdirtests/DICOMDIR";
  LoadOptions options;
  for (const DicomSeriesInfo& s : listDicomSeries(dicomdir))
    if (s.files == 5) options.seriesUid = s.uid;
  const std::vector<fs::path> read = loadVolume(dicomdir, options).inputFiles();
  CHECK(std::count(read.begin(), read.end(), dicomdir) == 1);
  CHECK(read.size() == 32);  // the DICOMDIR and its 31 referenced files
  for (const fs::path& f : read) CHECK(fs::is_regular_file(f));
}
