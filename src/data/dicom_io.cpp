// DICOM series through GDCM: finding the image files, grouping them by series, ordering slices
// along their normal, and decoding pixel data into a Volume.
//
// GDCM runs in a forked child process (core/isolated_process.h). Debian builds GDCM with its
// assertions on, and malformed input (a file cut short, a broken sequence) trips them: an abort()
// that would take the whole program down. The child does every GDCM call (scanning tags, reading
// DICOMDIRs, decoding pixel data) and streams its results back through a pipe; a child that dies
// is reported as an InputError naming the file it was reading. The parent never calls GDCM.
#include "data/dicom_io.h"
#include "core/isolated_process.h"
#include "data/format_names.h"
#include "data/readers.h"
#include "plugins/plugin_api.h"

#include <nyqvol/core/io.h>
#include <nyqvol/data/vdb_grid.h>

#include <gdcmDataSet.h>
#include <gdcmImage.h>
#include <gdcmImageReader.h>
#include <gdcmReader.h>
#include <gdcmScanner.h>
#include <gdcmSequenceOfItems.h>
#include <gdcmStringFilter.h>
#include <gdcmTrace.h>
#include <gdcmUIDs.h>

#include <openvdb/tools/Dense.h>

#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <functional>
#include <limits>
#include <map>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>
#include <string_view>
#include <tuple>
#include <vector>

namespace nyqvol {

namespace fs = std::filesystem;

namespace {

std::string quoted(const fs::path& p) { return "'" + p.string() + "'"; }

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return char(std::tolower(c)); });
  return s;
}

std::string trim(std::string_view s) {
  const auto notSpace = [](char c) { return c != ' ' && c != '\0' && c != '\t' && c != '\r' && c != '\n'; };
  const auto b = std::find_if(s.begin(), s.end(), notSpace);
  const auto e = std::find_if(s.rbegin(), s.rend(), notSpace).base();
  return b < e ? std::string(b, e) : std::string();
}

