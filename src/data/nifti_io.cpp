// NIfTI-1 and NIfTI-2 volumes through libnifti (Debian libnifti2-dev): .nii and .nii.gz, and
// header/image pairs (.hdr + .img, either gzipped; NIfTI-1 pairs and Analyze 7.5).
#include "data/readers.h"
#include "plugins/plugin_api.h"

#include <nyqvol/core/io.h>

extern "C" {
#include <nifti2_io.h>
}

#include <glm/glm.hpp>

#include <climits>
#include <cmath>
#include <limits>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <utility>

namespace nyqvol::readers {

namespace fs = std::filesystem;

namespace {

struct NiftiImageFree {
  void operator()(nifti_image* nim) const { nifti_image_free(nim); }
};
using NiftiImage = std::unique_ptr<nifti_image, NiftiImageFree>;

/// libnifti reports its problems on stderr at debug level 1; the messages it would print are
/// replaced by our one-line errors, so it is quiet.
void quietNifti() {
  static std::once_flag once;
  std::call_once(once, [] { nifti_set_debug_level(0); });
}

std::optional<ScalarType> niftiType(int datatype) {
  switch (datatype) {
    case DT_UINT8: return ScalarType::UInt8;
    case DT_INT8: return ScalarType::Int8;
    case DT_UINT16: return ScalarType::UInt16;
    case DT_INT16: return ScalarType::Int16;
    case DT_UINT32: return ScalarType::UInt32;
    case DT_INT32: return ScalarType::Int32;
    case DT_FLOAT32: return ScalarType::Float32;
    case DT_FLOAT64: return ScalarType::Float64;
    default: return std::nullopt;
  }
}

/// libnifti's row-major matrix as glm's column vectors.
glm::dmat4 toGlm(const nifti_dmat44& m) {
  glm::dmat4 g(1.0);
  for (int row = 0; row < 4; ++row)
    for (int col = 0; col < 4; ++col) g[col][row] = m.m[row][col];
  return g;
}

/// Deflate expands at most 1032:1, so a .nii.gz whose header asks more of its bytes is refused
/// before anything is allocated.
constexpr std::uint64_t kMaxDeflateRatio = 1032;

/// nifti_image::byteorder of big-endian files (libnifti's MSB_FIRST, which its header keeps to itself).
constexpr int kMsbFirst = 2;

}  // namespace

namespace {

bool endsWith(const std::string& name, const std::string& tail) {
  return name.size() > tail.size() && name.compare(name.size() - tail.size(), tail.size(), tail) == 0;
}

/// The header libnifti reads (and, for a .nii, the whole file's layout); refused by name when it
/// cannot read one.
NiftiImage readNiftiHeader(const fs::path& path) {
  NiftiImage header(nifti_image_read(path.c_str(), 0));
  if (!header)
    throw InputError(
        quoted(path) +
        ": not a NIfTI-1 or NIfTI-2 file (or Analyze 7.5 header), or its header is "
        "damaged (bad magic, sizes or datatype)" +
        (endsWith(lower(path.filename().string()), ".hdr") || endsWith(lower(path.filename().string()), ".hdr.gz")
             ? std::string(" or the .img beside it is missing")
             : std::string()));
  return header;
}

/// The voxels the header describes: a 3D volume or a series of frames of one, of a scalar type.
struct NiftiShape {
  glm::ivec3 dims{0};
  std::int64_t frames = 1;
  ScalarType type = ScalarType::UInt8;
};

NiftiShape checkedShape(const fs::path& path, const nifti_image& h) {
  for (int a = 5; a <= 7; ++a)
    if (h.ndim >= a && h.dim[a] > 1)
      throw InputError(quoted(path) + ": " + std::to_string(h.ndim) + "-dimensional data (dim[" + std::to_string(a) +
                       "] is " + std::to_string(h.dim[a]) + "); nyqvol loads 3D volumes and frames of 4D files");
  const std::int64_t n[4] = {h.nx, h.ny, h.nz, h.ndim >= 4 ? h.nt : 1};
  for (std::int64_t v : n)
    if (v < 1 || v > INT_MAX)
      throw InputError(quoted(path) + ": sizes " + std::to_string(n[0]) + " " + std::to_string(n[1]) + " " +
                       std::to_string(n[2]) + " " + std::to_string(n[3]) + " out of range (1 to " +
                       std::to_string(INT_MAX) + " per axis)");
  NiftiShape shape;
  shape.dims = glm::ivec3{int(n[0]), int(n[1]), int(n[2])};
  shape.frames = n[3];
  const std::optional<ScalarType> type = niftiType(h.datatype);
  if (!type)
    throw InputError(quoted(path) + ": datatype " + nifti_datatype_string(h.datatype) +
                     " is not supported (allowed: scalar uint8, int8, uint16, int16, uint32, int32, float32, float64)");
  shape.type = *type;
  return shape;
}

/// The frame to load: options.frame, which must exist; without it, a 4D file is refused.
int chosenFrame(const fs::path& path, std::int64_t frames, const LoadOptions& options) {
  if (options.frame) {
    if (*options.frame < 0 || *options.frame >= frames)
      throw InputError(quoted(path) + ": frame " + std::to_string(*options.frame) + " does not exist (the file holds " +
                       std::to_string(frames) +
                       (frames == 1 ? " frame: 0)" : " frames: 0 to " + std::to_string(frames - 1) + ")"));
    return *options.frame;
  }
  if (frames > 1)
    throw InputError(quoted(path) + ": a 4D file of " + std::to_string(frames) +
                     " frames: choose one with --frame N (0 to " + std::to_string(frames - 1) + ")");
  return 0;
}

/// The bytes of one frame, once the sizes are checked against the file before libnifti
/// allocates what the header claims.
std::uint64_t checkedFrameBytes(const fs::path& path, const fs::path& dataPath, const InputFile& file,
                                const nifti_image& h, bool gz, const NiftiShape& shape) {
  const glm::ivec3 dims = shape.dims;
  const std::int64_t frames = shape.frames;
  const std::uint64_t frameBytes = checkedByteCount(path, dims, shape.type);
  std::uint64_t allBytes = 0;
  if (__builtin_mul_overflow(frameBytes, std::uint64_t(frames), &allBytes))
    throw InputError(quoted(path) + ": " + std::to_string(frames) + " frames of " + dimsText(dims) +
                     " need more than 2^64 bytes");
  if (gz) {
    if (frameBytes > kMaxDeflateRatio * file.size() + 64)
      throw InputError(quoted(path) + ": gzip data of " + std::to_string(file.size()) + " bytes cannot hold the " +
                       std::to_string(frameBytes) +
                       " bytes a frame of the header's sizes and datatype needs (truncated, "
                       "or wrong sizes)");
  } else {
    const std::uint64_t offset = h.iname_offset > 0 ? std::uint64_t(h.iname_offset) : 0;
    if (offset > file.size() || file.size() - offset < allBytes)
      throw InputError(
          quoted(dataPath) + ": truncated: " + std::to_string(file.size() > offset ? file.size() - offset : 0) +
          " bytes of voxel data after offset " + std::to_string(offset) + ", expected " + std::to_string(allBytes) +
          " for " + std::to_string(frames) + " x " + dimsText(dims) + " " + std::string(toString(shape.type)));
  }
  return frameBytes;
}

/// The stored bytes of one frame. The voxels are read here rather than by nifti_image_load(),
/// which silently replaces NaN and infinite floats by 0: such files are refused by name, as every
/// reader does. A .gz is inflated with zlib's inflate() to its very end (inflateStream()), so that
/// a stream cut short or without its trailer is refused rather than read as far as it goes (gzread
/// tolerates both).
std::string frameData(const fs::path& dataPath, const InputFile& file, const nifti_image& h, bool gz, int frame,
                      std::uint64_t frameBytes) {
  const std::uint64_t at = std::uint64_t(h.iname_offset > 0 ? h.iname_offset : 0) + std::uint64_t(frame) * frameBytes;
  if (!gz) return file.read(at, frameBytes);
  std::string bytes(frameBytes, '\0');
  const std::uint64_t total =
      inflateStream(dataPath, file, 0, file.size(), StreamFormat::Gzip, at, bytes.data(), bytes.size());
  if (total < at + frameBytes)
    throw InputError(quoted(dataPath) + ": truncated: the gzip stream inflates to " + std::to_string(total) +
                     " bytes, but the voxels of frame " + std::to_string(frame) + " end at byte " +
                     std::to_string(at + frameBytes));
  return bytes;
}

/// The load note's first parts: an Analyze header's placement, the frame of a 4D file.
std::string headerNote(const nifti_image& h, int frame, std::int64_t frames) {
  std::string note;
  if (h.nifti_type == NIFTI_FTYPE_ANALYZE) note = "Analyze 7.5 header: placed by pixdim only (no orientation)";
  if (frames > 1)
    note += std::string(note.empty() ? "" : "; ") + "NIfTI frame " + std::to_string(frame) + " of " +
            std::to_string(frames) + " (0 to " + std::to_string(frames - 1) + ")";
  return note;
}

/// Applies the header's scaling to values, saying so in note.
/// scl_slope 0 means "no scaling" (NIfTI-1 standard); otherwise value = slope * stored + inter.
void applyScaling(const fs::path& path, const nifti_image& h, std::vector<float>& values, glm::ivec3 dims,
                  std::string& note) {
  const double slope = h.scl_slope, inter = h.scl_inter;
  if (slope == 0.0 || (slope == 1.0 && inter == 0.0)) return;
  if (!std::isfinite(slope) || !std::isfinite(inter))
    throw InputError(quoted(path) + ": scl_slope " + numberText(slope) + " and scl_inter " + numberText(inter) +
                     " must be finite");
  requireFinite(values, dims, path);  // the stored voxel, before scaling hides it
  constexpr double kFloatMax = double(std::numeric_limits<float>::max());
  for (std::size_t i = 0; i < values.size(); ++i) {
    const double v = slope * double(values[i]) + inter;
    if (!(std::abs(v) <= kFloatMax))
      throw InputError(quoted(path) + ": voxel " + std::to_string(i) + " scaled by scl_slope " + numberText(slope) +
                       " and scl_inter " + numberText(inter) + " is " + numberText(v) + ", beyond the float range");
    values[i] = float(v);
  }
  note += std::string(note.empty() ? "" : "; ") + "NIfTI scl_slope " + numberText(slope) + " and scl_inter " +
          numberText(inter) + " applied";
}

/// The index-to-world map: NIfTI's own order of preference, the sform where its code is set, else
/// the qform (which libnifti builds from pixdim alone when qform_code is 0).
glm::dmat4 fileMap(const nifti_image& h, const LoadOptions& options) {
  glm::dmat4 m = toGlm(h.sform_code > 0 ? h.sto_xyz : h.qto_xyz);
  if (options.spacing)  // the file's axes keep their directions, with the lengths given
    for (int a = 0; a < 3; ++a) {
      const double len = glm::length(glm::dvec3(m[a]));
      if (len > 0.0 && std::isfinite(len)) m[a] = glm::dvec4(glm::dvec3(m[a]) * ((*options.spacing)[a] / len), 0.0);
    }
  return m;
}

Volume readNifti(const fs::path& path, const LoadOptions& options) {
  quietNifti();
  // Refuses what is missing, a folder or a special file (a FIFO would block libnifti) by name;
  // libnifti then opens the file by its name, since it chooses the format by the extension.
  const InputFile headerFile(path);
  const NiftiImage header = readNiftiHeader(path);
  const nifti_image& h = *header;
  // A pair keeps its voxels in the image file libnifti names (the .img beside the .hdr); a .nii
  // in itself. The data file gets the same checks (a regular file, its size) before it is read.
  const bool pair = h.nifti_type == NIFTI_FTYPE_ANALYZE || h.nifti_type == NIFTI_FTYPE_NIFTI1_2 ||
                    h.nifti_type == NIFTI_FTYPE_NIFTI2_2;
  const fs::path dataPath = pair && h.iname ? fs::path(h.iname) : path;
  std::optional<InputFile> dataInput;
  if (dataPath != path) dataInput.emplace(dataPath);
  const InputFile& file = dataInput ? *dataInput : headerFile;
  const bool gz = lower(dataPath.extension().string()) == ".gz";
  const NiftiShape shape = checkedShape(path, h);
  const glm::ivec3 dims = shape.dims;
  const int frame = chosenFrame(path, shape.frames, options);
  const std::uint64_t frameBytes = checkedFrameBytes(path, dataPath, file, h, gz, shape);

  // The memory the load takes (the stored bytes, the floats, the tree) is checked before anything
  // is allocated: a gzip bomb's header may claim what this process cannot have.
  shouldMap(path, options, dims, shape.type, false);
  std::string bytes = frameData(dataPath, file, h, gz, frame, frameBytes);
  std::vector<float> values = decodeVoxels(path, bytes.data(), dims, shape.type, h.byteorder == kMsbFirst);
  bytes = std::string();
  std::string note = headerNote(h, frame, shape.frames);
  applyScaling(path, h, values, dims, note);
  requireFinite(values, dims, path);

  // The whole map is kept: axis swaps (sagittal files) and mirrors reorder the voxels, an oblique
  // map becomes the volume's affine map (placedVolume()), so each voxel sits where the file's
  // affine puts it.
  const bool sform = h.sform_code > 0;
  Volume volume = placedVolume(path, dims, std::move(values), fileMap(h, options),
                               sform              ? "the sform (srow_x/y/z)"
                               : h.qform_code > 0 ? "the qform"
                                                  : "pixdim",
                               options.origin);
  if (pair) volume = withDataFile(volume, fs::absolute(dataPath));  // no output may replace it
  // Nor the header, when the pair was named by its .img (libnifti's fname is the .hdr it read).
  if (pair && h.fname) volume = withOtherInputFiles(volume, {fs::absolute(h.fname)});
  return note.empty() ? volume : withLoadNote(volume, note);
}

}  // namespace

}  // namespace nyqvol::readers

const nyqvol::plugins::VolumeReaderFunctions* nyqvolNiftiPlugin() {
  static const nyqvol::plugins::VolumeReaderFunctions functions{nyqvol::plugins::kPluginAbi,
                                                                &nyqvol::readers::readNifti};
  return &functions;
}
