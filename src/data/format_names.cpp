// What loadVolume() decides about a path before it opens a reader's plugin (plugins/plugin_api.h):
// which files are DICOM, NIfTI or TIFF stacks, and where a detached header's data file lies. None
// of it needs the readers' libraries, so it stays in libnyqvol.
#include "data/format_names.h"
#include "data/readers.h"

#include <nyqvol/core/io.h>
#include <nyqvol/data/dicom.h>

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstdint>
#include <string>
#include <system_error>

namespace nyqvol::readers {

namespace fs = std::filesystem;

namespace {

/// Entries of a folder looked at for DICOM files before it is taken for a TIFF stack.
constexpr int kMaxFolderEntriesChecked = 100000;

/// Up to n bytes from the start of a file (fewer when it is shorter; none when it cannot be opened).
std::string fileStart(const fs::path& path, std::size_t n) {
  std::string bytes(n, '\0');
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK);
  if (fd < 0) return std::string();
  ssize_t got = 0;
  while ((got = ::pread(fd, bytes.data(), n, 0)) < 0 && errno == EINTR) {
  }
  ::close(fd);
  bytes.resize(got > 0 ? std::size_t(got) : 0);
  return bytes;
}

/// Whether two bytes are one of DICOM's value representations (explicit VR).
bool isVr(const char* p) {
  static const char* const kVrs[] = {"AE", "AS", "AT", "CS", "DA", "DS", "DT", "FD", "FL", "IS", "LO", "LT",
                                     "OB", "OD", "OF", "OL", "OV", "OW", "PN", "SH", "SL", "SQ", "SS", "ST",
                                     "SV", "TM", "UC", "UI", "UL", "UN", "UR", "US", "UT", "UV"};
  for (const char* vr : kVrs)
    if (p[0] == vr[0] && p[1] == vr[1]) return true;
  return false;
}

}  // namespace

bool hasDicmPreamble(const fs::path& path) {
  const std::string bytes = fileStart(path, 132);
  return bytes.size() == 132 && bytes.compare(128, 4, "DICM") == 0;
}

/// True when a file without the preamble starts like a DICOM data set, as files of old archives
/// do (ACR-NEMA style, or a meta group without the 128 bytes before it): its first two elements,
/// little endian with explicit or implicit VR, are a group 0002 or 0008 element of a sane length
/// followed by one of the same or a later group (up to 0028) and, within the same group, a later
/// element. Two elements that agree make a chance match by other binary data unlikely.
bool looksLikeDicomWithoutPreamble(const fs::path& path) {
  const std::string b = fileStart(path, 4096);
  auto u16 = [&](std::size_t at) { return unsigned(std::uint8_t(b[at])) | unsigned(std::uint8_t(b[at + 1])) << 8; };
  auto u32 = [&](std::size_t at) { return std::uint32_t(u16(at)) | std::uint32_t(u16(at + 2)) << 16; };
  for (const bool explicitVr : {true, false}) {
    std::size_t at = 0;
    unsigned group = 0, element = 0;
    bool plausible = true;
    for (int n = 0; n < 2 && plausible; ++n) {
      if (at + 8 > b.size()) {
        plausible = false;
        break;
      }
      const unsigned g = u16(at), e = u16(at + 2);
      std::uint64_t length = 0, head = 8;
      if (explicitVr) {
        if (!isVr(b.data() + at + 4)) {
          plausible = false;
          break;
        }
        const std::string vr = b.substr(at + 4, 2);
        const bool longForm = vr == "OB" || vr == "OD" || vr == "OF" || vr == "OL" || vr == "OV" || vr == "OW" ||
                              vr == "SQ" || vr == "SV" || vr == "UC" || vr == "UN" || vr == "UR" || vr == "UT" ||
                              vr == "UV";
        if (longForm) {
          if (at + 12 > b.size()) {
            plausible = false;
            break;
          }
          length = u32(at + 8);
          head = 12;
        } else {
          length = u16(at + 6);
        }
      } else {
        length = u32(at + 4);
      }
      if (n == 0)
        plausible = (g == 0x0002 || g == 0x0008) && length <= 1024;
      else
        plausible = g % 2 == 0 && g <= 0x0028 && (g > group || (g == group && e > element)) &&
                    (length <= 1024 || (length == 0xFFFFFFFFu && explicitVr));
      group = g;
      element = e;
      at += std::size_t(head + length);
    }
    if (plausible) return true;
  }
  return false;
}

bool hasDicomExtension(const fs::path& path) {
  const std::string ext = lower(path.extension().string());
  return ext == ".dcm" || ext == ".dicom" || ext == ".ima";
}

bool isDicomdirName(const fs::path& path) { return lower(path.filename().string()) == "dicomdir"; }

