// OpenVDB 10's readers of a compressed chunk, io::unzipFromStream and io::bloscFromStream, read
// a chunk that the file says is stored uncompressed before they compare its size with the buffer
// it is read into: a damaged or hostile .vdb overflows the heap by as many bytes as it likes
// (found by fuzz_vdb under AddressSanitizer; fixed upstream in OpenVDB 11, commit f02e7e1, "Fix
// for potential crash when reading invalid .vdb files"). Debian 12 ships 10.0.1.
//
// The definitions below take the place of the library's, under the same names, for every caller
// in a program that loads libnyqvol before libopenvdb (every program this project links, and any
// that links nyqvol::nyqvol: it comes first on the link line; libopenvdb calls both through its
// PLT, so its own callers get these too). They check every size a chunk claims before anything
// is read or allocated:
//   - stored uncompressed: the size must be the buffer's;
//   - compressed: the size must be within the codec's bound for the buffer (zlib's compressBound,
//     blosc's BLOSC_MAX_OVERHEAD), so a damaged size cannot ask for gigabytes;
//   - the chunk must lie within the stream, and (blosc) its own header must agree with both.
// They keep default visibility in a library built with hidden visibility (src/CMakeLists.txt):
// only an exported definition takes the place of libopenvdb's.
// The messages say "damaged chunk", so a test can tell that these ran (data/vdb_grid_test.cpp).
#include <openvdb/version.h>

#if OPENVDB_LIBRARY_MAJOR_VERSION_NUMBER < 11

#include <openvdb/Exceptions.h>
#include <openvdb/io/Compression.h>

#include <blosc.h>
#include <zlib.h>

#include <cstdint>
#include <istream>
#include <limits>
#include <string>
#include <vector>