std::string numberText(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

/// Files a folder may hold before we refuse to scan it (a mistyped path to a whole disk).
constexpr std::size_t kMaxFiles = 200000;
/// Cosines closer than this to 0 or 1 count as axis aligned: the slice stack is then reordered
/// onto the world axes exactly (an off-axis cosine of 1e-4 moves a point 500 mm away by 0.05 mm,
/// far below a voxel); anything more oblique goes through the affine index-to-world map.
constexpr double kAxisAlignedTolerance = 1e-4;
/// Largest distance of a slice from where uniform spacing puts it, as a fraction of the spacing:
/// positions are printed with 4 to 6 decimals, so real stacks agree far better than this.
constexpr double kSliceSpacingTolerance = 0.01;
/// Orientation cosines of the slices of one stack must agree to this.
constexpr double kSameOrientationTolerance = 1e-4;

// ---- The child process and its records --------------------------------------------------------

// File: the file the child works on now; Started: the index of that file (scanning); Bad: a file
// the scan cannot read, with why; Frames: an enhanced multi-frame file's functional groups.
enum class Record : char {
  File = 'F',
  Error = 'E',
  Result = 'R',
  Geometry = 'G',
  Values = 'V',
  Started = 'S',
  Bad = 'B',
  Frames = 'M'
};

using isolation::Channel;
using isolation::Packer;
using isolation::Unpacker;
static_assert(char(Record::File) == isolation::kFileRecord && char(Record::Error) == isolation::kErrorRecord,
              "the isolation layer reads these two records itself");

/// Runs work (which calls GDCM) in a forked child (core/isolated_process.h) and hands each
/// Result/Geometry/Values record it sends to onRecord.
void runIsolated(const fs::path& shown, const std::function<void(const Channel&)>& work,
                 const std::function<void(Record, std::string_view)>& onRecord) {
  static const isolation::Isolated gdcmReader{"the DICOM reader", "GDCM", [] {
                                                gdcm::Trace::SetDebug(false);
                                                gdcm::Trace::SetWarning(false);
                                                gdcm::Trace::SetError(false);
                                              }};
  isolation::runIsolated(shown, gdcmReader, work,
                         [&](char type, std::string_view payload) { onRecord(Record(type), payload); });
}

// ---- Scanning ---------------------------------------------------------------------------------

enum Field : std::size_t {
  kSeriesUid,
  kDescription,
  kModality,
  kRows,
  kColumns,
  kFrames,
  kPosition,
  kOrientation,
  kPixelSpacing,
  kImagerPixelSpacing,
  kSliceThickness,
  kSpacingBetweenSlices,
  kTransferSyntax,
  kSamplesPerPixel,
  kSopClass,
  kSopClassUid,
  kFieldCount
};

const std::array<gdcm::Tag, kFieldCount>& fieldTags() {
  static const std::array<gdcm::Tag, kFieldCount> tags = {
      gdcm::Tag(0x0020, 0x000E), gdcm::Tag(0x0008, 0x103E), gdcm::Tag(0x0008, 0x0060), gdcm::Tag(0x0028, 0x0010),
      gdcm::Tag(0x0028, 0x0011), gdcm::Tag(0x0028, 0x0008), gdcm::Tag(0x0020, 0x0032), gdcm::Tag(0x0020, 0x0037),
      gdcm::Tag(0x0028, 0x0030), gdcm::Tag(0x0018, 0x1164), gdcm::Tag(0x0018, 0x0050), gdcm::Tag(0x0018, 0x0088),
      gdcm::Tag(0x0002, 0x0010), gdcm::Tag(0x0028, 0x0002), gdcm::Tag(0x0002, 0x0002), gdcm::Tag(0x0008, 0x0016)};
  return tags;
}

/// Media Storage Directory Storage: the SOP class of a DICOMDIR.
constexpr const char* kDicomdirClass = "1.2.840.10008.1.3.10";

/// SOP classes whose frames are placed by functional groups (PerFrameFunctionalGroupsSequence):
/// the enhanced and legacy converted enhanced CT, MR and PET images.
bool isEnhancedClass(const std::string& uid) {
  static const char* const kEnhanced[] = {"1.2.840.10008.5.1.4.1.1.2.1", "1.2.840.10008.5.1.4.1.1.2.2",
                                          "1.2.840.10008.5.1.4.1.1.4.1", "1.2.840.10008.5.1.4.1.1.4.3",
                                          "1.2.840.10008.5.1.4.1.1.4.4", "1.2.840.10008.5.1.4.1.1.128.1",
                                          "1.2.840.10008.5.1.4.1.1.130"};
  return std::find(std::begin(kEnhanced), std::end(kEnhanced), uid) != std::end(kEnhanced);
}

/// What the scan found in one file.
struct Instance {
  fs::path file;
  bool dicom = false;   ///< GDCM could read its header
  std::string problem;  ///< why it is not a readable DICOM file (empty when it is)
  std::array<std::optional<std::string>, kFieldCount> values;

  std::string text(Field f) const { return values[f] ? trim(*values[f]) : std::string(); }
  /// Rows and columns make an image; old (ACR-NEMA style) files may lack a SeriesInstanceUID and
  /// then form the series "" of their folder.
  bool isImage() const { return dicom && !text(kRows).empty() && !text(kColumns).empty(); }
  bool isDicomdir() const { return dicom && text(kSopClass) == kDicomdirClass; }
  bool isEnhanced() const { return isEnhancedClass(text(kSopClassUid)) || isEnhancedClass(text(kSopClass)); }
};

/// Numbers of a multi-valued DS/IS string ("a\b\c"); std::nullopt unless exactly count finite ones.
std::optional<std::vector<double>> numbers(const std::string& s, std::size_t count) {
  std::vector<double> out;
  std::size_t start = 0;
  while (start <= s.size()) {
    const auto end = std::min(s.find('\\', start), s.size());
    const std::string part = trim(std::string_view(s).substr(start, end - start));
    if (part.empty()) return std::nullopt;
    char* stop = nullptr;
    errno = 0;
    const double v = std::strtod(part.c_str(), &stop);
    if (stop != part.c_str() + part.size() || errno == ERANGE || !std::isfinite(v)) return std::nullopt;
    out.push_back(v);
    start = end + 1;
  }
  if (out.size() != count) return std::nullopt;
  return out;
}

std::optional<double> number(const Instance& in, Field f) {
  const auto v = numbers(in.text(f), 1);
  if (!v) return std::nullopt;
  return (*v)[0];
}

/// A positive whole number field (rows, columns, frames), or std::nullopt.
std::optional<int> count(const Instance& in, Field f) {
  const auto v = number(in, f);
  if (!v || !(*v >= 1.0 && *v <= 1e9) || *v != std::floor(*v)) return std::nullopt;
  return int(*v);
}

std::string transferSyntaxName(const std::string& uid) {
  if (uid.empty()) return "unknown transfer syntax";
  gdcm::UIDs known;
  if (known.SetFromUID(uid.c_str()) && known.GetName() && *known.GetName())
    return std::string(known.GetName()) + " (" + uid + ")";
  return "transfer syntax " + uid;
}

/// In the child: the header fields of file i, sent as a Result record, or a Bad record saying why
/// it cannot be read. GDCM's Scanner reads up to the last tag asked for; when it fails (or leaves
/// a deflated file's data set unread) the whole file is read instead, so that no file that GDCM
/// can read is left out of its series.
void scanFile(const Channel& channel, std::size_t i, const fs::path& file) {
  const std::string name = file.string();
  auto bad = [&](const std::string& why) {
    Packer p;
    p.u64(i);
    p.str(why);
    channel.send(Record::Bad, p.out);
  };
  std::error_code ec;
  const fs::file_status st = fs::status(file, ec);
  if (ec || !fs::exists(st)) return bad("no such file");
  if (!fs::is_regular_file(st)) return bad("not a regular file");
  const std::uintmax_t size = fs::file_size(file, ec);
  if (!ec && size == 0) return bad("an empty file, 0 bytes");
  {
    gdcm::Scanner scanner;
    for (const gdcm::Tag& t : fieldTags()) scanner.AddTag(t);
    if (scanner.Scan({name}) && scanner.IsKey(name.c_str())) {
      const char* ts = scanner.GetValue(name.c_str(), fieldTags()[kTransferSyntax]);
      const bool deflated = ts && trim(ts) == "1.2.840.10008.1.2.1.99";
      const bool partial = !scanner.GetValue(name.c_str(), fieldTags()[kSeriesUid]) ||
                           !scanner.GetValue(name.c_str(), fieldTags()[kRows]);
      if (!deflated || !partial) {
        Packer p;
        p.u64(i);
        for (const gdcm::Tag& t : fieldTags()) p.optStr(scanner.GetValue(name.c_str(), t));
        channel.send(Record::Result, p.out);
        return;
      }
    }
  }
  gdcm::Reader reader;
  reader.SetFileName(name.c_str());
  if (!reader.Read()) return bad("GDCM cannot read its header");
  const gdcm::File& f = reader.GetFile();
  gdcm::StringFilter strings;
  strings.SetFile(f);
  Packer p;
  p.u64(i);
  for (const gdcm::Tag& t : fieldTags()) {
    const bool present = t.GetGroup() == 0x0002 ? f.GetHeader().FindDataElement(t) : f.GetDataSet().FindDataElement(t);
    p.optStr(present ? std::optional<std::string>(strings.ToString(t)) : std::nullopt);
  }
  channel.send(Record::Result, p.out);
}

/// The header fields of files (Instance::dicom), or why a file cannot be read
/// (Instance::problem). With skipCrashes, a file that makes GDCM stop (an abort on malformed data)
/// is marked unreadable and the scan goes on with the next one; otherwise that is an InputError.
std::vector<Instance> scanFiles(const fs::path& shown, const std::vector<fs::path>& files, bool skipCrashes = false) {
  std::vector<Instance> out(files.size());
  for (std::size_t i = 0; i < files.size(); ++i) out[i].file = files[i];
  std::size_t from = 0;
  while (from < files.size()) {
    std::optional<std::size_t> started;
    try {
      runIsolated(
          shown,
          [&](const Channel& channel) {
            for (std::size_t i = from; i < files.size(); ++i) {
              channel.send(Record::File, files[i].string());
              Packer s;
              s.u64(i);
              channel.send(Record::Started, s.out);
              scanFile(channel, i, files[i]);
            }
          },
          [&](Record type, std::string_view payload) {
            Unpacker u{payload};
            const std::uint64_t i = u.u64();
            if (i >= out.size()) throw std::logic_error("DICOM reader: bad file index from the GDCM process");
            if (type == Record::Started) {
              started = std::size_t(i);
            } else if (type == Record::Bad) {
              out[i].problem = u.str();
            } else {
              out[i].dicom = true;
              for (auto& v : out[i].values) v = u.optStr();
            }
          });
      from = files.size();
    } catch (const InputError& e) {
      if (!skipCrashes || !started) throw;
      // "'<file>': GDCM stopped while reading it (...)": kept without the file's name
      std::string why = e.what();
      const std::string prefix = quoted(files[*started]) + ": ";
      if (why.compare(0, prefix.size(), prefix) == 0) why = why.substr(prefix.size());
      out[*started].problem = why;
      from = *started + 1;
    }
  }
  return out;
}

/// The files a DICOMDIR references (ReferencedFileID of its directory records), resolved against
/// its folder; an ID that is absolute or climbs out with ".." is refused.
std::vector<fs::path> dicomdirFiles(const fs::path& dicomdir) {
  std::vector<std::string> ids;
  runIsolated(
      dicomdir,
      [&](const Channel& channel) {
        channel.send(Record::File, dicomdir.string());
        const InputFile input(dicomdir);
        std::istringstream stream(input.readAll());
        gdcm::Reader reader;
        reader.SetStream(stream);
        if (!reader.Read()) throw InputError(quoted(dicomdir) + ": GDCM cannot read it as a DICOMDIR");
        const gdcm::DataSet& ds = reader.GetFile().GetDataSet();
        const gdcm::Tag records(0x0004, 0x1220), fileId(0x0004, 0x1500);
        if (!ds.FindDataElement(records))
          throw InputError(quoted(dicomdir) + ": a DICOMDIR without a Directory Record Sequence (0004,1220)");
        const gdcm::SmartPointer<gdcm::SequenceOfItems> items = ds.GetDataElement(records).GetValueAsSQ();
        if (!items) return;
        for (gdcm::SequenceOfItems::SizeType n = 1; n <= items->GetNumberOfItems(); ++n) {
          const gdcm::DataSet& item = items->GetItem(n).GetNestedDataSet();
          if (!item.FindDataElement(fileId)) continue;
          const gdcm::ByteValue* bv = item.GetDataElement(fileId).GetByteValue();
          if (!bv || bv->GetLength() == 0) continue;
          channel.send(Record::Result, std::string_view(bv->GetPointer(), bv->GetLength()));
        }
      },
      [&](Record, std::string_view payload) { ids.push_back(trim(payload)); });
  const fs::path base = dicomdir.parent_path();
  std::vector<fs::path> files;
  for (const std::string& id : ids) {
    fs::path rel;
    std::size_t start = 0;
    while (start <= id.size()) {
      const auto end = std::min(id.find('\\', start), id.size());
      const std::string part = trim(std::string_view(id).substr(start, end - start));
      if (part.empty() || part == "." || part == ".." || part.find('/') != std::string::npos)
        throw InputError(quoted(dicomdir) + ": Referenced File ID '" + id +
                         "' is not a relative path inside the DICOMDIR's folder");
      rel /= part;
      start = end + 1;
    }
    fs::path file = base / rel;
    // Media written on other systems may have changed the case of names (IDs are upper case).
    if (!fs::exists(file) && fs::exists(base / lower(rel.string()))) file = base / lower(rel.string());
    files.push_back(file);
  }
  return files;
}

using readers::hasDicmPreamble;
using readers::hasDicomExtension;
using readers::isDicomdirName;
using readers::looksLikeDicomWithoutPreamble;

/// What gatherInstances() found.
struct Gathered {
  std::vector<Instance> instances;
  /// Every file read to find them besides the path itself: a folder's candidate files, a
  /// DICOMDIR's referenced files (Volume::inputFiles()).
  std::vector<fs::path> read;
  /// With skipBad: which unreadable files were left out (for the load note); empty when none.
  std::string skipped;
};

/// Refuses the unreadable files among found (or, with skipBad, leaves them out and says so in
/// Gathered::skipped): a file with the preamble, a DICOM extension or a DICOMDIR entry that GDCM
/// cannot read, or reads as neither an image nor any DICOM object (no SOP class), is not
/// silently dropped from its series.
Gathered checkReadable(std::vector<Instance> found, bool skipBad) {
  Gathered g;
  std::size_t skipped = 0;
  for (Instance& in : found) {
    g.read.push_back(in.file);
    if (in.problem.empty() && in.dicom && !in.isImage() && in.text(kSopClass).empty() && in.text(kSopClassUid).empty())
      in.problem = "neither an image nor a DICOM object with a SOP Class UID";
    if (in.problem.empty()) continue;
    if (!skipBad) throw InputError(quoted(in.file) + ": not a readable DICOM file (" + in.problem + ")");
    in.dicom = false;
    if (++skipped <= 3) g.skipped += (g.skipped.empty() ? "" : ", ") + quoted(in.file) + " (" + in.problem + ")";
  }
  if (skipped > 3) g.skipped += " and " + std::to_string(skipped - 3) + " more";
  if (skipped > 0)
    g.skipped =
        "skipped " + std::to_string(skipped) + " unreadable DICOM file" + (skipped > 1 ? "s" : "") + ": " + g.skipped;
  g.instances = std::move(found);
  return g;
}

/// Everything a path holds that may be a DICOM image: a folder's files (recursively) with the
/// preamble, a DICOM extension or a DICOM start without the preamble, a DICOMDIR's referenced
/// files, or the file itself. Unreadable ones are refused by name unless skipBad.
Gathered gatherInstances(const fs::path& path, bool skipBad) {
  std::error_code ec;
  const fs::file_status st = fs::status(path, ec);
  if (ec || !fs::exists(st)) throw InputError(quoted(path) + ": cannot open (no such file or folder)");
  if (fs::is_directory(st)) {
    std::vector<fs::path> files;
    std::size_t seen = 0;
    fs::recursive_directory_iterator it(path, fs::directory_options::skip_permission_denied, ec), end;
    if (ec) throw InputError(quoted(path) + ": cannot list the folder (" + ec.message() + ")");
    for (; it != end; it.increment(ec)) {
      if (ec) throw InputError(quoted(path) + ": cannot list the folder (" + ec.message() + ")");
      std::error_code fec;
      if (!it->is_regular_file(fec) || isDicomdirName(it->path())) continue;
      if (++seen > kMaxFiles)
        throw InputError(quoted(path) + ": holds more than " + std::to_string(kMaxFiles) +
                         " files; point at the folder of one series");
      if (hasDicmPreamble(it->path()) || hasDicomExtension(it->path()) || looksLikeDicomWithoutPreamble(it->path()))
        files.push_back(it->path());
    }
    std::sort(files.begin(), files.end());
    Gathered found = checkReadable(scanFiles(path, files, skipBad), skipBad);
    if (std::none_of(found.instances.begin(), found.instances.end(), [](const Instance& i) { return i.isImage(); }))
      throw InputError(
          quoted(path) + ": no DICOM image files in the folder (" + std::to_string(seen) + " files looked at, " +
          std::to_string(files.size()) + " with a DICOM preamble or extension)" +
          (files.empty() ? "; nyqvol reads a folder as a DICOM series or as a stack of numbered .tif files" : ""));
    return found;
  }
  if (!fs::is_regular_file(st)) (void)InputFile(path);  // throws, naming what the path is
  std::vector<Instance> one = scanFiles(path, {path});
  if (!one[0].dicom)
    throw InputError(quoted(path) + ": not a readable DICOM file (" +
                     (one[0].problem.empty() ? std::string("GDCM cannot read its header") : one[0].problem) + ")");
  if (one[0].isDicomdir() || (isDicomdirName(path) && !one[0].isImage())) {
    Gathered found = checkReadable(scanFiles(path, dicomdirFiles(path), skipBad), skipBad);
    if (std::none_of(found.instances.begin(), found.instances.end(), [](const Instance& i) { return i.isImage(); }))
      throw InputError(quoted(path) + ": the DICOMDIR references no readable DICOM image (" +
                       std::to_string(found.instances.size()) + " files)");
    return found;
  }
  if (!one[0].isImage())
    throw InputError(quoted(path) + ": a DICOM file without an image (SOP class " + one[0].text(kSopClass) +
                     ", modality " + one[0].text(kModality) + ")");
  Gathered g;
  g.instances = std::move(one);
  return g;
}

// ---- Series geometry --------------------------------------------------------------------------

/// The slices of a series in the order of their position along the normal, and the map from
/// (column, row, slice) indices to patient coordinates (millimetres, DICOM's LPS axes).
struct Geometry {
  glm::ivec3 dims{0};
  std::vector<const Instance*> slices;  ///< sorted along the normal (one entry for a multi-frame file)
  glm::dmat4 indexToWorld{1.0};
  /// Geometry comes from the file when decoding: its per-frame functional groups (an enhanced
  /// image, required for those SOP classes), else GDCM's (RT dose grid offsets).
  bool multiFrame = false;
  bool enhanced = false;  ///< an enhanced SOP class: functional groups required
  std::string note;       ///< what the load assumed ("PixelSpacing missing: 1 mm assumed")
};

constexpr const char* kNoPixelSpacing = "PixelSpacing missing: 1 mm assumed";

/// Slices (or frames) ordered along the normal: their indices, the first one's position and the
/// step between neighbours.
struct Stack {
  std::vector<std::size_t> order;
  glm::dvec3 first{0.0}, step{0.0};
};

/// Orders n >= 2 positions along normal; refuses two at one position and a spacing that is not
/// uniform (nyqvol does not resample). name(i) names position i in messages.
Stack orderStack(const std::string& where, const std::vector<glm::dvec3>& positions, glm::dvec3 normal,
                 const std::function<std::string(std::size_t)>& name) {
  const std::size_t n = positions.size();
  std::vector<std::pair<double, std::size_t>> along;
  for (std::size_t i = 0; i < n; ++i) along.emplace_back(glm::dot(positions[i], normal), i);
  std::stable_sort(along.begin(), along.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  Stack st;
  st.first = positions[along.front().second];
  st.step = (positions[along.back().second] - st.first) / double(n - 1);
  const double spacingZ = glm::dot(st.step, normal);
  for (std::size_t k = 0; k + 1 < n; ++k)
    if (!(along[k + 1].first - along[k].first > 1e-3 * std::max(spacingZ, 1e-6)))
      throw InputError(where + ": " + name(along[k].second) + " and " + name(along[k + 1].second) +
                       " lie at the same position (" + numberText(along[k].first) +
                       " mm along the normal): several stacks in one series (echoes, phases)? nyqvol reads one");
  double worst = 0.0;
  std::size_t worstAt = 0;
  for (std::size_t k = 0; k < n; ++k) {
    const double off = glm::length(positions[along[k].second] - (st.first + double(k) * st.step));
    if (off > worst) {
      worst = off;
      worstAt = k;
    }
  }
  if (worst > kSliceSpacingTolerance * glm::length(st.step))
    throw InputError(where + ": slice spacing is not uniform (" + name(along[worstAt].second) + " lies " +
                     numberText(worst) + " mm from where a uniform spacing of " + numberText(glm::length(st.step)) +
                     " mm puts slice " + std::to_string(worstAt) + " of " + std::to_string(n) + "; gaps from " +
                     numberText(along[1].first - along[0].first) +
                     " mm); nyqvol does not "
                     "resample a series, so it refuses uneven (or missing) slices");
  for (const auto& a : along) st.order.push_back(a.second);
  return st;
}

/// ImagePositionPatient "x\y\z".
std::optional<glm::dvec3> positionOf(const std::string& text) {
  const auto v = numbers(text, 3);
  if (!v) return std::nullopt;
  return glm::dvec3((*v)[0], (*v)[1], (*v)[2]);
}

std::optional<glm::dvec3> position(const Instance& in) { return positionOf(in.text(kPosition)); }

/// Row and column direction cosines of ImageOrientationPatient (normalised; refused when degenerate).
std::optional<std::pair<glm::dvec3, glm::dvec3>> orientationOf(const std::string& text) {
  const auto v = numbers(text, 6);
  if (!v) return std::nullopt;
  glm::dvec3 r((*v)[0], (*v)[1], (*v)[2]), c((*v)[3], (*v)[4], (*v)[5]);
  const double lr = glm::length(r), lc = glm::length(c);
  if (!(lr > 0.5 && lr < 1.5 && lc > 0.5 && lc < 1.5)) return std::nullopt;
  r /= lr;
  c /= lc;
  if (std::abs(glm::dot(r, c)) > 0.01) return std::nullopt;  // not perpendicular
  return std::make_pair(r, c);
}

std::optional<std::pair<glm::dvec3, glm::dvec3>> orientation(const Instance& in) {
  return orientationOf(in.text(kOrientation));
}

/// Column and row spacing (x, y), from PixelSpacing "row spacing\column spacing".
std::optional<glm::dvec2> pixelSpacingOf(const std::string& text) {
  const auto v = numbers(text, 2);
  if (v && (*v)[0] > 0.0 && (*v)[1] > 0.0) return glm::dvec2((*v)[1], (*v)[0]);
  return std::nullopt;
}

/// PixelSpacing, else ImagerPixelSpacing (projection images).
std::optional<glm::dvec2> pixelSpacing(const Instance& in) {
  for (Field f : {kPixelSpacing, kImagerPixelSpacing})
    if (const auto v = pixelSpacingOf(in.text(f))) return v;
  return std::nullopt;
}

/// Refuses a series of several files that holds a multi-frame file or slices of different sizes.
void checkSingleFrameSlices(const std::string& where, const std::vector<const Instance*>& files,
                            std::optional<int> cols, std::optional<int> rows) {
  const Instance& first = *files.front();
  for (const Instance* in : files) {
    if (count(*in, kFrames).value_or(1) != 1 || in->isEnhanced())
      throw InputError(where + ": mixes multi-frame file " + quoted(in->file) +
                       " with other files; load the multi-frame file on its own");
    if (count(*in, kColumns) != cols || count(*in, kRows) != rows)
      throw InputError(where + ": slices differ in size (" + quoted(first.file) + " is " + first.text(kColumns) + "x" +
                       first.text(kRows) + ", " + quoted(in->file) + " is " + in->text(kColumns) + "x" +
                       in->text(kRows) + ")");
  }
}

/// A lone image: placed by its position and orientation when it has them, else at the origin.
void placeLoneImage(const Instance& first, const std::optional<std::pair<glm::dvec3, glm::dvec3>>& orient,
                    glm::dvec2 spacing, Geometry& g) {
  const auto [r, c] = orient.value_or(std::make_pair(glm::dvec3(1, 0, 0), glm::dvec3(0, 1, 0)));
  const double thickness = number(first, kSpacingBetweenSlices).value_or(number(first, kSliceThickness).value_or(1.0));
  g.indexToWorld[0] = glm::dvec4(r * spacing.x, 0.0);
  g.indexToWorld[1] = glm::dvec4(c * spacing.y, 0.0);
  g.indexToWorld[2] = glm::dvec4(glm::cross(r, c) * (thickness > 0.0 ? thickness : 1.0), 0.0);
  g.indexToWorld[3] = glm::dvec4(position(first).value_or(glm::dvec3(0.0)), 1.0);
}

/// The positions of the slices of a stack, each checked to share the first slice's row and column
/// cosines (r, c) and pixel spacing.
std::vector<glm::dvec3> slicePositions(const std::string& where, const std::vector<const Instance*>& files,
                                       glm::dvec3 r, glm::dvec3 c, glm::dvec2 spacing) {
  const Instance& first = *files.front();
  std::vector<glm::dvec3> positions;
  for (const Instance* in : files) {
    const auto o = orientation(*in);
    if (!o || glm::length(o->first - r) > kSameOrientationTolerance ||
        glm::length(o->second - c) > kSameOrientationTolerance)
      throw InputError(where + ": slices have different orientations (" + quoted(first.file) + " has '" +
                       first.text(kOrientation) + "', " + quoted(in->file) + " has '" + in->text(kOrientation) +
                       "'): not one stack (a localizer in the series?)");
    const auto sp = pixelSpacing(*in).value_or(glm::dvec2(1.0));
    if (glm::length(sp - spacing) > 1e-6 * glm::length(spacing))
      throw InputError(where + ": slices have different pixel spacings (" + quoted(first.file) + " and " +
                       quoted(in->file) + ")");
    const auto p = position(*in);
    if (!p)
      throw InputError(quoted(in->file) + ": no usable ImagePositionPatient (0020,0032) ('" + in->text(kPosition) +
                       "'): the slices of a series cannot be ordered without it");
    positions.push_back(*p);
  }
  return positions;
}

/// A one-line reason the slices of a series do not make one volume, thrown as InputError.
Geometry seriesGeometry(const fs::path& shown, const std::string& uid, std::vector<const Instance*> files) {
  const std::string where = quoted(shown) + ": series " + uid;
  const Instance& first = *files.front();
  Geometry g;
  const auto cols = count(first, kColumns), rows = count(first, kRows);
  if (!cols || !rows) throw InputError(quoted(first.file) + ": Rows and Columns must be positive whole numbers");
  const int frames = count(first, kFrames).value_or(1);
  if (files.size() > 1) checkSingleFrameSlices(where, files, cols, rows);
  if (frames > 1 || first.isEnhanced()) {
    g.dims = glm::ivec3(*cols, *rows, frames);
    g.slices = files;
    g.multiFrame = true;
    g.enhanced = first.isEnhanced();
    return g;
  }

  const glm::dvec2 spacing = pixelSpacing(first).value_or(glm::dvec2(1.0));
  if (!pixelSpacing(first)) g.note = kNoPixelSpacing;
  const auto orient = orientation(first);
  if (files.size() == 1) {
    g.dims = glm::ivec3(*cols, *rows, 1);
    g.slices = files;
    placeLoneImage(first, orient, spacing, g);
    return g;
  }

  if (!orient)
    throw InputError(quoted(first.file) + ": no usable ImageOrientationPatient (0020,0037) ('" +
                     first.text(kOrientation) + "'): the slices of a series cannot be ordered without it");
  const auto [r, c] = *orient;
  const glm::dvec3 normal = glm::cross(r, c);
  const std::vector<glm::dvec3> positions = slicePositions(where, files, r, c, spacing);
  const Stack st = orderStack(where, positions, normal, [&](std::size_t i) { return quoted(files[i]->file); });
  const glm::dvec3 step = st.step, p0 = st.first;
  g.dims = glm::ivec3(*cols, *rows, int(files.size()));
  for (std::size_t i : st.order) g.slices.push_back(files[i]);
  g.indexToWorld[0] = glm::dvec4(r * spacing.x, 0.0);
  g.indexToWorld[1] = glm::dvec4(c * spacing.y, 0.0);
  g.indexToWorld[2] = glm::dvec4(step, 0.0);  // a tilted gantry shears the stack: kept in the map
  g.indexToWorld[3] = glm::dvec4(p0, 1.0);
  return g;
}

/// The image instances grouped by SeriesInstanceUID.
std::map<std::string, std::vector<const Instance*>> groupSeries(const std::vector<Instance>& instances) {
  std::map<std::string, std::vector<const Instance*>> series;
  for (const Instance& in : instances)
    if (in.isImage()) series[in.text(kSeriesUid)].push_back(&in);
  return series;
}

DicomSeriesInfo describe(const fs::path& shown, const std::string& uid, const std::vector<const Instance*>& files) {
  DicomSeriesInfo info;
  const Instance& first = *files.front();
  info.uid = uid;
  info.description = first.text(kDescription);
  info.modality = first.text(kModality);
  info.files = int(files.size());
  info.transferSyntax = transferSyntaxName(first.text(kTransferSyntax));
  info.dims = glm::ivec3(count(first, kColumns).value_or(0), count(first, kRows).value_or(0),
                         files.size() > 1 ? int(files.size()) : count(first, kFrames).value_or(1));
  const glm::dvec2 sp = pixelSpacing(first).value_or(glm::dvec2(0.0));
  info.spacingMm = glm::dvec3(sp, 0.0);
  try {
    const Geometry g = seriesGeometry(shown, uid, files);
    if (!g.multiFrame)
      info.spacingMm.z = glm::length(glm::dvec3(g.indexToWorld[2]));
    else
      info.spacingMm.z = number(first, kSpacingBetweenSlices).value_or(0.0);
  } catch (const InputError& e) {
    info.problem = e.what();
  }
  return info;
}

// ---- Decoding ---------------------------------------------------------------------------------

template <typename T>
void widen(const char* bytes, std::size_t n, const gdcm::PixelFormat& pf, double slope, double intercept,
           std::vector<float>& out) {
  const unsigned stored = pf.GetBitsStored(), allocated = pf.GetBitsAllocated();
  // Integer pixels may carry other bits (overlays, sign copies) above BitsStored: keep only the
  // stored bits, sign-extended when PixelRepresentation says signed.
  const bool mask = std::is_integral_v<T> && stored > 0 && stored < allocated && stored < 32;
  const unsigned high = pf.GetHighBit();
  const unsigned shift = mask && high + 1u >= stored ? high + 1u - stored : 0u;
  for (std::size_t i = 0; i < n; ++i) {
    T v;
    std::memcpy(&v, bytes + i * sizeof(T), sizeof(T));
    double d;
    if constexpr (std::is_integral_v<T>) {
      if (mask) {
        std::uint64_t bits = (std::uint64_t(std::make_unsigned_t<T>(v)) >> shift) & ((std::uint64_t(1) << stored) - 1);
        std::int64_t s = std::int64_t(bits);
        if (pf.GetPixelRepresentation() == 1 && (bits >> (stored - 1)) & 1) s -= std::int64_t(1) << stored;
        d = double(s);
      } else {
        d = double(v);
      }
    } else {
      d = double(v);
    }
    out.push_back(float(d * slope + intercept));
  }
}

std::uint32_t u32At(const std::string& b, std::size_t at, bool bigEndian) {
  const auto* p = reinterpret_cast<const unsigned char*>(b.data() + at);
  return bigEndian ? (std::uint32_t(p[0]) << 24 | std::uint32_t(p[1]) << 16 | std::uint32_t(p[2]) << 8 | p[3])
                   : (std::uint32_t(p[3]) << 24 | std::uint32_t(p[2]) << 16 | std::uint32_t(p[1]) << 8 | p[0]);
}

/// True when the file ends inside its pixel data: GDCM reads a short last element without
/// complaint (zeros where the bytes are missing). The element is found by its tag followed by
/// the length GDCM read (a chance match of 8 bytes inside other data is not a concern); an
/// encapsulated one must end with its sequence delimiter.
bool pixelDataCutShort(const std::string& bytes, std::optional<std::uint32_t> length) {
  static const std::string le("\xE0\x7F\x10\x00", 4), be("\x7F\xE0\x00\x10", 4);
  static const std::string delimiter("\xFE\xFF\xDD\xE0\x00\x00\x00\x00", 8);
  for (const std::string* tag : {&le, &be}) {
    const bool big = tag == &be;
    for (std::size_t at = bytes.find(*tag); at != std::string::npos; at = bytes.find(*tag, at + 1)) {
      if (!length) {
        if (at + 12 <= bytes.size() && u32At(bytes, at + 8, big) == 0xFFFFFFFFu)
          return bytes.find(delimiter, at + 12) == std::string::npos;
        continue;
      }
      const std::string vr = at + 6 <= bytes.size() ? bytes.substr(at + 4, 2) : std::string();
      const bool explicitVr = vr == "OB" || vr == "OW" || vr == "OF" || vr == "OD" || vr == "OL" || vr == "UN";
      if (explicitVr && at + 12 <= bytes.size() && u32At(bytes, at + 8, big) == *length)
        return at + 12 + std::uint64_t(*length) > bytes.size();
      if (!big && at + 8 <= bytes.size() && u32At(bytes, at + 4, false) == *length)
        return at + 8 + std::uint64_t(*length) > bytes.size();
    }
  }
  return false;
}

std::string dimsText(glm::ivec3 d) {
  return std::to_string(d.x) + "x" + std::to_string(d.y) + "x" + std::to_string(d.z);
}

/// The text of a data element (DS, IS, ...), or std::nullopt.
std::optional<std::string> elementText(const gdcm::DataSet& ds, const gdcm::Tag& t) {
  if (!ds.FindDataElement(t)) return std::nullopt;
  const gdcm::ByteValue* bv = ds.GetDataElement(t).GetByteValue();
  if (!bv) return std::nullopt;
  return std::string(bv->GetPointer(), bv->GetLength());
}

/// A copy of the first item of sequence t in ds, or std::nullopt.
std::optional<gdcm::DataSet> firstItem(const gdcm::DataSet& ds, const gdcm::Tag& t) {
  if (!ds.FindDataElement(t)) return std::nullopt;
  const gdcm::SmartPointer<gdcm::SequenceOfItems> sq = ds.GetDataElement(t).GetValueAsSQ();
  if (!sq || sq->GetNumberOfItems() == 0) return std::nullopt;
  return sq->GetItem(1).GetNestedDataSet();
}

/// In the child: a multi-frame file's per-frame functional groups (PerFrameFunctionalGroupsSequence
/// 5200,9230), when it has them, as a Frames record: the number of items, then for each frame its
/// ImagePositionPatient (PlanePositionSequence 0020,9113), ImageOrientationPatient
/// (PlaneOrientationSequence 0020,9116), PixelSpacing, SliceThickness and SpacingBetweenSlices
/// (PixelMeasuresSequence 0028,9110), each from the frame's item or else the shared one
/// (SharedFunctionalGroupsSequence 5200,9229).
void sendFrameGroups(const Channel& channel, const gdcm::DataSet& ds) {
  const gdcm::Tag perFrame(0x5200, 0x9230), shared(0x5200, 0x9229);
  const gdcm::Tag planePosition(0x0020, 0x9113), planeOrientation(0x0020, 0x9116), pixelMeasures(0x0028, 0x9110);
  if (!ds.FindDataElement(perFrame)) return;
  const gdcm::SmartPointer<gdcm::SequenceOfItems> frames = ds.GetDataElement(perFrame).GetValueAsSQ();
  const std::optional<gdcm::DataSet> sharedItem = firstItem(ds, shared);
  auto fromGroups = [&](const gdcm::DataSet& frame, const gdcm::Tag& macro, const gdcm::Tag& t) {
    std::optional<std::string> v;
    if (const auto item = firstItem(frame, macro)) v = elementText(*item, t);
    if (!v && sharedItem)
      if (const auto item = firstItem(*sharedItem, macro)) v = elementText(*item, t);
    return v;
  };
  const std::size_t n = frames ? frames->GetNumberOfItems() : 0;
  Packer p;
  p.u64(n);
  for (std::size_t k = 1; k <= n; ++k) {
    const gdcm::DataSet& f = frames->GetItem(k).GetNestedDataSet();
    p.optStr(fromGroups(f, planePosition, gdcm::Tag(0x0020, 0x0032)));
    p.optStr(fromGroups(f, planeOrientation, gdcm::Tag(0x0020, 0x0037)));
    p.optStr(fromGroups(f, pixelMeasures, gdcm::Tag(0x0028, 0x0030)));
    p.optStr(fromGroups(f, pixelMeasures, gdcm::Tag(0x0018, 0x0050)));
    p.optStr(fromGroups(f, pixelMeasures, gdcm::Tag(0x0018, 0x0088)));
  }
  channel.send(Record::Frames, p.out);
}

/// The image's pixel dimensions, checked to be one grey sample per pixel and the expected size.
glm::ivec3 checkedImageDims(const fs::path& file, const gdcm::Image& image, glm::ivec3 expected) {
  const gdcm::PixelFormat& pf = image.GetPixelFormat();
  if (pf.GetSamplesPerPixel() != 1)
    throw InputError(quoted(file) + ": " + std::to_string(pf.GetSamplesPerPixel()) +
                     " samples per pixel (a colour image); only greyscale images (1 sample) make a volume");
  const glm::ivec3 dims(int(image.GetDimension(0)), int(image.GetDimension(1)),
                        image.GetNumberOfDimensions() > 2 ? int(image.GetDimension(2)) : 1);
  if (dims != expected)
    throw InputError(quoted(file) + ": the pixel data is " + std::to_string(dims.x) + "x" + std::to_string(dims.y) +
                     "x" + std::to_string(dims.z) + ", the header says " + std::to_string(expected.x) + "x" +
                     std::to_string(expected.y) + "x" + std::to_string(expected.z));
  return dims;
}

/// Bytes of one sample of pixel format pf; refuses the formats nyqvol does not read.
std::size_t bytesPerSample(const fs::path& file, const gdcm::PixelFormat& pf) {
  switch (pf.GetScalarType()) {
    case gdcm::PixelFormat::UINT8:
    case gdcm::PixelFormat::INT8: return 1;
    case gdcm::PixelFormat::UINT16:
    case gdcm::PixelFormat::INT16: return 2;
    case gdcm::PixelFormat::UINT32:
    case gdcm::PixelFormat::INT32:
    case gdcm::PixelFormat::FLOAT32: return 4;
    case gdcm::PixelFormat::FLOAT64: return 8;
    default:
      throw InputError(quoted(file) + ": pixel format " + std::string(pf.GetScalarTypeAsString()) +
                       " is not supported (allowed: 8, 16 or 32-bit integers, 32 or 64-bit floats)");
  }
}

/// A pixel data element shorter than the image, or one the file ends inside, is a file cut
/// short: GDCM would hand back zeros or whatever follows. bytes is the whole file.
void checkPixelDataComplete(const fs::path& file, const std::string& bytes, const gdcm::Image& image, glm::ivec3 dims,
                            std::size_t bytesPer) {
  const std::size_t voxels = std::size_t(dims.x) * std::size_t(dims.y) * std::size_t(dims.z);
  const gdcm::DataElement& pixels = image.GetDataElement();
  const gdcm::ByteValue* bv = pixels.GetByteValue();
  // Checked before anything of the image's size is allocated (a header of 65535x65535 pixels
  // over a few bytes of pixel data is a broken file, not one too large for memory).
  if (bv && !image.GetTransferSyntax().IsEncapsulated() && bv->GetLength() < voxels * bytesPer)
    throw InputError(quoted(file) + ": pixel data holds " + std::to_string(bv->GetLength()) + " bytes, but " +
                     dimsText(dims) + " of " + std::to_string(image.GetPixelFormat().GetBitsAllocated()) +
                     "-bit needs " + std::to_string(voxels * bytesPer));
  if (image.GetBufferLength() != voxels * bytesPer)
    throw InputError(quoted(file) + ": pixel data of " + std::to_string(image.GetBufferLength()) +
                     " bytes does not match " + std::to_string(voxels) + " pixels of " + std::to_string(bytesPer) +
                     " bytes");
  const bool deflated = image.GetTransferSyntax() == gdcm::TransferSyntax::DeflatedExplicitVRLittleEndian;
  if (!deflated && pixelDataCutShort(bytes, bv ? std::optional<std::uint32_t>(bv->GetLength()) : std::nullopt))
    throw InputError(quoted(file) + ": truncated: the file ends inside its pixel data");
}

/// The image's voxels decoded and rescaled (RescaleSlope and RescaleIntercept) to floats.
std::vector<float> rescaledValues(const fs::path& file, const gdcm::Image& image, std::size_t voxels,
                                  std::size_t bytesPer) {
  const gdcm::PixelFormat& pf = image.GetPixelFormat();
  const std::string ts =
      transferSyntaxName(image.GetTransferSyntax().GetString() ? image.GetTransferSyntax().GetString() : "");
  std::string buffer(voxels * bytesPer, '\0');
  if (!image.GetBuffer(buffer.data()))
    throw InputError(quoted(file) + ": cannot decode its pixel data in " + ts +
                     " (not a syntax this GDCM build decodes, or corrupt compressed data)");
  const double slope = image.GetSlope(), intercept = image.GetIntercept();
  if (!std::isfinite(slope) || !std::isfinite(intercept) || slope == 0.0)
    throw InputError(quoted(file) + ": RescaleSlope " + numberText(slope) + " and RescaleIntercept " +
                     numberText(intercept) + " must be finite, the slope non-zero");
  std::vector<float> values;
  values.reserve(voxels);
  switch (pf.GetScalarType()) {
    case gdcm::PixelFormat::UINT8: widen<std::uint8_t>(buffer.data(), voxels, pf, slope, intercept, values); break;
    case gdcm::PixelFormat::INT8: widen<std::int8_t>(buffer.data(), voxels, pf, slope, intercept, values); break;
    case gdcm::PixelFormat::UINT16: widen<std::uint16_t>(buffer.data(), voxels, pf, slope, intercept, values); break;
    case gdcm::PixelFormat::INT16: widen<std::int16_t>(buffer.data(), voxels, pf, slope, intercept, values); break;
    case gdcm::PixelFormat::UINT32: widen<std::uint32_t>(buffer.data(), voxels, pf, slope, intercept, values); break;
    case gdcm::PixelFormat::INT32: widen<std::int32_t>(buffer.data(), voxels, pf, slope, intercept, values); break;
    case gdcm::PixelFormat::FLOAT32: widen<float>(buffer.data(), voxels, pf, slope, intercept, values); break;
    default: widen<double>(buffer.data(), voxels, pf, slope, intercept, values); break;
  }
  return values;
}

/// In the child: sends GDCM's origin, direction cosines and spacings of the image as a Geometry record.
void sendGeometry(const Channel& channel, const gdcm::Image& image) {
  Packer geo;
  for (int a = 0; a < 3; ++a) geo.f64(image.GetOrigin(a));
  for (int a = 0; a < 6; ++a) geo.f64(image.GetDirectionCosines(a));
  for (int a = 0; a < 3; ++a) geo.f64(image.GetSpacing(a));
  channel.send(Record::Geometry, geo.out);
}

/// In the child: decodes one file and sends its Frames (when it has per-frame functional groups),
/// Geometry and Values records.
void decodeFile(const Channel& channel, const Instance& in, glm::ivec3 expected) {
  const fs::path& file = in.file;
  channel.send(Record::File, file.string());
  const InputFile input(file);
  const std::string bytes = input.readAll();
  std::istringstream stream(bytes);
  gdcm::ImageReader reader;
  reader.SetStream(stream);
  if (!reader.Read()) throw InputError(quoted(file) + ": GDCM cannot read it as a DICOM image");
  const gdcm::Image& image = reader.GetImage();
  const glm::ivec3 dims = checkedImageDims(file, image, expected);
  const std::size_t voxels = std::size_t(dims.x) * std::size_t(dims.y) * std::size_t(dims.z);
  const std::size_t bytesPer = bytesPerSample(file, image.GetPixelFormat());
  checkPixelDataComplete(file, bytes, image, dims, bytesPer);
  const std::vector<float> values = rescaledValues(file, image, voxels, bytesPer);
  sendFrameGroups(channel, reader.GetFile().GetDataSet());
  sendGeometry(channel, image);
  channel.send(Record::Values,
               std::string_view(reinterpret_cast<const char*>(values.data()), values.size() * sizeof(float)));
}

/// Index-to-world from what GDCM worked out for a multi-frame file (per-frame functional groups,
/// RT dose grid offsets): origin, row and column cosines and the three spacings.
glm::dmat4 gdcmGeometry(const std::vector<double>& g) {
  glm::dvec3 r(g[3], g[4], g[5]), c(g[6], g[7], g[8]);
  if (!(glm::length(r) > 0.5) || !(glm::length(c) > 0.5)) {
    r = glm::dvec3(1, 0, 0);
    c = glm::dvec3(0, 1, 0);
  }
  r = glm::normalize(r);
  c = glm::normalize(c);
  const glm::dvec3 s(g[9] > 0 ? g[9] : 1.0, g[10] > 0 ? g[10] : 1.0, g[11] > 0 ? g[11] : 1.0);
  glm::dmat4 m(1.0);
  m[0] = glm::dvec4(r * s.x, 0.0);
  m[1] = glm::dvec4(c * s.y, 0.0);
  m[2] = glm::dvec4(glm::cross(r, c) * s.z, 0.0);
  m[3] = glm::dvec4(g[0], g[1], g[2], 1.0);
  return m;
}

/// The volume from values in file order (column fastest, then row, then sorted slice), placed as
/// every affine reader places its voxels (readers::placedVolume): axis-aligned maps (any
/// permutation and signs of the axes, cosines within kAxisAlignedTolerance) reorder the voxels
/// onto a diagonal transform with positive spacing; other maps become the grid's affine map.
Volume buildVolume(const fs::path& shown, std::string name, glm::ivec3 dims, std::vector<float> values,
                   const glm::dmat4& m) {
  return readers::placedVolume(shown, dims, std::move(values), m, "the image orientation", std::nullopt,
                               kAxisAlignedTolerance, name);
}

std::string seriesList(const std::map<std::string, std::vector<const Instance*>>& series) {
  std::string out;
  for (const auto& [uid, files] : series) {
    out += (out.empty() ? "" : "; ") + uid + " (" + files.front()->text(kModality) + ", " +
           std::to_string(files.size()) + " files";
    const std::string d = files.front()->text(kDescription);
    if (!d.empty()) out += ", '" + d + "'";
    out += ")";
    if (out.size() > 600) return out + "; ...";
  }
  return out;
}

/// What a Frames record says about each frame of a multi-frame file (see sendFrameGroups()).
struct FrameGroups {
  bool present = false;
  struct Frame {
    std::optional<std::string> position, orientation, pixelSpacing, thickness, between;
  };
  std::vector<Frame> frames;
};

FrameGroups unpackFrameGroups(std::string_view payload) {
  Unpacker u{payload};
  FrameGroups fg;
  fg.present = true;
  const std::uint64_t n = u.u64();
  if (n > payload.size()) throw std::logic_error("DICOM reader: bad frame count from the GDCM process");
  for (std::uint64_t k = 0; k < n; ++k) {
    FrameGroups::Frame f;
    f.position = u.optStr();
    f.orientation = u.optStr();
    f.pixelSpacing = u.optStr();
    f.thickness = u.optStr();
    f.between = u.optStr();
    fg.frames.push_back(std::move(f));
  }
  return fg;
}

/// Index-to-world of a multi-frame file from its per-frame functional groups, and the order of
/// its frames along the normal (order[k] is the file's frame that becomes slice k): frames are
/// placed as the slices of a series are (one orientation, uniform spacing, positive step along
/// the normal, whichever way the file lists them). A frame without a usable position or
/// orientation is refused: such a file cannot be placed.
/// "frame k+1", for messages.
std::string frameName(std::size_t k) { return "frame " + std::to_string(k + 1); }

/// The position of each frame of enhanced multi-frame functional groups, and their one orientation
/// (row, column directions); refuses a frame without either, or frames of different orientations.
std::vector<glm::dvec3> framePositions(const std::string& where, const FrameGroups& fg,
                                       std::pair<glm::dvec3, glm::dvec3>& orientation) {
  const std::size_t n = fg.frames.size();
  std::vector<glm::dvec3> positions;
  std::optional<std::pair<glm::dvec3, glm::dvec3>> orient;
  for (std::size_t k = 0; k < n; ++k) {
    const FrameGroups::Frame& f = fg.frames[k];
    const auto p = positionOf(f.position ? trim(*f.position) : std::string());
    if (!p)
      throw InputError(where + ": " + frameName(k) +
                       " has no usable ImagePositionPatient (0020,0032) in a "
                       "PlanePositionSequence (0020,9113) ('" +
                       trim(f.position.value_or("")) + "'): its frames cannot be placed");
    const auto o = orientationOf(f.orientation ? trim(*f.orientation) : std::string());
    if (!o)
      throw InputError(where + ": " + frameName(k) +
                       " has no usable ImageOrientationPatient (0020,0037) in a "
                       "PlaneOrientationSequence (0020,9116) ('" +
                       trim(f.orientation.value_or("")) + "'): its frames cannot be placed");
    if (!orient)
      orient = o;
    else if (glm::length(o->first - orient->first) > kSameOrientationTolerance ||
             glm::length(o->second - orient->second) > kSameOrientationTolerance)
      throw InputError(where + ": frames have different orientations (frame 1 and " + frameName(k) +
                       "): not one stack");
    positions.push_back(*p);
  }
  orientation = *orient;
  return positions;
}

glm::dmat4 frameGroupsGeometry(const fs::path& file, const FrameGroups& fg, glm::ivec3 dims,
                               std::vector<std::size_t>& order, std::string& note) {
  const std::string where = quoted(file);
  const std::size_t n = fg.frames.size();
  if (n != std::size_t(dims.z))
    throw InputError(where + ": its PerFrameFunctionalGroupsSequence (5200,9230) has " + std::to_string(n) +
                     " items for " + std::to_string(dims.z) + " frames: its frames cannot be placed");
  std::pair<glm::dvec3, glm::dvec3> orient;
  const std::vector<glm::dvec3> positions = framePositions(where, fg, orient);
  const FrameGroups::Frame& first = fg.frames.front();
  const auto spacing = pixelSpacingOf(first.pixelSpacing ? trim(*first.pixelSpacing) : std::string());
  if (!spacing) note = kNoPixelSpacing;
  const glm::dvec2 sp = spacing.value_or(glm::dvec2(1.0));
  const auto [r, c] = orient;
  const glm::dvec3 normal = glm::cross(r, c);
  glm::dvec3 origin = positions.front(), step;
  order.clear();
  if (n >= 2) {
    const Stack st = orderStack(where, positions, normal, frameName);
    origin = st.first;
    step = st.step;
    order = st.order;
  } else {
    double thickness = 1.0;
    for (const auto& v : {first.between, first.thickness})
      if (const auto t = numbers(trim(v.value_or("")), 1); t && (*t)[0] > 0.0) {
        thickness = (*t)[0];
        break;
      }
    step = normal * thickness;
    order = {0};
  }
  glm::dmat4 m(1.0);
  m[0] = glm::dvec4(r * sp.x, 0.0);
  m[1] = glm::dvec4(c * sp.y, 0.0);
  m[2] = glm::dvec4(step, 0.0);
  m[3] = glm::dvec4(origin, 1.0);
  return m;
}

using SeriesMap = std::map<std::string, std::vector<const Instance*>>;

/// The series to load: the one options.seriesUid names, else the only one.
const SeriesMap::value_type& chosenSeries(const fs::path& path, const SeriesMap& series, const LoadOptions& options) {
  if (!options.seriesUid.empty()) {
    const auto it = series.find(options.seriesUid);
    if (it == series.end())
      throw InputError(quoted(path) + ": no series " + options.seriesUid + " (it has: " + seriesList(series) + ")");
    return *it;
  }
  if (series.size() == 1) return *series.begin();
  throw InputError(quoted(path) + ": holds " + std::to_string(series.size()) +
                   " series; choose one with --series UID (nyqvol info lists them): " + seriesList(series));
}

/// What the child sent for a series: the values in file order (column fastest, then row, then
/// sorted slice), the Geometry record of the last file and a multi-frame file's functional groups.
struct DecodedSeries {
  std::vector<float> values;
  std::vector<double> geometry;
  FrameGroups frameGroups;
};

/// Appends a Values record's floats to values, refusing more than total and any value that is not
/// finite (named by its pixel in the slice of file shown).
void appendValues(std::vector<float>& values, std::string_view payload, std::size_t total, glm::ivec3 dims,
                  const fs::path& shown) {
  const std::size_t sliceVoxels = std::size_t(dims.x) * std::size_t(dims.y);
  if (payload.size() % sizeof(float) != 0 || values.size() + payload.size() / sizeof(float) > total)
    throw std::logic_error("DICOM reader: more pixel data than the series holds");
  const std::size_t start = values.size();
  values.resize(start + payload.size() / sizeof(float));
  std::memcpy(values.data() + start, payload.data(), payload.size());
  for (std::size_t i = start; i < values.size(); ++i)
    if (!std::isfinite(values[i])) {
      const std::size_t inSlice = (i - start) % sliceVoxels;
      throw InputError(quoted(shown) + ": pixel (" + std::to_string(inSlice % std::size_t(dims.x)) + "," +
                       std::to_string(inSlice / std::size_t(dims.x)) + ") is " +
                       (std::isnan(values[i]) ? "nan" : "infinite") +
                       " after rescaling (volumes must hold finite values)");
    }
}

/// Decodes the slices of series uid (geometry g) in the child process, collecting what it sends.
DecodedSeries decodeSeries(const fs::path& path, const std::string& uid, const Geometry& g) {
  const std::size_t total = std::size_t(g.dims.x) * std::size_t(g.dims.y) * std::size_t(g.dims.z);
  const glm::ivec3 perFile = g.multiFrame ? g.dims : glm::ivec3(g.dims.x, g.dims.y, 1);
  DecodedSeries out;
  // Reserved when the first file's header and pixel data length have been checked (in the child):
  // a header that claims far more pixels than its file holds is named as such.
  auto reserve = [&] {
    if (out.values.capacity() >= total) return;
    try {
      out.values.reserve(total);
    } catch (const std::exception&) {
      throw InputError(quoted(path) + ": series " + uid + " of " + dimsText(g.dims) + " voxels does not fit in memory");
    }
  };
  const Instance* current = nullptr;
  std::size_t next = 0;
  runIsolated(
      path,
      [&](const Channel& channel) {
        for (const Instance* in : g.slices) decodeFile(channel, *in, perFile);
      },
      [&](Record type, std::string_view payload) {
        if (type == Record::Frames) {
          out.frameGroups = unpackFrameGroups(payload);
          return;
        }
        if (type == Record::Geometry) {
          reserve();
          Unpacker u{payload};
          out.geometry.clear();
          for (int i = 0; i < 12; ++i) out.geometry.push_back(u.f64());
          current = next < g.slices.size() ? g.slices[next] : nullptr;
          ++next;
          return;
        }
        appendValues(out.values, payload, total, g.dims, current ? current->file : path);
      });
  if (out.values.size() != total)
    throw InputError(quoted(path) + ": series " + uid + ": decoded " + std::to_string(out.values.size()) + " of " +
                     std::to_string(total) + " voxels");
  return out;
}

/// Reorders whole slices of values so that slice k becomes the file's slice order[k].
void reorderSlices(std::vector<float>& values, const std::vector<std::size_t>& order, std::size_t sliceVoxels) {
  bool inOrder = true;
  for (std::size_t k = 0; k < order.size(); ++k) inOrder = inOrder && order[k] == k;
  if (inOrder) return;
  std::vector<float> sorted(values.size());
  for (std::size_t k = 0; k < order.size(); ++k)
    std::copy_n(values.begin() + std::ptrdiff_t(order[k] * sliceVoxels), sliceVoxels,
                sorted.begin() + std::ptrdiff_t(k * sliceVoxels));
  values.swap(sorted);
}

/// Index-to-world of a multi-frame file, from its per-frame functional groups (its frames sorted
/// along the normal), else from GDCM's geometry; an enhanced image must have the groups.
glm::dmat4 multiFrameGeometry(const Geometry& g, DecodedSeries& decoded, std::string& note) {
  const Instance& file = *g.slices.front();
  if (decoded.frameGroups.present) {
    std::vector<std::size_t> order;
    const glm::dmat4 m = frameGroupsGeometry(file.file, decoded.frameGroups, g.dims, order, note);
    reorderSlices(decoded.values, order, std::size_t(g.dims.x) * std::size_t(g.dims.y));
    return m;
  }
  if (g.enhanced)
    throw InputError(quoted(file.file) + ": an enhanced multi-frame image (SOP class " +
                     (file.text(kSopClassUid).empty() ? file.text(kSopClass) : file.text(kSopClassUid)) +
                     ") without a PerFrameFunctionalGroupsSequence (5200,9230): its frames cannot be placed");
  return gdcmGeometry(decoded.geometry);
}

std::vector<DicomSeriesInfo> listSeries(const fs::path& path, bool skipBadFiles) {
  const Gathered gathered = gatherInstances(path, skipBadFiles);
  std::vector<DicomSeriesInfo> out;
  for (const auto& [uid, files] : groupSeries(gathered.instances)) out.push_back(describe(path, uid, files));
  std::sort(out.begin(), out.end(), [](const DicomSeriesInfo& a, const DicomSeriesInfo& b) {
    return std::tie(a.modality, a.description, a.uid) < std::tie(b.modality, b.description, b.uid);
  });
  return out;
}

Volume readDicom(const fs::path& path, const LoadOptions& options) {
  const Gathered gathered = gatherInstances(path, options.skipBadDicomFiles);
  const SeriesMap series = groupSeries(gathered.instances);
  const auto& [uid, chosen] = chosenSeries(path, series, options);
  const Geometry g = seriesGeometry(path, uid, chosen);
  DecodedSeries decoded = decodeSeries(path, uid, g);
  glm::dmat4 m = g.indexToWorld;
  std::string note = g.note;
  if (g.multiFrame) m = multiFrameGeometry(g, decoded, note);
  fs::path named = path;
  if (named.filename().empty()) named = named.parent_path();
  Volume volume = buildVolume(path, named.stem().string(), g.dims, std::move(decoded.values), m);
  // Every file the load read, so that no output replaces one: the folder's or DICOMDIR's files
  // (the slices among them); a single file is the volume's source.
  std::vector<fs::path> read;
  for (const fs::path& f : gathered.read)
    if (f != path) read.push_back(f);
  if (!read.empty()) volume = readers::withOtherInputFiles(volume, std::move(read));
  if (!gathered.skipped.empty()) note += (note.empty() ? "" : "; ") + gathered.skipped;
  if (!note.empty()) volume = readers::withLoadNote(volume, note);
  return volume;
}

}  // namespace

}  // namespace nyqvol

const nyqvol::plugins::DicomFunctions* nyqvolDicomPlugin() {
  static const nyqvol::plugins::DicomFunctions functions{nyqvol::plugins::kPluginAbi, &nyqvol::readDicom,
                                                         &nyqvol::listSeries};
  return &functions;
}
