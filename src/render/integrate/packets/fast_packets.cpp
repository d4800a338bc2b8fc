// The packet marches: FastUniformMarch and FastAdaptiveMarch over packets of rays (declared in
// fast_march.h). Each lane of a packet carries one ray; the kernel (packet_kernel.h) advances the
// lanes' interior segments (uniform) or queued runs (adaptive) in lockstep, and this
// baseline-instruction-set code does each lane's scalar work between kernel calls: the first and
// last (shortened) uniform segments, the cell walk (UniformCursor, AdaptiveCursor), and loading
// the next ray into a lane whose ray is done, so lanes stay busy to the end of the batch instead
// of idling while one long ray finishes.
#include "render/integrate/fast/fast_march.h"

#include <nyqvol/render/ray_caster.h>

#include <array>
#include <cstring>
#include <limits>
#include <stdexcept>

namespace nyqvol {

namespace {

template <class T>
constexpr packet::Voxel voxelOf() {
  if constexpr (std::is_same_v<T, std::uint8_t>) return packet::Voxel::UInt8;
  if constexpr (std::is_same_v<T, std::int8_t>) return packet::Voxel::Int8;
  if constexpr (std::is_same_v<T, std::uint16_t>) return packet::Voxel::UInt16;
  if constexpr (std::is_same_v<T, std::int16_t>) return packet::Voxel::Int16;
  return packet::Voxel::Float32;
}

/// What this CPU runs, checked once (GCC's and Clang's CPU model, which also asks the OS whether
/// it saves the wider registers).
bool cpuHas(const char* name) {
#if defined(__x86_64__) || defined(__i386__)
  static const bool avx2 = __builtin_cpu_supports("avx2");
  static const bool avx512 = __builtin_cpu_supports("avx512f");
  const std::string n(name);
  if (n == "sse2") return true;
  if (n == "avx2") return avx2;
  if (n == "avx512") return avx512;
#else
  (void)name;
#endif
  return false;
}

/// The kernels of this build, widest first (a null `run` where the build has none).
const std::array<packet::Kernel, 3>& builtKernels() {
  static const std::array<packet::Kernel, 3> built{packet::kernelAvx512(), packet::kernelAvx2(), packet::kernelSse2()};
  return built;
}

bool usable(const packet::Kernel& kernel) { return kernel.run && cpuHas(kernel.name); }

}  // namespace

const packet::Kernel* packetKernel(const std::string& simd) {
  if (simd == "off") return nullptr;
  for (const packet::Kernel& kernel : builtKernels()) {
    if (simd == "auto" && usable(kernel)) return &kernel;
    if (simd != kernel.name) continue;
    if (!kernel.run) throw std::invalid_argument("simd '" + simd + "': this build of nyqvol has no such kernel");
    if (!cpuHas(kernel.name)) throw std::invalid_argument("simd '" + simd + "': this CPU does not run it");
    return &kernel;
  }
  if (simd == "auto") return nullptr;
  throw std::invalid_argument("simd '" + simd + "': must be auto, off, sse2, avx2 or avx512");
}

std::vector<std::string> simdKernels() {
  std::vector<std::string> names;
  for (const packet::Kernel& kernel : builtKernels())
    if (usable(kernel)) names.emplace_back(kernel.name);
  return names;
}

std::uint64_t FastUniformMarch::runPackets(const packet::Kernel& kernel, const IndexRay* rays, std::size_t n,
                                           float earlyExit, const EmptySpaceSkipper* skip, RayResult* out) const {
  const auto march = [&](const auto& volume) { return packetsWith(volume, kernel, rays, n, earlyExit, skip, out); };
  return grid ? withFastVolume(*grid, march) : withChunkedVolume(*chunks, march);
}

namespace {

template <class Volume>
struct IsChunked : std::false_type {};
template <class T>
struct IsChunked<ChunkedVolume<T>> : std::true_type {};

/// The dense copy's voxels, strides and neighbour offsets into a scene.
template <class T>
void setDense(packet::Scene& scene, const FastVolume<T>& volume) {
  scene.voxels = volume.values();
  scene.voxel = voxelOf<T>();
  scene.strideY = std::int32_t(volume.strides()[1]);
  scene.strideZ = std::int32_t(volume.strides()[2]);
  scene.nextX = std::int32_t(volume.next()[0]);
  scene.nextY = std::int32_t(volume.next()[1]);
  scene.nextZ = std::int32_t(volume.next()[2]);
}

/// The volume's clamp bounds and a table's lookup constants into a scene.
template <class Volume>
void setBoundsAndTable(packet::Scene& scene, const Volume& volume, const FastTables& tables, const float* table) {
  for (int a = 0; a < 3; ++a) {
    scene.hi[a] = volume.hiF(a);
    scene.maxBase[a] = volume.maxBaseF(a);
  }
  scene.table = table;
  scene.tableLo = tables.lo();
  scene.tableScale = tables.scale();
  scene.tableLast = tables.last();
  scene.tableMaxIndex = float(tables.entries() - 2);
}

/// Lane l's cut (Lanes::cutDepth, cutFace) for its ray, where the render is shaded.
void setCut(packet::Lanes& lanes, int l, const FastShade* shade, const IndexRay& ray) {
  lanes.cutDepth[l] = shade ? shade->cutDepth(ray.cutPlane) : -std::numeric_limits<float>::infinity();
  lanes.cutFace[l] = shade ? shade->cutFace(ray.cutPlane) : 0.0f;
}

/// Lane l's compositing state into the kernel's lanes.
void loadLane(packet::Lanes& lanes, int l, const FastCompositor& comp) {
  lanes.r[l] = comp.color.r;
  lanes.g[l] = comp.color.g;
  lanes.b[l] = comp.color.b;
  lanes.a[l] = comp.alpha;
  lanes.t[l] = comp.transmittance;
}

/// The lockstep loop of both packet marches: feeds every lane, then runs the kernel until no
/// lane is live. After each call, a lane whose range ended or whose ray became opaque gets the
/// scalar loop's bookkeeping for the range (count(l, result)) and its compositing state back,
/// its ray finished where opaque (idle(l)), then feed(l) for its next range or ray.
template <class Slot, class Count, class Idle, class Feed>
std::uint64_t lockstep(const packet::Kernel& kernel, const packet::Scene& scene, packet::Lanes& lanes, Slot* slots,
                       RayResult* out, Count&& count, Idle&& idle, Feed&& feed) {
  const int width = kernel.lanes;
  for (int l = 0; l < width; ++l) feed(l);
  std::uint64_t laneSteps = 0;
  for (;;) {
    bool any = false;
    for (int l = 0; l < width && !any; ++l) any = slots[l].live;
    if (!any) break;
    laneSteps += std::uint64_t(width) * kernel.run(scene, lanes);
    for (int l = 0; l < width; ++l) {
      Slot& slot = slots[l];
      if (!slot.live) continue;
      const bool opaque = lanes.t[l] < lanes.exitBelow[l];
      if (!opaque && lanes.k[l] < lanes.kEnd[l]) continue;
      RayResult& r = out[slot.ray];
      count(l, r);
      slot.comp.color = glm::vec3(lanes.r[l], lanes.g[l], lanes.b[l]);
      slot.comp.alpha = lanes.a[l];
      slot.comp.transmittance = lanes.t[l];
      if (opaque) {
        r.terminatedEarly = true;
        r.rgba = slot.comp.rgba();
        slot.cursor.reset();
        idle(l);
      }
      feed(l);
    }
  }
  return laneSteps;
}

}  // namespace

template <class Volume>
std::uint64_t FastUniformMarch::packetsWith(const Volume& volume, const packet::Kernel& kernel, const IndexRay* rays,
                                            std::size_t n, float earlyExit, const EmptySpaceSkipper* skip,
                                            RayResult* out) const {
  constexpr bool kChunked = IsChunked<Volume>::value;
  packet::Scene scene;
  if constexpr (kChunked) {
    using T = typename Volume::Voxel;
    scene.voxels = chunks->parts[0].values;  // the pool's start
    scene.voxel = voxelOf<T>();
    scene.chunked = true;
    scene.nextX = chunks->dims.x > 1 ? 1 : 0;
  } else {
    setDense(scene, volume);
  }
  setBoundsAndTable(scene, volume, *tables, tables->stepData());
  const float stepF = float(step);
  scene.step = stepF;
  if constexpr (!kChunked) scene.shading = fastShade ? &fastShade->params() : nullptr;  // (dense copy only)

  struct Slot {
    std::size_t ray = 0;
    std::optional<UniformCursor> cursor;
    FastCompositor comp;
    std::uint64_t rangeStart = 0;
    bool live = false;
  };
  const int width = kernel.lanes;
  Slot slots[packet::kMaxLanes];
  packet::Lanes lanes{};
  constexpr float kNever = std::numeric_limits<float>::infinity();
  const auto idle = [&](int l) {
    lanes.ox[l] = lanes.oy[l] = lanes.oz[l] = lanes.dx[l] = lanes.dy[l] = lanes.dz[l] = lanes.c[l] = 0.0f;
    lanes.k[l] = 0.0f;
    lanes.kEnd[l] = kNever;
    lanes.exitBelow[l] = -1.0f;
    lanes.t[l] = 1.0f;
    lanes.sy[l] = lanes.sz[l] = lanes.ny[l] = lanes.nz[l] = lanes.off[l] = 0;  // reads the pool's first voxel
    lanes.cutDepth[l] = -kNever;
    lanes.cutFace[l] = 0.0f;
    slots[l].live = false;
  };
  // Lane l reads chunk `owner` - 1: voxel (i, j, k) of the domain at off + i + j sy + k sz.
  const auto enterChunk = [&](int l, std::uint32_t owner) {
    const ChunkedGrid::Part& p = chunks->parts[owner];
    const std::uint32_t sy = std::uint32_t(p.stride[1]), sz = std::uint32_t(p.stride[2]);
    lanes.sy[l] = std::int32_t(sy);
    lanes.sz[l] = std::int32_t(sz);
    lanes.ny[l] = std::int32_t(p.next[1]);
    lanes.nz[l] = std::int32_t(p.next[2]);
    const std::uint32_t off = std::uint32_t(p.poolOffset) - std::uint32_t(p.lo[0]) - std::uint32_t(p.lo[1]) * sy -
                              std::uint32_t(p.lo[2]) * sz;
    std::memcpy(&lanes.off[l], &off, sizeof off);
  };
  for (int l = 0; l < width; ++l) idle(l);

  // Hands lane l its ray's next interior range, or finishes the ray (out[] written) and loads the
  // next ray, until the lane has a range or no rays are left. The lane's compositing state lives
  // in `lanes` while the kernel runs and in the slot's compositor in between.
  std::size_t nextRay = 0;
  const auto feed = [&](int l) {
    Slot& slot = slots[l];
    for (;;) {
      if (slot.live) {
        const IndexRay& ray = rays[slot.ray];
        RayResult& r = out[slot.ray];
        const UniformLattice& lattice = slot.cursor->lattice();
        const auto partial = [&](std::uint64_t k) {
          return samplePartial(volume, ray, lattice, k, earlyExit, slot.comp, r);
        };
        std::uint64_t a = 0, b = 0;
        bool more = slot.cursor->next(partial, r, a, b);
        if constexpr (kChunked) {
          if (more && slot.cursor->rangeOwner() == 0) {
            // Cells without a chunk read the background, no voxel: the scalar loop does them.
            if (sampleInterior<false>(volume, ray, lattice, a, b, earlyExit, slot.comp, r)) continue;
            r.terminatedEarly = true;
            more = false;
          } else if (more) {
            enterChunk(l, slot.cursor->rangeOwner());
          }
        }
        if (more) {
          slot.rangeStart = a;
          lanes.k[l] = float(a);
          lanes.kEnd[l] = float(b);
          lanes.nonzero[l] = 0.0f;
          loadLane(lanes, l, slot.comp);
          return;
        }
        r.rgba = slot.comp.rgba();
        slot.cursor.reset();
        idle(l);
      }
      // Load the next ray; one the float lattice cannot index goes through the scalar loop.
      for (;;) {
        if (nextRay == n) return;
        const std::size_t i = nextRay++;
        RayResult& r = out[i];
        r = RayResult{};
        r.hit = true;
        if constexpr (kChunked)
          slot.cursor.emplace(rays[i], step, skip ? skip : &chunkCells, chunks->owner.data());
        else
          slot.cursor.emplace(rays[i], step, skip);
        if (slot.cursor->lattice().count > kFloatLatticeSegments) {
          slot.cursor.reset();
          FastCompositor comp;
          runWith(volume, rays[i], earlyExit, skip, comp, r);
          r.rgba = comp.rgba();
          continue;
        }
        r.smallestStep = step;
        slot.ray = i;
        slot.comp = FastCompositor{};
        slot.live = true;
        const FloatRay fr(rays[i], volume.lo());
        lanes.ox[l] = fr.origin.x;
        lanes.oy[l] = fr.origin.y;
        lanes.oz[l] = fr.origin.z;
        lanes.dx[l] = fr.dir.x;
        lanes.dy[l] = fr.dir.y;
        lanes.dz[l] = fr.dir.z;
        lanes.c[l] = fr.c;
        lanes.exitBelow[l] = earlyExit;
        setCut(lanes, l, fastShade.get(), rays[i]);
        break;
      }
    }
  };

  const auto count = [&](int l, RayResult& r) {
    countInterior(std::uint64_t(lanes.k[l]) - slots[l].rangeStart, std::uint64_t(lanes.nonzero[l]), r);
  };
  return lockstep(kernel, scene, lanes, slots, out, count, idle, feed);
}

namespace {

/// The adaptive packet march over one storage type of the dense copy. Each lane walks its ray's
/// AdaptiveCursor ahead of the kernel, queueing up to kQueue runs (Lanes::q...); the kernel
/// samples the queued runs in turn, each with its own start and step, and returns when a lane has
/// used up its queue or its ray became opaque. The cursor walks ahead into a RayResult of its own
/// (`walked`), whose skipped length and smallest step after each run are kept with the run: where
/// the ray becomes opaque they are the scalar march's, which walked no further.
template <class T>
std::uint64_t adaptivePackets(const FastAdaptiveMarch& march, const FastVolume<T>& volume, const packet::Kernel& kernel,
                              const IndexRay* rays, std::size_t n, float earlyExit, RayResult* out) {
  packet::Scene scene;
  setDense(scene, volume);
  setBoundsAndTable(scene, volume, *march.tables, march.tables->colourTauData());
  scene.adaptive = true;
  scene.shading = march.fastShade ? &march.fastShade->params() : nullptr;
  constexpr int Q = packet::kQueue, W = packet::kMaxLanes;

  struct Slot {
    std::size_t ray = 0;
    std::optional<AdaptiveCursor> cursor;
    RayResult walked;  ///< what the cursor counted (skipped length, smallest step)
    AdaptiveRun runs[Q];
    double skipped[Q], smallest[Q];  ///< walked's, after runs[q]
    FastCompositor comp;
    bool live = false;
  };
  const int width = kernel.lanes;
  Slot slots[packet::kMaxLanes];
  packet::Lanes lanes{};
  constexpr float kNever = std::numeric_limits<float>::infinity();
  const auto idle = [&](int l) {
    lanes.dx[l] = lanes.dy[l] = lanes.dz[l] = 0.0f;
    lanes.qox[l] = lanes.qoy[l] = lanes.qoz[l] = lanes.qstep[l] = 0.0f;  // entry 0
    lanes.qn[l] = kNever;
    lanes.qHead[l] = 0.0f;
    lanes.qCount[l] = 1.0f;
    lanes.k[l] = 0.0f;
    lanes.exitBelow[l] = -1.0f;
    lanes.t[l] = 1.0f;
    lanes.qDepth[l] = 0.0f;
    lanes.cutDepth[l] = -kNever;
    lanes.cutFace[l] = 0.0f;
    slots[l].live = false;
  };
  for (int l = 0; l < width; ++l) {
    idle(l);
    lanes.c[l] = 0.5f;
  }
  const glm::dvec3 lo(volume.lo());

  // Queues lane l's next runs; false when its ray has none left.
  const auto refill = [&](int l) {
    Slot& slot = slots[l];
    const IndexRay& ray = rays[slot.ray];
    // The scalar march reads T every kTransmittanceRuns runs: with the transmittance widening a
    // refill queues that many (each refill starts at such a run), else the whole queue.
    static_assert(Q >= kTransmittanceRuns, "a refill must reach the scalar march's next T");
    const int queue = march.steps.transmittance ? kTransmittanceRuns : Q;
    if (slot.cursor) slot.cursor->setTransmittance(slot.comp.transmittance);
    int q = 0;
    for (; q < queue && slot.cursor; ++q) {
      AdaptiveRun& run = slot.runs[q];
      if (!slot.cursor->next(slot.walked, run)) {
        slot.cursor.reset();
        break;
      }
      slot.skipped[q] = slot.walked.skippedLength;
      slot.smallest[q] = slot.walked.smallestStep;
      const glm::vec3 origin(ray.origin + ray.direction * run.a - lo);
      lanes.qox[q * W + l] = origin.x;
      lanes.qoy[q * W + l] = origin.y;
      lanes.qoz[q * W + l] = origin.z;
      lanes.qstep[q * W + l] = float(run.s);
      lanes.qn[q * W + l] = float(run.n);
      lanes.qDepth[q * W + l] = float(run.a - ray.t0);  // sampleRun's d0
    }
    if (q == 0) return false;
    lanes.qHead[l] = 0.0f;
    lanes.qCount[l] = float(q);
    lanes.k[l] = 0.0f;
    lanes.nonzero[l] = 0.0f;
    loadLane(lanes, l, slot.comp);
    return true;
  };

  // Gives lane l its ray's next runs, or finishes the ray and loads the next, until the lane has
  // runs or no rays are left.
  std::size_t nextRay = 0;
  const auto feed = [&](int l) {
    Slot& slot = slots[l];
    for (;;) {
      if (slot.live) {
        if (refill(l)) return;
        RayResult& r = out[slot.ray];
        r.skippedLength = slot.walked.skippedLength;
        r.smallestStep = slot.walked.smallestStep;
        r.rgba = slot.comp.rgba();
        idle(l);
      }
      if (nextRay == n) return;
      const std::size_t i = nextRay++;
      RayResult& r = out[i];
      r = RayResult{};
      r.hit = true;
      slot.ray = i;
      slot.comp = FastCompositor{};
      slot.walked = RayResult{};
      slot.cursor.emplace(march.steps, rays[i], slot.walked);
      slot.live = true;
      const glm::vec3 dir(rays[i].direction);
      lanes.dx[l] = dir.x;
      lanes.dy[l] = dir.y;
      lanes.dz[l] = dir.z;
      lanes.exitBelow[l] = earlyExit;
      setCut(lanes, l, march.fastShade.get(), rays[i]);
    }
  };

  // sampleRun's bookkeeping for the runs the lane sampled, in order: the queued ones before its
  // head in full, the head's k segments; where opaque, the walk's figures as of the head.
  const auto count = [&](int l, RayResult& r) {
    Slot& slot = slots[l];
    const int head = int(lanes.qHead[l]);
    for (int q = 0; q < head; ++q) FastAdaptiveMarch::countRun(slot.runs[q].n, 0, slot.runs[q].s, r);
    FastAdaptiveMarch::countRun(std::uint64_t(lanes.k[l]), std::uint64_t(lanes.nonzero[l]), slot.runs[head].s, r);
    if (lanes.t[l] < lanes.exitBelow[l]) {
      r.skippedLength = slot.skipped[head];
      r.smallestStep = slot.smallest[head];
    }
  };
  return lockstep(kernel, scene, lanes, slots, out, count, idle, feed);
}

}  // namespace

std::uint64_t FastAdaptiveMarch::runPackets(const packet::Kernel& kernel, const IndexRay* rays, std::size_t n,
                                            float earlyExit, const EmptySpaceSkipper*, RayResult* out) const {
  return withFastVolume(
      *grid, [&](const auto& volume) { return adaptivePackets(*this, volume, kernel, rays, n, earlyExit, out); });
}

}  // namespace nyqvol
