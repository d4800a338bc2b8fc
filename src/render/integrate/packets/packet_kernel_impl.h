/// @file packet_kernel_impl.h
/// The packet kernel (packet_kernel.h) as a template over the xsimd architecture; included only
/// by the packet_kernel_*.cpp files, each compiled for its instruction set (src/CMakeLists.txt).
/// Everything here has internal linkage, so the copies of different instruction sets never meet
/// at link time. Each line mirrors FastUniformMarch's scalar interior loop (fast_march.h),
/// FastAdaptiveMarch::sampleRun and oneMinusExp, and FastVolume::valueAt / FastTables::stepEntry
/// and colourTau: the same float operations in the same order, with
/// std::clamp, std::min and std::max written as the selects they are, and no fused multiply-add
/// (these files build with -ffp-contract=off).
#pragma once

#include "render/integrate/packets/packet_kernel.h"

#include <xsimd/xsimd.hpp>

#include <cstddef>
#include <cstdint>
#include <cstring>
#include <type_traits>

namespace nyqvol::packet {
namespace {

template <class Arch>
using Floats = xsimd::batch<float, Arch>;
template <class Arch>
using Ints = xsimd::batch<std::int32_t, Arch>;

/// The 4-byte words at byte offsets index x Scale from base, per lane: one hardware gather on
/// AVX2 and AVX-512, word by word on SSE2.
template <int Scale, class Arch>
inline Ints<Arch> gatherWords(const void* base, const Ints<Arch>& index) {
#if XSIMD_WITH_AVX512F
  if constexpr (std::is_same_v<Arch, xsimd::avx512f>) return Ints<Arch>(_mm512_i32gather_epi32(index, base, Scale));
#endif
#if XSIMD_WITH_AVX2
  if constexpr (std::is_same_v<Arch, xsimd::avx2>)
    return Ints<Arch>(_mm256_i32gather_epi32(static_cast<const int*>(base), index, Scale));
#endif
  constexpr std::size_t n = Ints<Arch>::size;
  alignas(64) std::int32_t i[n], out[n];
  index.store_aligned(i);
  for (std::size_t l = 0; l < n; ++l)
    std::memcpy(&out[l], static_cast<const unsigned char*>(base) + std::ptrdiff_t(i[l]) * Scale, sizeof(std::int32_t));
  return Ints<Arch>::load_aligned(out);
}

/// The floats at base[index] per lane: one hardware gather on AVX2 and AVX-512 (xsimd 8.1's
/// batch::gather falls back to a lane-by-lane call there, measured at a fifth of the kernel's
/// time), lane by lane on SSE2.
template <class Arch>
inline Floats<Arch> gatherFloats(const float* base, const Ints<Arch>& index) {
#if XSIMD_WITH_AVX512F
  if constexpr (std::is_same_v<Arch, xsimd::avx512f>) return Floats<Arch>(_mm512_i32gather_ps(index, base, 4));
#endif
#if XSIMD_WITH_AVX2
  if constexpr (std::is_same_v<Arch, xsimd::avx2>) return Floats<Arch>(_mm256_i32gather_ps(base, index, 4));
#endif
  constexpr std::size_t n = Ints<Arch>::size;
  alignas(64) std::int32_t i[n];
  alignas(64) float out[n];
  index.store_aligned(i);
  for (std::size_t l = 0; l < n; ++l) out[l] = base[i[l]];
  return Floats<Arch>::load_aligned(out);
}

/// The table's entries at float offset e (a multiple of 4) and e + 4 per lane, as (r, g, b, a)
/// each. AVX-512 and AVX2: pairs of floats through 64-bit gathers (half the elements of 32-bit
/// gathers of each channel), split into channels by shuffles and permutes; SSE2: lane by lane.
template <class Arch>
inline void gatherEntries(const float* table, const Ints<Arch>& e, Floats<Arch> (&first)[4],
                          Floats<Arch> (&second)[4]) {
#if XSIMD_WITH_AVX512F
  if constexpr (std::is_same_v<Arch, xsimd::avx512f>) {
    const __m512i index = e;
    const __m256i lo = _mm512_castsi512_si256(index), hi = _mm512_extracti64x4_epi64(index, 1);
    const __m512i even = _mm512_setr_epi32(0, 2, 4, 6, 8, 10, 12, 14, 16, 18, 20, 22, 24, 26, 28, 30);
    const __m512i odd = _mm512_setr_epi32(1, 3, 5, 7, 9, 11, 13, 15, 17, 19, 21, 23, 25, 27, 29, 31);
    Floats<Arch>* out[4] = {&first[0], &first[2], &second[0], &second[2]};  // (r, g) and (b, a) of each
    for (int pair = 0; pair < 4; ++pair) {
      const float* base = table + 2 * pair;
      const __m512 a = _mm512_castpd_ps(_mm512_i32gather_pd(lo, base, 4));  // lanes 0-7: x0 y0 x1 y1 ...
      const __m512 b = _mm512_castpd_ps(_mm512_i32gather_pd(hi, base, 4));  // lanes 8-15
      out[pair][0] = Floats<Arch>(_mm512_permutex2var_ps(a, even, b));
      out[pair][1] = Floats<Arch>(_mm512_permutex2var_ps(a, odd, b));
    }
    return;
  }
#endif
#if XSIMD_WITH_AVX2
  if constexpr (std::is_same_v<Arch, xsimd::avx2>) {
    const __m256i index = e;
    const __m128i lo = _mm256_castsi256_si128(index), hi = _mm256_extracti128_si256(index, 1);
    Floats<Arch>* out[4] = {&first[0], &first[2], &second[0], &second[2]};
    for (int pair = 0; pair < 4; ++pair) {
      const double* base = reinterpret_cast<const double*>(table + 2 * pair);
      const __m256 a = _mm256_castpd_ps(_mm256_i32gather_pd(base, lo, 4));  // lanes 0-3: x0 y0 ... x3 y3
      const __m256 b = _mm256_castpd_ps(_mm256_i32gather_pd(base, hi, 4));  // lanes 4-7
      // shuffle: x0 x1 x4 x5 | x2 x3 x6 x7; the 64-bit permute puts the halves in lane order.
      const __m256 x = _mm256_shuffle_ps(a, b, _MM_SHUFFLE(2, 0, 2, 0));
      const __m256 y = _mm256_shuffle_ps(a, b, _MM_SHUFFLE(3, 1, 3, 1));
      out[pair][0] =
          Floats<Arch>(_mm256_castpd_ps(_mm256_permute4x64_pd(_mm256_castps_pd(x), _MM_SHUFFLE(3, 1, 2, 0))));
      out[pair][1] =
          Floats<Arch>(_mm256_castpd_ps(_mm256_permute4x64_pd(_mm256_castps_pd(y), _MM_SHUFFLE(3, 1, 2, 0))));
    }
    return;
  }
#endif
  for (int c = 0; c < 4; ++c) {
    first[c] = gatherFloats<Arch>(table + c, e);
    second[c] = gatherFloats<Arch>(table + 4 + c, e);
  }
}

/// The voxel of type T at byte `offset` of each lane's 4-byte word, as float (zero- or
/// sign-extended as T is; exact, since every 8- and 16-bit integer is a float).
template <class T, int offset, class Arch>
inline Floats<Arch> voxelInWord(const Ints<Arch>& w) {
  using I = Ints<Arch>;
  constexpr int bits = 8 * int(sizeof(T));
  if constexpr (std::is_signed_v<T>)
    return xsimd::to_float((w << (32 - 8 * offset - bits)) >> (32 - bits));  // arithmetic shift
  else
    return xsimd::to_float((w >> (8 * offset)) & I(std::int32_t((std::uint32_t(1) << bits) - 1)));
}

/// float(v[index]) and float(v[index + next]) per lane, next being 0 or 1 (Pair). Float voxels:
/// two gathers. 8- and 16-bit voxels (x86 has no byte or halfword gathers): one gather of the
/// 4-byte word at each voxel, which holds its +x neighbour too; the word of the last voxel reaches
/// up to 3 bytes past the buffer, into the slack allocateLarge() leaves there (core/memory.h).
template <class Arch, class T, bool Pair>
inline void fetchPair(const T* v, const Ints<Arch>& index, Floats<Arch>& first, Floats<Arch>& second) {
  if constexpr (std::is_same_v<T, float>) {
    first = gatherFloats<Arch>(v, index);
    second = Pair ? gatherFloats<Arch>(v + 1, index) : first;
  } else {
    const Ints<Arch> w = gatherWords<int(sizeof(T))>(v, index);
    first = voxelInWord<T, 0>(w);
    if constexpr (Pair)
      second = voxelInWord<T, int(sizeof(T))>(w);
    else
      second = first;
  }
}

/// Clamps x to [0, hi], splits it into a cell origin no larger than maxBase and the weight
/// within the cell: FastVolume::valueAt per axis.
template <class Arch>
inline void cellOf(Floats<Arch> x, float hi, float maxBase, Floats<Arch>& origin, Floats<Arch>& weight) {
  using F = Floats<Arch>;
  const F zero(0.0f), h(hi), m(maxBase);
  x = xsimd::select(x < zero, zero, x);  // std::clamp(x, 0, hi)
  x = xsimd::select(h < x, h, x);
  F i = xsimd::to_float(xsimd::to_int(x));  // int(x), exact in float below 2^24
  i = xsimd::select(m < i, m, i);           // std::min(int(x), maxBase)
  origin = i;
  weight = x - i;
}

/// Bit l set where lane l of m is.
template <class Arch>
inline unsigned laneBits(const xsimd::batch_bool<float, Arch>& m) {
#if XSIMD_WITH_AVX512F
  if constexpr (std::is_same_v<Arch, xsimd::avx512f>) return unsigned(__mmask16(m));
#endif
#if XSIMD_WITH_AVX2
  if constexpr (std::is_same_v<Arch, xsimd::avx2>) return unsigned(_mm256_movemask_ps(__m256(m)));
#endif
  static_assert(std::is_same_v<Arch, xsimd::sse2> || std::is_same_v<Arch, xsimd::avx2> ||
                std::is_same_v<Arch, xsimd::avx512f>);
  if constexpr (std::is_same_v<Arch, xsimd::sse2>) return unsigned(_mm_movemask_ps(__m128(m)));
  return 0;  // not reached: the branches above return
}

/// oneMinusExp() of fast_march.h per lane: the Taylor polynomial below kTaylorBelow, else
/// 1 - 2^-n exp(-r) (exp_constants), both computed and the lane's chosen.
template <class Arch>
inline Floats<Arch> oneMinusExp(const Floats<Arch>& x) {
  using namespace exp_constants;
  using F = Floats<Arch>;
  using I = Ints<Arch>;
  const F one(1.0f);
  const F taylor = x * (one - x * (F(0.5f) - x * (F(1.0f / 6.0f) - x * F(1.0f / 24.0f))));
  const F xc = xsimd::select(x < F(kExpMaxArg), x, F(kExpMaxArg));
  const I n = xsimd::to_int(xc * F(kLog2e) + F(0.5f));
  const F nf = xsimd::to_float(n);
  const F u = -((xc - nf * F(kLn2Hi)) - nf * F(kLn2Lo));
  const F p = one + u * (one + u * (F(kC2) + u * (F(kC3) + u * (F(kC4) + u * (F(kC5) + u * (F(kC6) + u * F(kC7)))))));
  const F scale = xsimd::bitwise_cast<F>((I(127) - n) << 23);
  return xsimd::select(x < F(kTaylorBelow), taylor, one - p * scale);
}

/// Where a lane's voxels are: the copy, its strides and +1 neighbour offsets, and (chunked) the
/// lane's element offset.
template <class Arch, class T>
struct Voxels {
  const T* vox;
  Ints<Arch> sy, sz, ny, nz, off;
};

/// FastVolume::valueAt per lane at box-relative (x, y, z): the cell and weights (cellOf), the
/// eight corners, then trilinear(): x first, then y, then z.
template <class Arch, class T, bool PairX, bool Chunked>
inline Floats<Arch> trilinearAt(const Scene& s, const Voxels<Arch, T>& v, const Floats<Arch>& x, const Floats<Arch>& y,
                                const Floats<Arch>& z) {
  using F = Floats<Arch>;
  using I = Ints<Arch>;
  F ix, iy, iz, wx, wy, wz;
  cellOf<Arch>(x, s.hi[0], s.maxBase[0], ix, wx);
  cellOf<Arch>(y, s.hi[1], s.maxBase[1], iy, wy);
  cellOf<Arch>(z, s.hi[2], s.maxBase[2], iz, wz);
  I base = xsimd::to_int(ix) + xsimd::to_int(iy) * v.sy + xsimd::to_int(iz) * v.sz;  // wraps mod 2^32
  if constexpr (Chunked) base = base + v.off;
  F f000, f100, f010, f110, f001, f101, f011, f111;
  fetchPair<Arch, T, PairX>(v.vox, base, f000, f100);
  fetchPair<Arch, T, PairX>(v.vox, base + v.ny, f010, f110);
  fetchPair<Arch, T, PairX>(v.vox, base + v.nz, f001, f101);
  fetchPair<Arch, T, PairX>(v.vox, base + v.nz + v.ny, f011, f111);
  const F c00 = f000 + wx * (f100 - f000);
  const F c01 = f010 + wx * (f110 - f010);
  const F c10 = f001 + wx * (f101 - f001);
  const F c11 = f011 + wx * (f111 - f011);
  const F c0 = c00 + wy * (c01 - c00);
  const F c1 = c10 + wy * (c11 - c10);
  return c0 + wz * (c1 - c0);
}

/// The int16 at grid[n] and at grid[n + 1] (pair) or again grid[n] per lane, as float: one
/// 4-byte gather; the last element's word reaches into the two elements of slack.
template <class Arch>
inline void storedPair(const std::int16_t* grid, const Ints<Arch>& n, bool pair, Floats<Arch>& first,
                       Floats<Arch>& second) {
  const Ints<Arch> w = gatherWords<2>(grid, n);
  first = voxelInWord<std::int16_t, 0>(w);
  second = pair ? voxelInWord<std::int16_t, 2>(w) : first;
}

/// storedGradient() of fast_shade.h per lane: per component, cellOf() per axis at p - e_c / 2 in
/// its grid's box, the four +x pairs, and trilinear()'s interpolation (x, then y, then z).
template <class Arch>
inline void storedGradientLanes(const Shading& sh, const Floats<Arch> (&p)[3], Floats<Arch> (&g)[3]) {
  using F = Floats<Arch>;
  using I = Ints<Arch>;
  for (int c = 0; c < 3; ++c) {
    if (sh.gFlat[c]) {
      g[c] = F(0.0f);
      continue;
    }
    F w[3];
    I base(sh.gOffset[c]);
    for (int a = 0; a < 3; ++a) {
      const int k = 3 * c + a;
      F i;
      cellOf<Arch>(a == c ? p[a] - F(0.5f) : p[a], sh.gHi[k], sh.gMaxBase[k], i, w[a]);
      base = base + xsimd::to_int(i) * I(sh.gStride[a]);
    }
    const std::int32_t* n = sh.gNext + 3 * c;
    const bool pair = n[0] == 1;
    const I ny(n[1]), nz(n[2]);
    F f000, f100, f010, f110, f001, f101, f011, f111;
    storedPair<Arch>(sh.gradient, base, pair, f000, f100);
    storedPair<Arch>(sh.gradient, base + ny, pair, f010, f110);
    storedPair<Arch>(sh.gradient, base + nz, pair, f001, f101);
    storedPair<Arch>(sh.gradient, base + nz + ny, pair, f011, f111);
    const F c00 = f000 + w[0] * (f100 - f000);
    const F c01 = f010 + w[0] * (f110 - f010);
    const F c10 = f001 + w[0] * (f101 - f001);
    const F c11 = f011 + w[0] * (f111 - f011);
    const F c0 = c00 + w[1] * (c01 - c00);
    const F c1 = c10 + w[1] * (c11 - c10);
    g[c] = c0 + w[2] * (c1 - c0);
  }
}

/// floatGradient() of fast_shade.h per lane: central differences clamped to the domain box.
template <class Arch, class T, bool PairX>
inline void centralGradientLanes(const Scene& s, const Voxels<Arch, T>& v, const Floats<Arch> (&p)[3],
                                 Floats<Arch> (&g)[3]) {
  using F = Floats<Arch>;
  const Shading& sh = *s.shading;
  const F zero(0.0f), half(0.5f);
  for (int a = 0; a < 3; ++a) {
    F lo[3] = {p[0], p[1], p[2]}, hi[3] = {p[0], p[1], p[2]};
    const F down = p[a] - half, up = p[a] + half, boxLo(sh.lo[a]), boxHi(sh.hi[a]);
    lo[a] = xsimd::select(down < boxLo, boxLo, down);  // std::max(p - 1/2, lo)
    hi[a] = xsimd::select(boxHi < up, boxHi, up);      // std::min(p + 1/2, hi)
    const F d = hi[a] - lo[a];
    const F fHi = trilinearAt<Arch, T, PairX, false>(s, v, hi[0], hi[1], hi[2]);
    const F fLo = trilinearAt<Arch, T, PairX, false>(s, v, lo[0], lo[1], lo[2]);
    g[a] = xsimd::select(d > zero, (fHi - fLo) / d, zero);
  }
}

/// gradientScale() of fast_shade.h per lane at box-relative p: the gradient (stored or central),
/// the fade weight, the normal, Blinn-Phong with the specular table; std::max, std::min and
/// std::clamp as their selects, the early returns of 1 as a final select.
template <class Arch, class T, bool PairX>
inline Floats<Arch> gradientScaleLanes(const Scene& s, const Voxels<Arch, T>& v, const Floats<Arch> (&p)[3]) {
  using F = Floats<Arch>;
  const Shading& sh = *s.shading;
  const F zero(0.0f), one(1.0f);
  F g[3];
  if (sh.gradient)
    storedGradientLanes<Arch>(sh, p, g);
  else
    centralGradientLanes<Arch, T, PairX>(s, v, p, g);
  const F gl = xsimd::sqrt(g[0] * g[0] + g[1] * g[1] + g[2] * g[2]);
  F w;
  if (sh.threshold > 0.0f) {
    F x = gl / F(sh.threshold) - one;
    x = xsimd::select(x < zero, zero, xsimd::select(one < x, one, x));  // std::clamp(x, 0, 1)
    w = x * x * (F(3.0f) - F(2.0f) * x);
  } else {
    w = xsimd::select(gl > zero, one, zero);
  }
  const F nx = F(sh.m[0]) * g[0] + F(sh.m[3]) * g[1] + F(sh.m[6]) * g[2];
  const F ny = F(sh.m[1]) * g[0] + F(sh.m[4]) * g[1] + F(sh.m[7]) * g[2];
  const F nz = F(sh.m[2]) * g[0] + F(sh.m[5]) * g[1] + F(sh.m[8]) * g[2];
  const F len = xsimd::sqrt(nx * nx + ny * ny + nz * nz);
  const F nl = xsimd::abs(nx * F(sh.l[0]) + ny * F(sh.l[1]) + nz * F(sh.l[2])) / len;
  const F nh = xsimd::abs(nx * F(sh.h[0]) + ny * F(sh.h[1]) + nz * F(sh.h[2])) / len;
  const F intervals(sh.specularIntervals);
  const F u = xsimd::select(one < nh, one, nh) * intervals;  // std::min(nh, 1) intervals
  F i = xsimd::to_float(xsimd::to_int(u));
  // Lanes whose result the final select drops may hold NaN (g = 0: len = 0, nh = 0/0), which
  // converts to -2^31: read entry 0 there. Where the scalar loop reads the table, 0 <= u.
  i = xsimd::select(i < zero, zero, i);
  i = xsimd::select((intervals - one) < i, intervals - one, i);  // std::min(int(u), intervals - 1)
  const F f = u - i;
  const Ints<Arch> e = xsimd::to_int(i);
  const F e0 = gatherFloats<Arch>(sh.specularTable, e), e1 = gatherFloats<Arch>(sh.specularTable + 1, e);
  const F spec = e0 + f * (e1 - e0);
  const F factor = F(sh.ambient) + F(sh.diffuse) * nl + F(sh.specular) * spec;
  const F scale = one - w + w * factor;
  return xsimd::select((w == zero) | !(len > zero), one, scale);
}

/// shadeScale() of fast_shade.h per lane: within cutDepth of a cut, the face's factor blended
/// into the gradient's.
template <class Arch, class T, bool PairX>
inline Floats<Arch> shadeScaleLanes(const Scene& s, const Voxels<Arch, T>& v, const Floats<Arch> (&p)[3],
                                    const Floats<Arch>& depth, const Floats<Arch>& cutDepth,
                                    const Floats<Arch>& cutFace) {
  using F = Floats<Arch>;
  const F zero(0.0f), one(1.0f);
  const F grad = gradientScaleLanes<Arch, T, PairX>(s, v, p);
  const F u = xsimd::select(depth < zero, zero, depth) / F(kCutDepthF);  // std::max(depth, 0) / kCutDepthF
  const F blended = xsimd::select(u == zero, cutFace, (one - u) * cutFace + u * grad);
  return xsimd::select(depth < cutDepth, blended, grad);
}

/// PairX: the +x neighbour is the next voxel (nextX = 1); else the box is one voxel wide in x.
/// Chunked: strides, neighbour offsets and an offset per lane (Scene::chunked); the cell origin
/// and weights are the same domain-frame floats either way, only the index differs.
/// Adaptive (Scene::adaptive): a step per lane, the table's entry is (c, tau) and the sample's
/// alpha 1 - exp(-tau step): FastAdaptiveMarch::sampleRun per lane.
/// Shade (Scene::shading, dense copy only): each sample with alpha > 0 has its colour scaled by
/// shadeScaleLanes at its point; where no lane has alpha, nothing is evaluated.
template <class Arch, class T, bool PairX, bool Chunked, bool Adaptive, bool Shade>
std::uint64_t runLanes(const Scene& s, Lanes& lanes) {
  using F = Floats<Arch>;
  using I = Ints<Arch>;
  const T* vox = static_cast<const T*>(s.voxels);
  // Adaptive: the queue heads in qHead and, lane by lane, in lanes.qHead; the current entries in
  // registers.
  static_assert(!(Shade && Chunked));
  F ox, oy, oz, kEnd, step, qHead, qCount, laneF(0.0f), qDepth(0.0f);
  if constexpr (Adaptive) {
    alignas(64) std::int32_t iota[kMaxLanes];
    for (int l = 0; l < kMaxLanes; ++l) iota[l] = l;
    const I laneIndex = I::load_aligned(iota);
    laneF = xsimd::to_float(laneIndex);
    qHead = F::load_aligned(lanes.qHead);
    qCount = F::load_aligned(lanes.qCount);
    const I q = xsimd::to_int(qHead) * I(kMaxLanes) + laneIndex;
    ox = gatherFloats<Arch>(lanes.qox, q);
    oy = gatherFloats<Arch>(lanes.qoy, q);
    oz = gatherFloats<Arch>(lanes.qoz, q);
    step = gatherFloats<Arch>(lanes.qstep, q);
    kEnd = gatherFloats<Arch>(lanes.qn, q);
    if constexpr (Shade) qDepth = gatherFloats<Arch>(lanes.qDepth, q);
  } else {
    ox = F::load_aligned(lanes.ox);
    oy = F::load_aligned(lanes.oy);
    oz = F::load_aligned(lanes.oz);
    kEnd = F::load_aligned(lanes.kEnd);
    step = F(s.step);
  }
  const F dx = F::load_aligned(lanes.dx), dy = F::load_aligned(lanes.dy), dz = F::load_aligned(lanes.dz);
  const F c = F::load_aligned(lanes.c);
  const F exitBelow = F::load_aligned(lanes.exitBelow);
  F k = F::load_aligned(lanes.k);
  F r = F::load_aligned(lanes.r), g = F::load_aligned(lanes.g), b = F::load_aligned(lanes.b);
  F a = F::load_aligned(lanes.a), t = F::load_aligned(lanes.t), nonzero = F::load_aligned(lanes.nonzero);
  const F one(1.0f), zero(0.0f);
  const I sy = Chunked ? I::load_aligned(lanes.sy) : I(s.strideY),
          sz = Chunked ? I::load_aligned(lanes.sz) : I(s.strideZ);
  const I ny = Chunked ? I::load_aligned(lanes.ny) : I(s.nextY), nz = Chunked ? I::load_aligned(lanes.nz) : I(s.nextZ);
  const I off = Chunked ? I::load_aligned(lanes.off) : I(0);
  const Voxels<Arch, T> voxels{vox, sy, sz, ny, nz, off};
  const F cutDepth = Shade ? F::load_aligned(lanes.cutDepth) : zero;
  const F cutFace = Shade ? F::load_aligned(lanes.cutFace) : zero;
  const F tLo(s.tableLo), tScale(s.tableScale), tLast(s.tableLast), tMax(s.tableMaxIndex);
  const float* table = s.table;
  std::uint64_t iterations = 0;
  for (;;) {
    ++iterations;
    const F sp = (k + c) * step;
    const F p[3] = {ox + dx * sp, oy + dy * sp, oz + dz * sp};
    const F v = trilinearAt<Arch, T, PairX, Chunked>(s, voxels, p[0], p[1], p[2]);
    // FastTables::stepEntry(): position() then lerp() between the two nearest entries.
    F u = (v - tLo) * tScale;
    u = xsimd::select(zero < u, u, zero);    // std::max(0, u)
    u = xsimd::select(tLast < u, tLast, u);  // std::min(u, last)
    F iu = xsimd::to_float(xsimd::to_int(u));
    iu = xsimd::select(tMax < iu, tMax, iu);  // std::min(int(u), entries - 2)
    const F f = u - iu;
    const I e0 = xsimd::to_int(iu) * I(4);
    F ea0[4], ea1[4];
    gatherEntries<Arch>(table, e0, ea0, ea1);
    F er = ea0[0] + f * (ea1[0] - ea0[0]), eg = ea0[1] + f * (ea1[1] - ea0[1]);
    F eb = ea0[2] + f * (ea1[2] - ea0[2]), ea = ea0[3] + f * (ea1[3] - ea0[3]);
    if constexpr (Adaptive) {
      // segmentEntry(): alpha from tau, the colour times alpha.
      ea = oneMinusExp<Arch>(ea * step);
      er = er * ea;
      eg = eg * ea;
      eb = eb * ea;
    }
    if constexpr (Shade) {
      // shadeEntry(): lanes without alpha keep their colour.
      const auto lit = ea > zero;
      if (xsimd::any(lit)) {
        const F depth = Adaptive ? qDepth + sp : sp;
        const F scale =
            xsimd::select(lit, shadeScaleLanes<Arch, T, PairX>(s, voxels, p, depth, cutDepth, cutFace), one);
        er = er * scale;
        eg = eg * scale;
        eb = eb * scale;
      }
    }
    nonzero = nonzero + xsimd::select(ea > zero, one, zero);
    r = r + t * er;
    g = g + t * eg;
    b = b + t * eb;
    a = a + t * ea;
    t = t * (one - ea);
    k = k + one;
    if constexpr (Adaptive) {
      const auto opaque = t < exitBelow;
      if (xsimd::any((k >= kEnd) | opaque)) {
        // Lanes whose run ended take their next queued run; a lane is due once it has none.
        // Usually one lane at a time: its entry goes in by broadcasts, not gathers.
        const auto advance = (k >= kEnd) & !opaque & ((qHead + one) < qCount);
        for (unsigned bits = laneBits<Arch>(advance); bits != 0; bits &= bits - 1) {
          const int l = __builtin_ctz(bits);
          const auto here = laneF == F(float(l));
          const int q = int(lanes.qHead[l]) + 1;
          lanes.qHead[l] = float(q);
          const int e = q * kMaxLanes + l;
          ox = xsimd::select(here, F(lanes.qox[e]), ox);
          oy = xsimd::select(here, F(lanes.qoy[e]), oy);
          oz = xsimd::select(here, F(lanes.qoz[e]), oz);
          step = xsimd::select(here, F(lanes.qstep[e]), step);
          kEnd = xsimd::select(here, F(lanes.qn[e]), kEnd);
          if constexpr (Shade) qDepth = xsimd::select(here, F(lanes.qDepth[e]), qDepth);
          k = xsimd::select(here, zero, k);
          qHead = xsimd::select(here, qHead + one, qHead);
        }
        if (xsimd::any((k >= kEnd) | opaque)) break;
      }
    } else if (xsimd::any((k >= kEnd) | (t < exitBelow))) {
      break;
    }
  }
  if constexpr (Adaptive) kEnd.store_aligned(lanes.kEnd);  // k >= kEnd: no run queued after it
  k.store_aligned(lanes.k);
  r.store_aligned(lanes.r);
  g.store_aligned(lanes.g);
  b.store_aligned(lanes.b);
  a.store_aligned(lanes.a);
  t.store_aligned(lanes.t);
  nonzero.store_aligned(lanes.nonzero);
  return iterations;
}

template <class Arch, class T, bool Chunked, bool Adaptive, bool Shade>
std::uint64_t runPairedX(const Scene& s, Lanes& lanes) {
  return s.nextX == 1 ? runLanes<Arch, T, true, Chunked, Adaptive, Shade>(s, lanes)
                      : runLanes<Arch, T, false, Chunked, Adaptive, Shade>(s, lanes);
}

template <class Arch, class T>
std::uint64_t runPaired(const Scene& s, Lanes& lanes) {
  if (s.adaptive)  // over the dense copy only
    return s.shading ? runPairedX<Arch, T, false, true, true>(s, lanes)
                     : runPairedX<Arch, T, false, true, false>(s, lanes);
  if (s.chunked) return runPairedX<Arch, T, true, false, false>(s, lanes);  // unshaded only
  return s.shading ? runPairedX<Arch, T, false, false, true>(s, lanes)
                   : runPairedX<Arch, T, false, false, false>(s, lanes);
}

template <class Arch>
std::uint64_t run(const Scene& s, Lanes& lanes) {
  switch (s.voxel) {
    case Voxel::UInt8: return runPaired<Arch, std::uint8_t>(s, lanes);
    case Voxel::Int8: return runPaired<Arch, std::int8_t>(s, lanes);
    case Voxel::UInt16: return runPaired<Arch, std::uint16_t>(s, lanes);
    case Voxel::Int16: return runPaired<Arch, std::int16_t>(s, lanes);
    case Voxel::Float32: break;
  }
  return runPaired<Arch, float>(s, lanes);
}

template <class Arch>
Kernel kernelFor(const char* name) {
  static_assert(Floats<Arch>::size <= std::size_t(kMaxLanes));
  return Kernel{&run<Arch>, int(Floats<Arch>::size), name};
}

}  // namespace
}  // namespace nyqvol::packet