namespace {

bool endsWith(const std::string& name, const std::string& tail) {
  return name.size() > tail.size() && name.compare(name.size() - tail.size(), tail.size(), tail) == 0;
}

/// The .hdr beside an .img (or .img.gz) of the same stem, in the case the .img has; empty if none.
fs::path pairedHeader(const fs::path& image) {
  std::string name = image.filename().string();
  const bool gz = endsWith(lower(name), ".gz");
  if (gz) name.resize(name.size() - 3);
  name.resize(name.size() - 4);  // ".img"
  const bool upper = image.filename().string().find(".IMG") != std::string::npos;
  for (const char* ext : {".hdr", ".hdr.gz", ".HDR", ".HDR.gz"}) {
    const fs::path header = image.parent_path() / (name + ext);
    std::error_code ignored;
    if ((std::string(ext).find("HDR") != std::string::npos) == upper && fs::exists(header, ignored)) return header;
  }
  return {};
}

bool hasTiffExtension(const fs::path& name) {
  const std::string ext = lower(name.extension().string());
  return ext == ".tif" || ext == ".tiff";
}

/// Names left out of a folder: hidden files, among them the "._name" files macOS leaves beside
/// every file it copies.
bool isHidden(const fs::path& name) { return name.filename().string().rfind('.', 0) == 0; }

}  // namespace

bool isNiftiName(const fs::path& path) {
  const std::string name = lower(path.filename().string());
  if (endsWith(name, ".nii") || endsWith(name, ".nii.gz") || endsWith(name, ".hdr") || endsWith(name, ".hdr.gz"))
    return true;
  // An .img is the image half of a pair only when its header lies beside it (a raw file may be
  // called .img too).
  return (endsWith(name, ".img") || endsWith(name, ".img.gz")) && !pairedHeader(path).empty();
}

bool isTiffStackName(const fs::path& path) {
  if (hasTiffExtension(path)) return true;
  // A folder is a TIFF stack when it holds TIFF files and no DICOM file (a DICOM folder may hold
  // other images beside its series); whether its TIFF files form a stack the reader tells.
  std::error_code ec;
  if (!fs::is_directory(path, ec)) return false;
  bool tiff = false;
  for (const fs::directory_entry& e : fs::directory_iterator(path, ec)) {
    std::error_code fec;
    if (e.is_regular_file(fec) && hasTiffExtension(e.path()) && !isHidden(e.path().filename())) {
      tiff = true;
      break;
    }
  }
  if (!tiff || ec) return false;
  int seen = 0;
  fs::recursive_directory_iterator it(path, fs::directory_options::skip_permission_denied, ec), end;
  for (; !ec && it != end && ++seen <= kMaxFolderEntriesChecked; it.increment(ec)) {
    std::error_code fec;
    if (it->is_regular_file(fec) && !hasTiffExtension(it->path()) && isDicomInput(it->path())) return false;
  }
  return true;
}

fs::path resolveDataFile(const fs::path& header, const std::string& name, bool allowOutside, const std::string& field) {
  const fs::path named(name);
  const fs::path folder = header.has_parent_path() ? header.parent_path() : fs::path(".");
  const fs::path resolved = named.is_absolute() ? named : folder / named;
  if (allowOutside) return resolved;
  const std::string advice = " (refused unless data outside the header's folder is allowed: --allow-outside-data)";
  if (named.is_absolute())
    throw InputError(quoted(header) + ": '" + field + name + "' is an absolute path, outside the header's folder" +
                     advice);
  std::error_code ec;
  const fs::path base = fs::weakly_canonical(fs::absolute(folder, ec), ec);
  if (ec) throw InputError(quoted(header) + ": cannot resolve the header's folder (" + ec.message() + ")");
  const fs::path target = fs::weakly_canonical(fs::absolute(resolved, ec), ec);
  if (ec) throw InputError(quoted(header) + ": '" + field + name + "': cannot resolve (" + ec.message() + ")");
  const fs::path inside = target.lexically_relative(base);
  if (inside.empty() || inside == "." || *inside.begin() == "..")
    throw InputError(quoted(header) + ": '" + field + name + "' resolves to " + quoted(target) +
                     ", outside the header's folder " + quoted(base) + advice);
  return resolved;
}

}  // namespace nyqvol::readers

namespace nyqvol {

namespace fs = std::filesystem;

bool isDicomInput(const fs::path& path) {
  std::error_code ec;
  // A folder is DICOM unless it is a TIFF stack's (TIFF files and no DICOM file: isTiffStackName).
  if (fs::is_directory(path, ec)) return !readers::isTiffStackName(path);
  if (readers::isDicomdirName(path) || readers::hasDicomExtension(path)) return true;
  const std::string ext = readers::lower(path.extension().string());
  if (ext == ".vdb" || ext == ".nrrd" || ext == ".nhdr" || ext == ".raw") return false;
  return fs::is_regular_file(path, ec) &&
         (readers::hasDicmPreamble(path) || readers::looksLikeDicomWithoutPreamble(path));
}

}  // namespace nyqvol
