/// @file packet_kernel_impl.h
/// The packet kernel (packet_kernel.h) as a template over the xsimd architecture; included only
/// by the packet_kernel_*.cpp files, each compiled for its instruction set (src/CMakeLists.txt).
/// Everything here has internal linkage, so the copies of different instruction sets never meet
/// at link time. Each line mirrors FastUniformMarch's scalar interior loop (fast_march.h) and
/// FastVolume::valueAt / FastTables::stepEntry: the same float operations in the same order, with
/// std::clamp, std::min and std::max written as the selects they are, and no fused multiply-add
/// (these files build with -ffp-contract=off).
#pragma once

#include "render/packet_kernel.h"

#include <xsimd/xsimd.hpp>

#include <cstdint>
#include <type_traits>

namespace nyqvol::packet {
namespace {

template <class Arch>
using Floats = xsimd::batch<float, Arch>;
template <class Arch>
using Ints = xsimd::batch<std::int32_t, Arch>;

/// float(v[index]) per lane: a hardware gather for float voxels, lane by lane for the narrower
/// types (no byte or halfword gathers on x86).
template <class Arch, class T>
inline Floats<Arch> fetch(const T* v, const Ints<Arch>& index) {
  if constexpr (std::is_same_v<T, float>) {
    return Floats<Arch>::gather(v, index);
  } else {
    constexpr std::size_t n = Floats<Arch>::size;
    alignas(64) std::int32_t i[n];
    alignas(64) float out[n];
    index.store_aligned(i);
    for (std::size_t l = 0; l < n; ++l) out[l] = float(v[i[l]]);
    return Floats<Arch>::load_aligned(out);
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

template <class Arch, class T>
std::uint64_t runLanes(const Scene& s, Lanes& lanes) {
  using F = Floats<Arch>;
  using I = Ints<Arch>;
  const T* vox = static_cast<const T*>(s.voxels);
  const F ox = F::load_aligned(lanes.ox), oy = F::load_aligned(lanes.oy), oz = F::load_aligned(lanes.oz);
  const F dx = F::load_aligned(lanes.dx), dy = F::load_aligned(lanes.dy), dz = F::load_aligned(lanes.dz);
  const F c = F::load_aligned(lanes.c), kEnd = F::load_aligned(lanes.kEnd);
  const F exitBelow = F::load_aligned(lanes.exitBelow);
  F k = F::load_aligned(lanes.k);
  F r = F::load_aligned(lanes.r), g = F::load_aligned(lanes.g), b = F::load_aligned(lanes.b);
  F a = F::load_aligned(lanes.a), t = F::load_aligned(lanes.t), nonzero = F::load_aligned(lanes.nonzero);
  const F step(s.step), one(1.0f), zero(0.0f);
  const I sy(s.strideY), sz(s.strideZ), nx(s.nextX), ny(s.nextY), nz(s.nextZ);
  const F tLo(s.tableLo), tScale(s.tableScale), tLast(s.tableLast), tMax(s.tableMaxIndex);
  const float* table = s.table;
  std::uint64_t iterations = 0;
  for (;;) {
    ++iterations;
    const F sp = (k + c) * step;
    F ix, iy, iz, wx, wy, wz;
    cellOf<Arch>(ox + dx * sp, s.hi[0], s.maxBase[0], ix, wx);
    cellOf<Arch>(oy + dy * sp, s.hi[1], s.maxBase[1], iy, wy);
    cellOf<Arch>(oz + dz * sp, s.hi[2], s.maxBase[2], iz, wz);
    const I base = xsimd::to_int(ix) + xsimd::to_int(iy) * sy + xsimd::to_int(iz) * sz;
    // trilinear(): x first, then y, then z.
    const F f000 = fetch<Arch>(vox, base), f100 = fetch<Arch>(vox, base + nx);
    const F f010 = fetch<Arch>(vox, base + ny), f110 = fetch<Arch>(vox, base + ny + nx);
    const F f001 = fetch<Arch>(vox, base + nz), f101 = fetch<Arch>(vox, base + nz + nx);
    const F f011 = fetch<Arch>(vox, base + nz + ny), f111 = fetch<Arch>(vox, base + nz + ny + nx);
    const F c00 = f000 + wx * (f100 - f000);
    const F c01 = f010 + wx * (f110 - f010);
    const F c10 = f001 + wx * (f101 - f001);
    const F c11 = f011 + wx * (f111 - f011);
    const F c0 = c00 + wy * (c01 - c00);
    const F c1 = c10 + wy * (c11 - c10);
    const F v = c0 + wz * (c1 - c0);
    // FastTables::stepEntry(): position() then lerp() between the two nearest entries.
    F u = (v - tLo) * tScale;
    u = xsimd::select(zero < u, u, zero);   // std::max(0, u)
    u = xsimd::select(tLast < u, tLast, u);  // std::min(u, last)
    F iu = xsimd::to_float(xsimd::to_int(u));
    iu = xsimd::select(tMax < iu, tMax, iu);  // std::min(int(u), entries - 2)
    const F f = u - iu;
    const I e0 = xsimd::to_int(iu) * I(4);
    const F ar = F::gather(table, e0), ag = F::gather(table + 1, e0);
    const F ab = F::gather(table + 2, e0), aa = F::gather(table + 3, e0);
    const F br = F::gather(table + 4, e0), bg = F::gather(table + 5, e0);
    const F bb = F::gather(table + 6, e0), ba = F::gather(table + 7, e0);
    const F er = ar + f * (br - ar), eg = ag + f * (bg - ag), eb = ab + f * (bb - ab), ea = aa + f * (ba - aa);
    nonzero = nonzero + xsimd::select(ea > zero, one, zero);
    r = r + t * er;
    g = g + t * eg;
    b = b + t * eb;
    a = a + t * ea;
    t = t * (one - ea);
    k = k + one;
    if (xsimd::any((k >= kEnd) | (t < exitBelow))) break;
  }
  k.store_aligned(lanes.k);
  r.store_aligned(lanes.r);
  g.store_aligned(lanes.g);
  b.store_aligned(lanes.b);
  a.store_aligned(lanes.a);
  t.store_aligned(lanes.t);
  nonzero.store_aligned(lanes.nonzero);
  return iterations;
}

template <class Arch>
std::uint64_t run(const Scene& s, Lanes& lanes) {
  switch (s.voxel) {
    case Voxel::UInt8: return runLanes<Arch, std::uint8_t>(s, lanes);
    case Voxel::Int8: return runLanes<Arch, std::int8_t>(s, lanes);
    case Voxel::UInt16: return runLanes<Arch, std::uint16_t>(s, lanes);
    case Voxel::Int16: return runLanes<Arch, std::int16_t>(s, lanes);
    case Voxel::Float32: break;
  }
  return runLanes<Arch, float>(s, lanes);
}

template <class Arch>
Kernel kernelFor(const char* name) {
  static_assert(Floats<Arch>::size <= std::size_t(kMaxLanes));
  return Kernel{&run<Arch>, int(Floats<Arch>::size), name};
}

}  // namespace
}  // namespace nyqvol::packet
