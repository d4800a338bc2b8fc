/// @file packet_kernel.h
/// The boundary between the packet march (fast_packets.cpp, baseline instruction set) and its
/// SIMD kernels (packet_kernel_*.cpp, one per instruction set, through xsimd); internal to the
/// render part. Plain data only, so that a kernel's translation unit, compiled for AVX2 or
/// AVX-512, includes nothing but xsimd and this header: no inline function of the rest of the
/// library is ever emitted there with instructions a baseline CPU lacks.
///
/// A kernel advances up to `lanes` rays of the uniform fast march in lockstep over their interior
/// lattice segments, with exactly the float operations of FastUniformMarch's scalar interior loop
/// (fast_march.h) per lane, so that a packet render is the scalar render bit for bit. It returns
/// as soon as any lane reaches the end of its range or falls below its early-exit threshold; the
/// caller then does that lane's scalar work (end segments, the cell walk, the next ray). For the
/// adaptive march (Scene::adaptive) it does FastAdaptiveMarch::sampleRun's operations over each
/// lane's queue of runs, and returns once a lane's queue is used up or its ray is opaque.
#pragma once

#include <cstdint>
#include <string>

namespace nyqvol::packet {

/// The widest packet: 16 float lanes of AVX-512.
inline constexpr int kMaxLanes = 16;
/// Runs each lane of the adaptive kernel holds queued (Lanes::q...).
inline constexpr int kQueue = 32;

/// The dense copy's voxel type (VoxelStorage's order).
enum class Voxel : std::uint8_t { Float32, UInt8, Int8, UInt16, Int16 };

/// Gradient shading of the uniform and adaptive marches over the dense copy (FastShade,
/// render/shading/fast_shade.h, evaluates the same float operations for the scalar loops): the
/// gradient by central differences half a voxel either side, clamped to the domain box [lo, hi]
/// (box-relative) as ShadeSetup::gradientAt is, the normal n = m g, Blinn-Phong with |n.h|^shininess
/// read from `specularTable` by linear interpolation, faded by normalWeight.
struct Shading {
  float m[9] = {1.0f, 0.0f, 0.0f, 0.0f, 1.0f, 0.0f, 0.0f, 0.0f, 1.0f};  ///< column-major normal matrix
  float l[3] = {0.0f, 0.0f, 1.0f}, h[3] = {0.0f, 0.0f, 1.0f};           ///< unit light and halfway vectors
  float ambient = 0.0f, diffuse = 0.0f, specular = 0.0f;
  float threshold = 0.0f;  ///< fade threshold (data units per voxel); not > 0: full shading where |g| > 0
  float lo[3] = {0.0f, 0.0f, 0.0f}, hi[3] = {0.0f, 0.0f, 0.0f};  ///< the domain box, box-relative
  const float* specularTable = nullptr;  ///< x^shininess at x = i / specularIntervals, i = 0 .. intervals
  float specularIntervals = 0.0f;
  /// The precomputed gradient (ShadingGradient, render/derived/shading_gradient.h), or null:
  /// central differences as above. Component c is the trilinear interpolation, at p - e_c / 2, of
  /// the int16 grid at gradient + gOffset[c] (the dense copy's strides gStride), its position
  /// along axis a clamped to [0, gHi[3 c + a]], cell origins to gMaxBase[3 c + a], +1 neighbours
  /// at gNext[3 c + a] (0 or the stride; 1 along x: both from one 4-byte word); 0 where gFlat[c]
  /// (one voxel along c). threshold is then in the stored units (times the gradient's scale).
  const std::int16_t* gradient = nullptr;
  std::int32_t gOffset[3] = {0, 0, 0}, gStride[3] = {0, 0, 0}, gNext[9] = {};
  float gHi[9] = {}, gMaxBase[9] = {};
  bool gFlat[3] = {false, false, false};
};
/// How far behind a cut the plane's normal shades (ShadeSetup::kCutDepth), in float.
inline constexpr float kCutDepthF = 1.0f;

/// What every lane reads: the dense copy and the step table. Positions are box-relative voxel
/// coordinates; the table holds (r alpha, g alpha, b alpha, alpha) per entry.
struct Scene {
  const void* voxels = nullptr;
  Voxel voxel = Voxel::Float32;
  std::int32_t strideY = 0, strideZ = 0;         ///< elements between rows and slices
  std::int32_t nextX = 0, nextY = 0, nextZ = 0;  ///< offset of the +1 neighbour (0 on a one-voxel axis)
  float hi[3] = {0.0f, 0.0f, 0.0f};              ///< positions clamp to [0, hi]
  float maxBase[3] = {0.0f, 0.0f, 0.0f};         ///< largest cell origin per axis
  const float* table = nullptr;                  ///< 4 floats per entry
  float tableLo = 0.0f, tableScale = 0.0f;       ///< entry position (v - lo) scale ...
  float tableLast = 0.0f, tableMaxIndex = 0.0f;  ///< ... clamped to [0, last]; lower entry <= maxIndex
  float step = 0.0f;                             ///< segment length (voxels; uniform)
  /// The adaptive march's runs (FastAdaptiveMarch): `table` holds (r, g, b, tau) per entry, each
  /// lane runs through its queue of runs (Lanes::q...), each with its own start and step, and
  /// alpha = 1 - exp(-tau step) per sample (oneMinusExp).
  bool adaptive = false;
  /// The chunked copy: each lane reads the chunk of its current range through its own strides,
  /// neighbour offsets and offset (Lanes::sy ... off) from `voxels`, the pool; strideY ... nextZ
  /// above are then unused.
  bool chunked = false;
  /// Gradient shading (dense copy only), or null: unshaded. Each lane's ray may start at a cut
  /// (Lanes::cutDepth, cutFace).
  const Shading* shading = nullptr;
};

/// The lanes' state, structure of arrays. Lane l samples segment k at origin + dir (k + c) step;
/// it is due (the kernel stops) once k >= kEnd or t < exitBelow. Idle lanes hold kEnd = +inf and
/// exitBelow = -1, so they never stop a kernel; whatever they compute is ignored.
struct Lanes {
  alignas(64) float ox[kMaxLanes], oy[kMaxLanes], oz[kMaxLanes];
  alignas(64) float dx[kMaxLanes], dy[kMaxLanes], dz[kMaxLanes];
  alignas(64) float c[kMaxLanes];
  alignas(64) float k[kMaxLanes], kEnd[kMaxLanes];
  alignas(64) float r[kMaxLanes], g[kMaxLanes], b[kMaxLanes], a[kMaxLanes], t[kMaxLanes];
  alignas(64) float exitBelow[kMaxLanes];
  alignas(64) float nonzero[kMaxLanes];  ///< segments with alpha > 0 since the caller last reset it
  /// Scene::chunked: per lane, the strides and neighbour offsets of its chunk, and the element
  /// offset o such that voxel (i, j, k) of the domain is at o + i + j sy + k sz (mod 2^32).
  alignas(64) std::int32_t sy[kMaxLanes], sz[kMaxLanes], ny[kMaxLanes], nz[kMaxLanes], off[kMaxLanes];
  /// Scene::adaptive: each lane's queue of runs, entry q of lane l at [q kMaxLanes + l]: its
  /// start (box-relative, so ox ... oz above are unused), step and segment count (the kernel
  /// leaves the current entry's count in kEnd above). The lane samples entries qHead .. qCount - 1 in turn, k counting
  /// from 0 in each; it is due once its last entry ends or t < exitBelow.
  alignas(64) float qox[kQueue * kMaxLanes], qoy[kQueue * kMaxLanes], qoz[kQueue * kMaxLanes];
  alignas(64) float qstep[kQueue * kMaxLanes], qn[kQueue * kMaxLanes];
  alignas(64) float qHead[kMaxLanes], qCount[kMaxLanes];
  /// Scene::shading: a sample `depth` voxels behind the ray's entry with depth < cutDepth (kCutDepthF
  /// where a clip plane cut the ray, else -infinity) blends the cut face's shading factor cutFace
  /// into its gradient's (ShadeSetup::scaleAt). Depth is (k + c) step, plus qDepth (the run's start
  /// behind the entry) for the adaptive march.
  alignas(64) float cutDepth[kMaxLanes], cutFace[kMaxLanes];
  alignas(64) float qDepth[kQueue * kMaxLanes];
};

/// The float exp(-x) of the adaptive march (FastAdaptiveMarch's oneMinusExp, scalar, and the
/// kernels, lane by lane, with the same operations in the same order): x clamped to kExpMaxArg
/// (exp(-87) is 1.6e-38, still a normal float), n = int(x log2 e + 1/2), r = (x - n ln2hi) -
/// n ln2lo (Cody and Waite's two-part ln 2; n ln2hi is exact), exp(-x) = 2^-n exp(-r) with
/// exp(-r) by its Taylor polynomial to degree 7 in Horner form (|r| <= 0.35: truncation under
/// 6e-9 relative) and 2^-n built from its exponent bits.
namespace exp_constants {
inline constexpr float kExpMaxArg = 87.0f;
inline constexpr float kLog2e = 1.44269504088896341f;
inline constexpr float kLn2Hi = 0.693359375f;
inline constexpr float kLn2Lo = -2.12194440e-4f;
inline constexpr float kC2 = 1.0f / 2.0f, kC3 = 1.0f / 6.0f, kC4 = 1.0f / 24.0f, kC5 = 1.0f / 120.0f,
                       kC6 = 1.0f / 720.0f, kC7 = 1.0f / 5040.0f;
/// Below this, 1 - exp(-x) is its Taylor polynomial x (1 - x (1/2 - x (1/6 - x/24))) instead.
inline constexpr float kTaylorBelow = 0.0625f;
}  // namespace exp_constants

/// Runs lanes until one is due; returns the number of lockstep iterations.
using KernelFn = std::uint64_t (*)(const Scene&, Lanes&);

struct Kernel {
  KernelFn run = nullptr;
  int lanes = 0;
  const char* name = "";  ///< "sse2", "avx2", "avx512"
};

/// The kernels built into this library (an instruction set's is null where the compiler or the
/// target cannot build it).
Kernel kernelSse2();
Kernel kernelAvx2();
Kernel kernelAvx512();

}  // namespace nyqvol::packet

namespace nyqvol {

/// The packet kernel `simd` (EngineOptions::simd) names on this CPU and build: the widest one for
/// "auto", nullptr for "off" (and for "auto" where none is built). Throws std::invalid_argument
/// naming the choice where it is unknown or this CPU or build cannot run it (fast_packets.cpp).
const packet::Kernel* packetKernel(const std::string& simd);

}  // namespace nyqvol
