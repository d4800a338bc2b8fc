// Inflating gzip (NIfTI's .nii.gz) and zlib (MetaImage's CompressedData) streams with zlib's
// inflate() directly rather than gzread(): gzread returns what it has when a stream ends early
// and never reports a missing trailer, so a cut .nii.gz would load with its tail silently lost.
// Here every member must reach its end (Z_STREAM_END), where zlib checks the trailer's CRC-32
// and ISIZE (gzip) or Adler-32 (zlib) against the bytes inflated.
#include "data/readers.h"

#include <nyqvol/core/io.h>

#include <zlib.h>

#include <algorithm>
#include <cstring>
#include <string>

namespace nyqvol::readers {

namespace fs = std::filesystem;

namespace {

/// Compressed bytes read at a time, and the scratch buffer for inflated bytes nobody wants.
constexpr std::uint64_t kInChunkBytes = std::uint64_t(1) << 20;
constexpr std::size_t kScratchBytes = std::size_t(1) << 16;

struct Inflater {
  z_stream zs{};
  bool open = false;
  ~Inflater() {
    if (open) inflateEnd(&zs);
  }
};

}  // namespace

std::uint64_t inflateStream(const fs::path& shown, const InputFile& file, std::uint64_t begin, std::uint64_t end,
                            StreamFormat format, std::uint64_t skip, char* out, std::size_t outSize) {
  const char* kind = format == StreamFormat::Gzip ? "gzip" : "zlib";
  end = std::min(end, file.size());
  if (begin >= end) throw InputError(quoted(shown) + ": empty " + std::string(kind) + " stream");
  Inflater inf;
  // 16 + MAX_WBITS: gzip only; 32 + MAX_WBITS: a zlib or a gzip header, detected.
  if (inflateInit2(&inf.zs, (format == StreamFormat::Gzip ? 16 : 32) + MAX_WBITS) != Z_OK)
    throw InputError(quoted(shown) + ": cannot start zlib");
  inf.open = true;

  std::vector<char> scratch(kScratchBytes);
  std::uint64_t produced = 0;  // bytes inflated so far, over all members
  std::uint64_t pos = begin;
  std::string chunk;
  bool memberEnded = false;
  // Points next_out at the part of out that the next bytes fill, or at the scratch buffer.
  auto placeOutput = [&] {
    if (produced >= skip && produced - skip < outSize) {
      inf.zs.next_out = reinterpret_cast<Bytef*>(out + (produced - skip));
      inf.zs.avail_out = uInt(std::min<std::uint64_t>(outSize - (produced - skip), 1u << 30));
    } else {
      std::uint64_t room = kScratchBytes;
      if (produced < skip) room = std::min<std::uint64_t>(room, skip - produced);
      inf.zs.next_out = reinterpret_cast<Bytef*>(scratch.data());
      inf.zs.avail_out = uInt(room);
    }
  };
  while (true) {
    if (inf.zs.avail_in == 0) {
      if (pos >= end) break;
      chunk = file.read(pos, std::min(kInChunkBytes, end - pos));
      pos += chunk.size();
      inf.zs.next_in = reinterpret_cast<Bytef*>(chunk.data());
      inf.zs.avail_in = uInt(chunk.size());
    }
    placeOutput();
    const uInt before = inf.zs.avail_out;
    const int ret = inflate(&inf.zs, Z_NO_FLUSH);
    produced += before - inf.zs.avail_out;
    if (ret == Z_STREAM_END) {
      memberEnded = true;
      // Another gzip member may follow (gzip allows concatenated members, gzread reads them all);
      // anything else after the stream is refused as trailing bytes.
      std::uint64_t restAt = pos - inf.zs.avail_in;
      if (restAt >= end) break;
      const std::string magic = file.read(restAt, std::min<std::uint64_t>(2, end - restAt));
      if (format != StreamFormat::Gzip || magic != "\x1f\x8b")
        throw InputError(quoted(shown) + ": " + std::to_string(end - restAt) + " bytes after the end of the " + kind +
                         " stream (trailing junk)");
      if (inflateReset(&inf.zs) != Z_OK) throw InputError(quoted(shown) + ": cannot restart zlib");
      memberEnded = false;
      continue;
    }
    if (ret == Z_BUF_ERROR && inf.zs.avail_in == 0) continue;  // needs more input: read on
    if (ret != Z_OK) {
      const std::string what = inf.zs.msg ? inf.zs.msg : ("zlib error " + std::to_string(ret));
      throw InputError(quoted(shown) + ": corrupt " + std::string(kind) + " stream (" + what + ")");
    }
  }
  if (!memberEnded)
    throw InputError(quoted(shown) + ": truncated " + std::string(kind) + " stream (no trailer): it ends after " +
                     std::to_string(produced) + " inflated bytes");
  return produced;
}

}  // namespace nyqvol::readers
