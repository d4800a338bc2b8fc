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

// One inflation of the stream of file's bytes [pos, end): the input read in chunks, the output
// placed past the first skip inflated bytes into out, the rest into a scratch buffer.
class StreamRun {
 public:
  StreamRun(const fs::path& shown, const InputFile& file, std::uint64_t begin, std::uint64_t end, StreamFormat format,
            std::uint64_t skip, char* out, std::size_t outSize)
      : mShown(shown),
        mFile(file),
        mEnd(end),
        mFormat(format),
        mKind(format == StreamFormat::Gzip ? "gzip" : "zlib"),
        mSkip(skip),
        mOut(out),
        mOutSize(outSize),
        mPos(begin) {}

  std::uint64_t produced() const { return mProduced; }
  bool inputUsed() const { return mInf.zs.avail_in == 0; }

  void start() {
    // 16 + MAX_WBITS: gzip only; 32 + MAX_WBITS: a zlib or a gzip header, detected.
    if (inflateInit2(&mInf.zs, (mFormat == StreamFormat::Gzip ? 16 : 32) + MAX_WBITS) != Z_OK)
      throw InputError(quoted(mShown) + ": cannot start zlib");
    mInf.open = true;
    mScratch.resize(kScratchBytes);
  }

  // Reads the next chunk of input; false when the stream's bytes are all read.
  bool refill() {
    if (mPos >= mEnd) return false;
    mChunk = mFile.read(mPos, std::min(kInChunkBytes, mEnd - mPos));
    mPos += mChunk.size();
    mInf.zs.next_in = reinterpret_cast<Bytef*>(mChunk.data());
    mInf.zs.avail_in = uInt(mChunk.size());
    return true;
  }

  // Inflates into the place the next bytes belong; zlib's return code.
  int inflateSome() {
    placeOutput();
    const uInt before = mInf.zs.avail_out;
    const int ret = inflate(&mInf.zs, Z_NO_FLUSH);
    mProduced += before - mInf.zs.avail_out;
    return ret;
  }

  // After a member's end: true when another gzip member follows (zlib restarted for it), false
  // at the end of the stream's bytes.
  bool nextMember() {
    // Another gzip member may follow (gzip allows concatenated members, gzread reads them all);
    // anything else after the stream is refused as trailing bytes.
    std::uint64_t restAt = mPos - mInf.zs.avail_in;
    if (restAt >= mEnd) return false;
    const std::string magic = mFile.read(restAt, std::min<std::uint64_t>(2, mEnd - restAt));
    if (mFormat != StreamFormat::Gzip || magic != "\x1f\x8b")
      throw InputError(quoted(mShown) + ": " + std::to_string(mEnd - restAt) + " bytes after the end of the " + mKind +
                       " stream (trailing junk)");
    if (inflateReset(&mInf.zs) != Z_OK) throw InputError(quoted(mShown) + ": cannot restart zlib");
    return true;
  }

  [[noreturn]] void corrupt(int ret) const {
    const std::string what = mInf.zs.msg ? mInf.zs.msg : ("zlib error " + std::to_string(ret));
    throw InputError(quoted(mShown) + ": corrupt " + std::string(mKind) + " stream (" + what + ")");
  }

 private:
  // Points next_out at the part of out that the next bytes fill, or at the scratch buffer.
  void placeOutput() {
    if (mProduced >= mSkip && mProduced - mSkip < mOutSize) {
      mInf.zs.next_out = reinterpret_cast<Bytef*>(mOut + (mProduced - mSkip));
      mInf.zs.avail_out = uInt(std::min<std::uint64_t>(mOutSize - (mProduced - mSkip), 1u << 30));
    } else {
      std::uint64_t room = kScratchBytes;
      if (mProduced < mSkip) room = std::min<std::uint64_t>(room, mSkip - mProduced);
      mInf.zs.next_out = reinterpret_cast<Bytef*>(mScratch.data());
      mInf.zs.avail_out = uInt(room);
    }
  }

  const fs::path& mShown;
  const InputFile& mFile;
  const std::uint64_t mEnd;
  const StreamFormat mFormat;
  const char* const mKind;
  const std::uint64_t mSkip;
  char* const mOut;
  const std::size_t mOutSize;
  Inflater mInf;
  std::vector<char> mScratch;
  std::uint64_t mProduced = 0;  // bytes inflated so far, over all members
  std::uint64_t mPos;
  std::string mChunk;
};

}  // namespace

std::uint64_t inflateStream(const fs::path& shown, const InputFile& file, std::uint64_t begin, std::uint64_t end,
                            StreamFormat format, std::uint64_t skip, char* out, std::size_t outSize) {
  const char* kind = format == StreamFormat::Gzip ? "gzip" : "zlib";
  end = std::min(end, file.size());
  if (begin >= end) throw InputError(quoted(shown) + ": empty " + std::string(kind) + " stream");
  StreamRun run(shown, file, begin, end, format, skip, out, outSize);
  run.start();

  bool memberEnded = false;
  while (true) {
    if (run.inputUsed() && !run.refill()) break;
    const int ret = run.inflateSome();
    if (ret == Z_STREAM_END) {
      memberEnded = true;
      if (!run.nextMember()) break;
      memberEnded = false;
      continue;
    }
    if (ret == Z_BUF_ERROR && run.inputUsed()) continue;  // needs more input: read on
    if (ret != Z_OK) run.corrupt(ret);
  }
  if (!memberEnded)
    throw InputError(quoted(shown) + ": truncated " + std::string(kind) + " stream (no trailer): it ends after " +
                     std::to_string(run.produced()) + " inflated bytes");
  return run.produced();
}

}  // namespace nyqvol::readers
