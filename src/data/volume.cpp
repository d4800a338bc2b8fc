#include <nyqvol/core/mapped_file.h>
#include <nyqvol/core/numeric.h>
#include <nyqvol/data/vdb_grid.h>

#include <openvdb/tools/Dense.h>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <limits>
#include <mutex>
#include <sstream>
#include <stdexcept>

namespace nyqvol {

namespace {

std::string quoted(const std::string& s) { return "'" + s + "'"; }

std::string coordText(const openvdb::Coord& c) {
  return "(" + std::to_string(c.x()) + "," + std::to_string(c.y()) + "," + std::to_string(c.z()) + ")";
}

std::string valueText(double v) {
  if (std::isnan(v)) return "nan";
  return v > 0 ? "inf" : "-inf";
}

/// What the sampler can read inside the domain box: every stored value (active or not; a
/// trilinear lookup does not look at activity) plus the background where no node covers it.
struct DomainScan {
  float minValue = std::numeric_limits<float>::infinity();
  float maxValue = -std::numeric_limits<float>::infinity();
  std::uint64_t coveredVoxels = 0;
  bool hasBad = false;
  openvdb::Coord firstBad;  ///< smallest bad coordinate in (x, y, z) order: deterministic
  float badValue = 0.0f;
  bool badActive = false;

