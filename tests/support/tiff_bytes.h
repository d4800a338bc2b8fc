/// @file tiff_bytes.h
/// TIFF files written byte by byte (little endian, uncompressed, one strip per page), for test
/// fixtures and fuzz seeds whose stored samples and tags must be exactly the caller's.
#pragma once

#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

namespace nyqvol::test {

/// One page of a TIFF written byte by byte (little endian, uncompressed, one strip), so that the
/// stored samples and tags are exactly the test's: OpenImageIO's writer rescales samples of
/// depths other than 8, 16 and 32 bits.
struct TiffPage {
  int w = 1, h = 1, bits = 8;
  int photometric = 1;                 ///< 0 min-is-white, 1 min-is-black
  int orientation = 0;                 ///< 0: no Orientation tag
  std::string description;             ///< empty: no ImageDescription tag
  std::vector<std::uint32_t> samples;  ///< row after row, as stored
};

inline void put16(std::string& s, std::uint32_t v) {
  s += char(v & 255);
  s += char(v >> 8 & 255);
}
inline void put32(std::string& s, std::uint32_t v) {
  put16(s, v & 0xffff);
  put16(s, v >> 16);
}

/// Samples of whole bytes in the file's (little endian) order; others packed from the most
/// significant bit, each row starting on a byte (TIFF 6.0, BitsPerSample).
inline std::string packedRows(const TiffPage& p) {
  std::string out;
  for (int j = 0; j < p.h; ++j) {
    std::uint64_t bitsHeld = 0;
    int held = 0;
    for (int i = 0; i < p.w; ++i) {
      const std::uint32_t v = p.samples[std::size_t(j * p.w + i)];
      if (p.bits % 8 == 0) {
        for (int b = 0; b < p.bits / 8; ++b) out += char(v >> (8 * b) & 255);
        continue;
      }
      bitsHeld = bitsHeld << p.bits | v;
      held += p.bits;
      for (; held >= 8; held -= 8) out += char(bitsHeld >> (held - 8) & 255);
    }
    if (held > 0) out += char(bitsHeld << (8 - held) & 255);
  }
  return out;
}

/// The bytes of a TIFF file holding `pages`, one IFD each.
/// @throw std::invalid_argument when a page's samples are not w x h.
inline std::string tiffBytes(const std::vector<TiffPage>& pages) {
  std::string s = std::string("II*\0", 4);
  put32(s, 0);
  std::size_t link = 4;  // where the next IFD's offset goes
  for (const TiffPage& p : pages) {
    if (p.samples.size() != std::size_t(p.w * p.h)) throw std::invalid_argument("tiffBytes: samples are not w x h");
    const std::string data = packedRows(p);
    const auto dataAt = std::uint32_t(s.size());
    s += data;
    if (s.size() % 2) s += '\0';
    const auto descriptionAt = std::uint32_t(s.size());
    if (!p.description.empty()) s += p.description + '\0';
    if (s.size() % 2) s += '\0';
    struct Tag {
      std::uint32_t id, type, count, value;  // type 3 SHORT, 4 LONG, 2 ASCII
    };
    std::vector<Tag> tags = {{256, 4, 1, std::uint32_t(p.w)},
                             {257, 4, 1, std::uint32_t(p.h)},
                             {258, 3, 1, std::uint32_t(p.bits)},
                             {259, 3, 1, 1},
                             {262, 3, 1, std::uint32_t(p.photometric)}};
    if (!p.description.empty()) tags.push_back({270, 2, std::uint32_t(p.description.size() + 1), descriptionAt});
    tags.push_back({273, 4, 1, dataAt});
    if (p.orientation) tags.push_back({274, 3, 1, std::uint32_t(p.orientation)});
    tags.push_back({277, 3, 1, 1});
    tags.push_back({278, 4, 1, std::uint32_t(p.h)});
    tags.push_back({279, 4, 1, std::uint32_t(data.size())});
    const auto ifdAt = std::uint32_t(s.size());
    for (int b = 0; b < 4; ++b) s[link + std::size_t(b)] = char(ifdAt >> (8 * b) & 255);
    put16(s, std::uint32_t(tags.size()));
    for (const Tag& t : tags) {
      put16(s, t.id);
      put16(s, t.type);
      put32(s, t.count);
      if (t.type == 3) {
        put16(s, t.value);
        put16(s, 0);
      } else {
        put32(s, t.value);
      }
    }
    link = s.size();
    put32(s, 0);
  }
  return s;
}

}  // namespace nyqvol::test