namespace openvdb {
OPENVDB_USE_VERSION_NAMESPACE
namespace OPENVDB_VERSION_NAME {
namespace io {

namespace {

std::string bytes(std::uint64_t n) { return std::to_string(n) + (n == 1 ? " byte" : " bytes"); }

/// The signed size that starts every chunk: negative for a chunk stored uncompressed.
std::int64_t readChunkSize(std::istream& is, const char* codec) {
  std::int64_t size = 0;
  is.read(reinterpret_cast<char*>(&size), sizeof(size));
  if (!is.good())
    OPENVDB_THROW(RuntimeError, std::string("damaged ") + codec + " chunk: the data ends inside its size");
  return size;
}

/// Reads (or, with no buffer, skips) a chunk stored uncompressed, once its size is the buffer's.
void readStored(std::istream& is, char* data, std::size_t numBytes, std::int64_t size, const char* codec) {
  // -size without overflow, INT64_MIN included.
  const std::uint64_t stored = std::uint64_t(0) - std::uint64_t(size);
  if (stored != numBytes)
    OPENVDB_THROW(RuntimeError, std::string("damaged ") + codec + " chunk: stored uncompressed with " + bytes(stored) +
                                    " where " + bytes(numBytes) + " were expected");
  if (data == nullptr) {
    is.seekg(std::streamoff(numBytes), std::ios_base::cur);
    return;
  }
  is.read(data, std::streamsize(numBytes));
  if (std::size_t(is.gcount()) != numBytes)
    OPENVDB_THROW(RuntimeError, std::string("damaged ") + codec + " chunk: the data ends " +
                                    bytes(numBytes - std::size_t(is.gcount())) + " short of its " + bytes(numBytes));
}

/// Reads a compressed chunk of `size` bytes once that size is within `bound`; skips it (and
/// returns nothing) when there is no buffer to fill.
std::vector<char> readCompressed(std::istream& is, bool skip, std::size_t numBytes, std::int64_t size,
                                 std::uint64_t bound, const char* codec) {
  if (std::uint64_t(size) > bound)
    OPENVDB_THROW(RuntimeError, std::string("damaged ") + codec + " chunk: " + bytes(std::uint64_t(size)) +
                                    " of compressed data for " + bytes(numBytes) + " (at most " + bytes(bound) +
                                    " can hold them)");
  if (skip) {
    is.seekg(std::streamoff(size), std::ios_base::cur);
    return {};
  }
  std::vector<char> packed(static_cast<std::size_t>(size));
  is.read(packed.data(), std::streamsize(size));
  if (is.gcount() != std::streamsize(size))
    OPENVDB_THROW(RuntimeError, std::string("damaged ") + codec + " chunk: the data ends " +
                                    bytes(std::uint64_t(size) - std::uint64_t(is.gcount())) + " short of its " +
                                    bytes(std::uint64_t(size)));
  return packed;
}

}  // namespace

__attribute__((visibility("default"))) void unzipFromStream(std::istream& is, char* data, size_t numBytes) {
  const std::int64_t size = readChunkSize(is, "zip");
  if (size <= 0) return readStored(is, data, numBytes, size, "zip");
  if (numBytes > std::numeric_limits<uLong>::max())
    OPENVDB_THROW(RuntimeError, "damaged zip chunk: " + bytes(numBytes) + " is more than zlib can inflate at once");
  const std::vector<char> packed =
      readCompressed(is, data == nullptr, numBytes, size, compressBound(uLong(numBytes)), "zip");
  if (data == nullptr) return;
  uLongf inflated = uLongf(numBytes);
  const int status = uncompress(reinterpret_cast<Bytef*>(data), &inflated,
                                reinterpret_cast<const Bytef*>(packed.data()), uLong(packed.size()));
  if (status != Z_OK)
    OPENVDB_THROW(RuntimeError, std::string("damaged zip chunk: zlib cannot inflate it (") +
                                    (status == Z_DATA_ERROR  ? "corrupt data"
                                     : status == Z_BUF_ERROR ? "too much data"
                                                             : "error " + std::to_string(status)) +
                                    ")");
  if (inflated != numBytes)
    OPENVDB_THROW(RuntimeError,
                  "damaged zip chunk: inflates to " + bytes(inflated) + " where " + bytes(numBytes) + " were expected");
}

__attribute__((visibility("default"))) void bloscFromStream(std::istream& is, char* data, size_t numBytes) {
  const std::int64_t size = readChunkSize(is, "blosc");
  if (size <= 0) return readStored(is, data, numBytes, size, "blosc");
  const std::vector<char> packed =
      readCompressed(is, data == nullptr, numBytes, size, std::uint64_t(numBytes) + BLOSC_MAX_OVERHEAD, "blosc");
  if (data == nullptr) return;
  // blosc trusts its own header for how much it reads and writes: it must agree with the chunk.
  if (packed.size() < BLOSC_MIN_HEADER_LENGTH)
    OPENVDB_THROW(RuntimeError, "damaged blosc chunk: " + bytes(packed.size()) + ", shorter than blosc's header");
  std::size_t headerBytes = 0, headerPacked = 0, blockSize = 0;
  blosc_cbuffer_sizes(packed.data(), &headerBytes, &headerPacked, &blockSize);
  if (headerBytes != numBytes || headerPacked != packed.size())
    OPENVDB_THROW(RuntimeError, "damaged blosc chunk: its header promises " + bytes(headerBytes) + " from " +
                                    bytes(headerPacked) + " where the file has " + bytes(numBytes) + " from " +
                                    bytes(packed.size()));
  const int unpacked = blosc_decompress_ctx(packed.data(), data, numBytes, /*numinternalthreads=*/1);
  if (unpacked < 0 || std::size_t(unpacked) != numBytes)
    OPENVDB_THROW(RuntimeError,
                  "damaged blosc chunk: blosc decompresses it to " +
                      (unpacked < 0 ? "an error (" + std::to_string(unpacked) + ")" : bytes(std::uint64_t(unpacked))) +
                      " where " + bytes(numBytes) + " were expected");
}

}  // namespace io
}  // namespace OPENVDB_VERSION_NAME
}  // namespace openvdb

#endif  // OPENVDB_LIBRARY_MAJOR_VERSION_NUMBER < 11