  void add(float v) {
    minValue = std::min(minValue, v);
    maxValue = std::max(maxValue, v);
  }
  void addBad(const openvdb::Coord& c, float v, bool active) {
    if (!hasBad || c < firstBad) {
      hasBad = true;
      firstBad = c;
      badValue = v;
      badActive = active;
    }
  }
  void merge(const DomainScan& o) {
    minValue = std::min(minValue, o.minValue);
    maxValue = std::max(maxValue, o.maxValue);
    coveredVoxels += o.coveredVoxels;
    if (o.hasBad) addBad(o.firstBad, o.badValue, o.badActive);
  }
};

template <typename NodeT>
void scanTiles(const NodeT& node, const openvdb::CoordBBox& domain, DomainScan& scan) {
  for (auto it = node.cbeginValueAll(); it; ++it) {
    openvdb::CoordBBox box = openvdb::CoordBBox::createCube(it.getCoord(), NodeT::ChildNodeType::DIM);
    if (!box.hasOverlap(domain)) continue;
    box.intersect(domain);
    scan.coveredVoxels += box.volume();
    const float v = *it;
    if (std::isfinite(v)) {
      scan.add(v);
    } else {
      scan.addBad(box.min(), v, it.isValueOn());
    }
  }
}

DomainScan scanDomain(const openvdb::FloatTree& tree, const openvdb::CoordBBox& domain) {
  using LeafT = openvdb::FloatTree::LeafNodeType;
  std::vector<const LeafT*> leaves;
  tree.getNodes(leaves);

  DomainScan scan = tbb::parallel_reduce(
      tbb::blocked_range<std::size_t>(0, leaves.size()), DomainScan(),
      [&](const tbb::blocked_range<std::size_t>& r, DomainScan local) {
        for (std::size_t l = r.begin(); l != r.end(); ++l) {
          const LeafT& leaf = *leaves[l];
          const openvdb::CoordBBox box = openvdb::CoordBBox::createCube(leaf.origin(), LeafT::DIM);
          if (!box.hasOverlap(domain)) continue;
          const bool inside = domain.isInside(box);
          for (openvdb::Index n = 0; n < LeafT::NUM_VALUES; ++n) {
            const float v = leaf.getValue(n);
            if (!inside && !domain.isInside(leaf.offsetToGlobalCoord(n))) continue;
            ++local.coveredVoxels;
            if (std::isfinite(v)) {
              local.add(v);
            } else {
              local.addBad(leaf.offsetToGlobalCoord(n), v, leaf.isValueOn(n));
            }
          }
        }
        return local;
      },
      [](DomainScan a, const DomainScan& b) {
        a.merge(b);
        return a;
      });

  const auto& root = tree.root();
  scanTiles(root, domain, scan);
  for (auto c1 = root.cbeginChildOn(); c1; ++c1) {
    scanTiles(*c1, domain, scan);
    for (auto c2 = c1->cbeginChildOn(); c2; ++c2) scanTiles(*c2, domain, scan);
  }
  return scan;
}

glm::dmat4 toGlm(const openvdb::Mat4d& m) {
  // OpenVDB multiplies row vectors (world = index * M, translation in row 3); glm multiplies
  // column vectors and indexes [column][row], so glm[c][r] = M(c, r) is the transpose we need.
  glm::dmat4 g(1.0);
  for (int c = 0; c < 4; ++c)
    for (int r = 0; r < 4; ++r) g[c][r] = m(c, r);
  return g;
}

void requireDims(glm::ivec3 dims, const char* what) {
  if (dims.x < 1 || dims.y < 1 || dims.z < 1)
    throw std::invalid_argument(std::string(what) + ": dims must be at least 1 along each axis (got " +
                                std::to_string(dims.x) + "x" + std::to_string(dims.y) + "x" + std::to_string(dims.z) +
                                ")");
}

std::size_t voxelCount(glm::ivec3 dims) { return std::size_t(dims.x) * std::size_t(dims.y) * std::size_t(dims.z); }

/// Fills a dense x-fastest array slice by slice in parallel; f(i, j, k) must be pure so the
/// result does not depend on the thread schedule.
template <typename F>
std::vector<float> fillDense(glm::ivec3 dims, F f) {
  std::vector<float> values(voxelCount(dims));
  tbb::parallel_for(tbb::blocked_range<int>(0, dims.z), [&](const tbb::blocked_range<int>& r) {
    for (int k = r.begin(); k != r.end(); ++k)
      for (int j = 0; j < dims.y; ++j) {
        float* row = values.data() + (std::size_t(k) * dims.y + j) * dims.x;
        for (int i = 0; i < dims.x; ++i) row[i] = f(i, j, k);
      }
  });
  return values;
}

}  // namespace

Volume::Volume(std::shared_ptr<const VolumeData> data) : mData(std::move(data)) {
  if (!mData || (!mData->grid && !mData->mapped))
    throw std::invalid_argument("Volume: data and its grid (or mapped voxels) must not be null");
}

const std::string& Volume::name() const { return mData->name; }
const std::string& Volume::gridName() const { return mData->gridName; }
const std::filesystem::path& Volume::sourcePath() const { return mData->sourcePath; }
const std::filesystem::path& Volume::dataFilePath() const { return mData->dataFilePath; }
std::vector<std::filesystem::path> Volume::inputFiles() const {
  std::vector<std::filesystem::path> files;
  std::error_code ec;
  if (!mData->sourcePath.empty() && !std::filesystem::is_directory(mData->sourcePath, ec))
    files.push_back(mData->sourcePath);
  if (!mData->dataFilePath.empty()) files.push_back(mData->dataFilePath);
  files.insert(files.end(), mData->otherInputFiles.begin(), mData->otherInputFiles.end());
  return files;
}
const std::vector<GridInfo>& Volume::gridsInFile() const { return mData->gridsInFile; }
const std::string& Volume::loadNote() const { return mData->loadNote; }
glm::ivec3 Volume::indexMin() const { return mData->indexMin; }
glm::ivec3 Volume::dims() const { return mData->dims; }

glm::dvec3 Volume::spacing() const {
  const glm::dmat4& m = mData->indexToWorld;
  return {glm::length(glm::dvec3(m[0])), glm::length(glm::dvec3(m[1])), glm::length(glm::dvec3(m[2]))};
}

glm::dvec3 Volume::origin() const { return glm::dvec3(mData->indexToWorld[3]); }
const glm::dmat4& Volume::indexToWorld() const { return mData->indexToWorld; }
const glm::dmat4& Volume::worldToIndex() const { return mData->worldToIndex; }
float Volume::minValue() const { return mData->minValue; }
float Volume::maxValue() const { return mData->maxValue; }
// A mapped volume's tree is the one makeDenseVolume() builds: background 0, the voxels other than
// 0 active.
float Volume::background() const { return mData->grid ? mData->grid->background() : 0.0f; }
std::uint64_t Volume::activeVoxelCount() const {
  return mData->grid ? mData->grid->activeVoxelCount() : mData->mapped->nonzero;
}
std::size_t Volume::memoryBytes() const {
  if (mData->grid) return std::size_t(mData->grid->memUsage());
  std::lock_guard<std::mutex> lock(mData->mapped->mutex);
  return mData->mapped->tree ? std::size_t(mData->mapped->tree->memUsage()) : 0;
}
bool Volume::mapped() const { return bool(mData->mapped); }
std::uint64_t Volume::mappedBytes() const {
  return mData->mapped ? voxelCount(mData->dims) * scalarTypeSize(mData->mapped->type) : 0;
}
// A borrowed volume (borrowed_volume.h) has no file: its memory is the lender's.
std::uint64_t Volume::mappedResidentBytes() const {
  return mData->mapped && mData->mapped->file ? mData->mapped->file->residentBytes() : 0;
}

std::string_view toString(ScalarType type) {
  switch (type) {
    case ScalarType::UInt8: return "uint8";
    case ScalarType::Int8: return "int8";
    case ScalarType::UInt16: return "uint16";
    case ScalarType::Int16: return "int16";
    case ScalarType::UInt32: return "uint32";
    case ScalarType::Int32: return "int32";
    case ScalarType::Float32: return "float32";
    case ScalarType::Float64: return "float64";
  }
  throw std::invalid_argument("toString: invalid ScalarType " + std::to_string(int(type)));
}

ScalarType scalarTypeFromString(std::string_view name) {
  constexpr ScalarType kAll[] = {ScalarType::UInt8,  ScalarType::Int8,  ScalarType::UInt16,  ScalarType::Int16,
                                 ScalarType::UInt32, ScalarType::Int32, ScalarType::Float32, ScalarType::Float64};
  std::string allowed;
  for (ScalarType t : kAll) {
    if (toString(t) == name) return t;
    allowed += (allowed.empty() ? "" : ", ") + std::string(toString(t));
  }
  throw std::invalid_argument("unknown voxel type '" + std::string(name) + "' (allowed: " + allowed + ")");
}

std::size_t scalarTypeSize(ScalarType type) {
  switch (type) {
    case ScalarType::UInt8:
    case ScalarType::Int8: return 1;
    case ScalarType::UInt16:
    case ScalarType::Int16: return 2;
    case ScalarType::UInt32:
    case ScalarType::Int32:
    case ScalarType::Float32: return 4;
    case ScalarType::Float64: return 8;
  }
  throw std::invalid_argument("scalarTypeSize: invalid ScalarType " + std::to_string(int(type)));
}

void initializeOpenVdb() {
  static std::once_flag once;
  std::call_once(once, [] { openvdb::initialize(); });
}

Volume volumeFromGrid(openvdb::FloatGrid::Ptr grid, std::string name, std::optional<openvdb::CoordBBox> domain,
                      std::filesystem::path sourcePath, std::vector<GridInfo> gridsInFile,
                      std::optional<glm::dmat4> indexToWorldOverride) {
  if (!grid) throw std::invalid_argument("volumeFromGrid: grid must not be null");
  initializeOpenVdb();

  const std::string gridName = grid->getName().empty() ? std::string("density") : grid->getName();
  const std::string where = quoted(sourcePath.empty() ? name : sourcePath.string()) + ": grid '" + gridName + "'";

  const openvdb::CoordBBox box = domain ? *domain : grid->evalActiveVoxelBoundingBox();
  if (box.empty())
    throw InputError(where + (domain ? ": the domain box is empty" : ": has no active voxels (empty domain)"));

  if (!grid->transform().isLinear())
    throw InputError(where + ": transform '" + grid->transform().mapType() +
                     "' is not affine (only linear index-to-world maps are supported)");
  const glm::dmat4 indexToWorld =
      indexToWorldOverride ? *indexToWorldOverride : toGlm(grid->transform().baseMap()->getAffineMap()->getMat4());
  const double det = glm::determinant(glm::dmat3(indexToWorld));
  bool finiteMatrix = true;
  for (int c = 0; c < 4; ++c)
    for (int r = 0; r < 4; ++r) finiteMatrix = finiteMatrix && std::isfinite(indexToWorld[c][r]);
  const glm::dmat4 worldToIndex = glm::inverse(indexToWorld);
  for (int c = 0; c < 4; ++c)
    for (int r = 0; r < 4; ++r) finiteMatrix = finiteMatrix && std::isfinite(worldToIndex[c][r]);
  if (!finiteMatrix || !(std::abs(det) >= std::numeric_limits<double>::min()))
    throw InputError(where + ": transform is singular or not finite");

  const DomainScan scan = scanDomain(grid->tree(), box);
  if (scan.hasBad)
    throw InputError(where + ": voxel " + coordText(scan.firstBad) + " is " + valueText(scan.badValue) +
                     (scan.badActive ? "" : " (inactive)") + "; volumes must hold finite values");
  DomainScan total = scan;
  if (scan.coveredVoxels < box.volume()) {
    const float bg = grid->background();
    if (!std::isfinite(bg))
      throw InputError(where + ": background is " + valueText(bg) + "; volumes must hold finite values");
    total.add(bg);
  }

  auto data = std::make_shared<VolumeData>();
  data->grid = grid;
  data->name = std::move(name);
  data->gridName = gridName;
  data->sourcePath = std::move(sourcePath);
  data->gridsInFile = std::move(gridsInFile);
  data->indexMin = glm::ivec3(box.min().x(), box.min().y(), box.min().z());
  data->dims = glm::ivec3(box.dim().x(), box.dim().y(), box.dim().z());
  data->indexToWorld = indexToWorld;
  data->worldToIndex = worldToIndex;
  data->gridHoldsTransform = !indexToWorldOverride;
  data->minValue = total.minValue;
  data->maxValue = total.maxValue;
  return Volume(std::move(data));
}

WorldBox worldBox(const Volume& v) {
  const glm::dvec3 a = glm::dvec3(v.indexMin());
  const glm::dvec3 b = glm::dvec3(v.indexMin() + v.dims() - 1);
  WorldBox box{glm::dvec3(std::numeric_limits<double>::infinity()),
               glm::dvec3(-std::numeric_limits<double>::infinity())};
  for (int c = 0; c < 8; ++c) {
    const glm::dvec3 p((c & 1) ? b.x : a.x, (c & 2) ? b.y : a.y, (c & 4) ? b.z : a.z);
    const glm::dvec3 w = glm::dvec3(v.indexToWorld() * glm::dvec4(p, 1.0));
    box.lo = glm::min(box.lo, w);
    box.hi = glm::max(box.hi, w);
  }
  return box;
}

namespace {

// makeDenseVolume's parameter checks, in order: the size, the value count, the placement, then
// the values themselves (the first non-finite one named by its voxel).
void requireDenseInputs(glm::ivec3 dims, const std::vector<float>& values, const std::string& name, glm::dvec3 spacing,
                        glm::dvec3 origin) {
  requireDims(dims, "makeDenseVolume");
  if (values.size() != voxelCount(dims))
    throw std::invalid_argument("makeDenseVolume: " + std::to_string(values.size()) + " values for " +
                                std::to_string(dims.x) + "x" + std::to_string(dims.y) + "x" + std::to_string(dims.z) +
                                " = " + std::to_string(voxelCount(dims)) + " voxels");
  for (int a = 0; a < 3; ++a) {
    if (!std::isfinite(spacing[a]) || !(spacing[a] > 0.0))
      throw std::invalid_argument("makeDenseVolume: spacing must be finite and > 0 (axis " + std::to_string(a) +
                                  " has " + std::to_string(spacing[a]) + ")");
    if (!std::isfinite(origin[a])) throw std::invalid_argument("makeDenseVolume: origin must be finite");
  }
  const auto bad = std::find_if(values.begin(), values.end(), [](float v) { return !std::isfinite(v); });
  if (bad != values.end()) {
    const std::size_t n = std::size_t(bad - values.begin());
    const openvdb::Coord c(int(n % dims.x), int(n / dims.x % dims.y), int(n / (std::size_t(dims.x) * dims.y)));
    throw std::invalid_argument("makeDenseVolume '" + name + "': voxel " + coordText(c) + " is " + valueText(*bad) +
                                "; volumes must hold finite values");
  }
}

// The values (x fastest) copied into a sparse grid over box.
openvdb::FloatGrid::Ptr gridFromDense(const openvdb::CoordBBox& box, const std::vector<float>& values) {
  auto grid = openvdb::FloatGrid::create(0.0f);
  // Dense only reads through this pointer (copyFromDense takes it as const).
  openvdb::tools::Dense<float, openvdb::tools::LayoutXYZ> dense(box, const_cast<float*>(values.data()));
  // Tolerance 0: exactly the voxels equal to the background become inactive, values unchanged.
  openvdb::tools::copyFromDense(dense, *grid, 0.0f);
  return grid;
}

// The voxel volume, which must be a normal, finite double.
double requireVoxelVolume(glm::dvec3 spacing) {
  const double voxelVolume = spacing.x * spacing.y * spacing.z;
  if (!(voxelVolume >= std::numeric_limits<double>::min()) || !std::isfinite(voxelVolume))
    throw std::invalid_argument("makeDenseVolume: spacing " + std::to_string(spacing.x) + "," +
                                std::to_string(spacing.y) + "," + std::to_string(spacing.z) +
                                ": the voxel volume (their product) must be a normal, finite double");
  return voxelVolume;
}

// The axis-aligned index-to-world map as an OpenVDB matrix; identity when OpenVDB cannot hold it.
openvdb::Mat4d vdbAlignedMap(glm::dvec3 spacing, glm::dvec3 origin, bool vdbCanHold) {
  openvdb::Mat4d m = openvdb::Mat4d::identity();
  if (vdbCanHold)
    for (int a = 0; a < 3; ++a) {
      m(a, a) = spacing[a];
      m(3, a) = origin[a];  // row-vector convention: translation in row 3
    }
  return m;
}

// "(x,y,z)" with each component in its shortest round-trip form.
std::string shortestText(glm::dvec3 v) {
  std::string t = "(";
  for (int a = 0; a < 3; ++a) {
    char buf[32];
    t.append(buf, std::to_chars(buf, buf + sizeof buf, v[a]).ptr);
    t += a < 2 ? "," : ")";
  }
  return t;
}

}  // namespace

Volume makeDenseVolume(glm::ivec3 dims, const std::vector<float>& values, std::string name, glm::dvec3 spacing,
                       glm::dvec3 origin) {
  requireDenseInputs(dims, values, name, spacing, origin);

  initializeOpenVdb();
  const openvdb::CoordBBox box(openvdb::Coord(0), openvdb::Coord(dims.x - 1, dims.y - 1, dims.z - 1));
  auto grid = gridFromDense(box, values);

  glm::dmat4 exact(1.0);
  for (int a = 0; a < 3; ++a) {
    exact[a][a] = spacing[a];
    exact[3][a] = origin[a];
  }
  const double voxelVolume = requireVoxelVolume(spacing);
  // OpenVDB's maps refuse |det| < 3e-15 ("nearly singular"). Finer voxels (micrometres in metres)
  // keep a unit transform on the grid and their exact map in the volume: rendering works in index
  // space and needs only the volume's map.
  const bool vdbCanHold = voxelVolume >= kMinVdbVoxelVolume;
  const openvdb::Mat4d m = vdbAlignedMap(spacing, origin, vdbCanHold);
  // Some placements pass the checks above yet defeat OpenVDB's map arithmetic (an origin of 1e16
  // with unit spacing throws ArithmeticError "Non-zero scale values required"): refused here as a
  // bad parameter, so a loader can name its file.
  try {
    grid->setTransform(openvdb::math::Transform::createLinearTransform(m));
    grid->setName("density");
    grid->setGridClass(openvdb::GRID_FOG_VOLUME);
    return volumeFromGrid(grid, std::move(name), box, {}, {},
                          vdbCanHold ? std::nullopt : std::optional<glm::dmat4>(exact));
  } catch (const openvdb::Exception& e) {
    throw std::invalid_argument("makeDenseVolume: spacing " + shortestText(spacing) + " with origin " +
                                shortestText(origin) + " cannot be held by an OpenVDB transform (" + e.what() + ")");
  }
}

Volume makeConstant(glm::ivec3 dims, float value) {
  requireDims(dims, "makeConstant");
  if (!std::isfinite(value)) throw std::invalid_argument("makeConstant: value must be finite");
  initializeOpenVdb();
  const openvdb::CoordBBox box(openvdb::Coord(0), openvdb::Coord(dims.x - 1, dims.y - 1, dims.z - 1));
  auto grid = openvdb::FloatGrid::create(0.0f);
  // fill() makes tiles where it can, so a large constant field costs almost no memory; a value
  // equal to the background stays inactive, as copyFromDense would leave it.
  if (value != 0.0f) grid->fill(box, value, true);
  grid->setName("density");
  grid->setGridClass(openvdb::GRID_FOG_VOLUME);
  std::ostringstream name;
  name << "constant_" << value;
  return volumeFromGrid(grid, name.str(), box);
}

Volume makeRamp(glm::ivec3 dims, glm::vec3 gradientPerVoxel, float offset) {
  requireDims(dims, "makeRamp");
  if (!std::isfinite(offset) || !std::isfinite(gradientPerVoxel.x) || !std::isfinite(gradientPerVoxel.y) ||
      !std::isfinite(gradientPerVoxel.z))
    throw std::invalid_argument("makeRamp: gradient and offset must be finite");
  const glm::dvec3 g(gradientPerVoxel);
  std::vector<float> values =
      fillDense(dims, [&](int i, int j, int k) { return float(double(offset) + g.x * i + g.y * j + g.z * k); });
  return makeDenseVolume(dims, values, "ramp");
}

namespace {

// The two factors of Marschner-Lobb, shared by the point function and the sampled volume so both
// give bit-identical values.
double mlRadial(double x, double y, double fM) {
  const double r = std::sqrt(x * x + y * y);
  return std::cos(2.0 * kPi * fM * std::cos(kPi * r / 2.0));
}

double mlCombine(double sinZ, double radial, double alpha) {
  return (1.0 - sinZ + alpha * (1.0 + radial)) / (2.0 * (1.0 + alpha));
}

}  // namespace

double marschnerLobb(glm::dvec3 p, double fM, double alpha) {
  return mlCombine(std::sin(kPi * p.z / 2.0), mlRadial(p.x, p.y, fM), alpha);
}

Volume makeMarschnerLobb(int n, double fM, double alpha) {
  if (n < 2) throw std::invalid_argument("makeMarschnerLobb: n must be at least 2 (got " + std::to_string(n) + ")");
  if (!std::isfinite(fM) || !std::isfinite(alpha) || alpha <= -1.0)
    throw std::invalid_argument("makeMarschnerLobb: fM must be finite and alpha finite and > -1");
  auto coord = [n](int i) { return -1.0 + 2.0 * i / double(n - 1); };
  // The field separates into a z term and an (x, y) term: tabulate them instead of calling
  // three trigonometric functions per voxel (a 256^3 volume is 16.7 M voxels).
  std::vector<double> sinZ(n), radial(std::size_t(n) * n);
  for (int k = 0; k < n; ++k) sinZ[k] = std::sin(kPi * coord(k) / 2.0);
  tbb::parallel_for(0, n, [&](int j) {
    for (int i = 0; i < n; ++i) radial[std::size_t(j) * n + i] = mlRadial(coord(i), coord(j), fM);
  });
  std::vector<float> values = fillDense(glm::ivec3(n), [&](int i, int j, int k) {
    return float(mlCombine(sinZ[k], radial[std::size_t(j) * n + i], alpha));
  });
  return makeDenseVolume(glm::ivec3(n), values, "marschner_lobb_" + std::to_string(n));
}

Volume makeGaussianBlobs(glm::ivec3 dims, const std::vector<GaussianBlob>& blobs) {
  requireDims(dims, "makeGaussianBlobs");
  for (std::size_t b = 0; b < blobs.size(); ++b) {
    const GaussianBlob& blob = blobs[b];
    if (!std::isfinite(blob.sigmaVoxels) || !(blob.sigmaVoxels > 0.0) || !std::isfinite(blob.amplitude) ||
        !std::isfinite(blob.centerVoxels.x) || !std::isfinite(blob.centerVoxels.y) ||
        !std::isfinite(blob.centerVoxels.z))
      throw std::invalid_argument("makeGaussianBlobs: blob " + std::to_string(b) +
                                  " needs a finite centre and amplitude and sigma > 0");
  }
  std::vector<float> values = fillDense(dims, [&](int i, int j, int k) {
    double sum = 0.0;
    for (const GaussianBlob& blob : blobs) {
      const glm::dvec3 d = glm::dvec3(i, j, k) - blob.centerVoxels;
      sum += blob.amplitude * std::exp(-glm::dot(d, d) / (2.0 * blob.sigmaVoxels * blob.sigmaVoxels));
    }
    return float(sum);
  });
  return makeDenseVolume(dims, values, "gaussian_blobs");
}

}  // namespace nyqvol
