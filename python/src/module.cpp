// The nyqvol Python module's extension, _nyqvol (issue 18): volumes, transfer functions, cameras,
// the renderer, the estimates and the comparison, over the C++ library. The package's
// __init__.py re-exports it and adds the module-level render().
#include "arrays.h"

#include <nyqvol/core/image.h>
#include <nyqvol/core/io.h>
#include <nyqvol/data/borrowed_volume.h>
#include <nyqvol/data/volume.h>
#include <nyqvol/evaluation/evaluation.h>
#include <nyqvol/evaluation/metrics.h>
#include <nyqvol/output/image_io.h>
#include <nyqvol/output/info_json.h>
#include <nyqvol/output/stats_json.h>
#include <nyqvol/render/camera.h>
#include <nyqvol/render/ray_caster.h>
#include <nyqvol/render/sampling_summary.h>
#include <nyqvol/render/shading.h>
#include <nyqvol/render/target_snr.h>
#include <nyqvol/theory/nyquist.h>
#include <nyqvol/theory/presets.h>
#include <nyqvol/theory/transfer_function.h>
#include <nyqvol/theory/transfer_function_2d.h>
#include <nyqvol/version.h>

#include <pybind11/functional.h>
#include <pybind11/stl.h>
#include <pybind11/stl/filesystem.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <future>
#include <mutex>
#include <optional>
#include <thread>
#include <variant>

namespace py = pybind11;
using namespace pybind11::literals;
using namespace nyqvol;
using nyqvol::python::imageFromArray;
using nyqvol::python::imageToArray;
using nyqvol::python::volumeFromArray;
using nyqvol::python::volumeToArray;

namespace {

// ---- Interruption -----------------------------------------------------------------------------

/// Thrown from a render's progress callback once Python has seen Ctrl-C.
struct Interrupted : std::exception {
  const char* what() const noexcept override { return "interrupted"; }
};

/// Runs `work` on a thread of its own with the GIL released, while this thread checks Python's
/// signals every 50 ms and calls `poll` (with the GIL; it reports progress and returns false,
/// with a Python error set, when its callback raised). On Ctrl-C or a raising callback it sets
/// `cancel` (the work's progress hook throws at the next tile or render), waits for the work to
/// stop, and raises that error (KeyboardInterrupt for Ctrl-C). Calls from threads other than the
/// main one do not see signals (Python delivers them to the main thread), and just wait.
template <class F, class Poll>
auto interruptible(F work, std::atomic<bool>& cancel, Poll poll) -> decltype(work()) {
  using R = decltype(work());
  std::packaged_task<R()> task(std::move(work));
  std::future<R> result = task.get_future();
  bool stopped = false;
  {
    py::gil_scoped_release release;
    std::thread worker(std::move(task));
    while (result.wait_for(std::chrono::milliseconds(50)) != std::future_status::ready) {
      py::gil_scoped_acquire acquire;
      // A raised KeyboardInterrupt (the handler ran) or a raising callback: stop the work.
      if (PyErr_CheckSignals() != 0 || !poll(false)) {
        cancel = true;
        stopped = true;
        break;
      }
    }
    worker.join();
  }
  if (stopped) {
    try {
      (void)result.get();
    } catch (...) {  // Interrupted, or whatever it stopped with: the Python error wins
    }
    throw py::error_already_set();
  }
  R value = result.get();
  if (!poll(true)) throw py::error_already_set();  // the last report
  return value;
}

/// Reports progress to an optional Python callable from the calling thread: what the work's
/// threads store (atomically, the furthest first) is passed on when it changed.
class ProgressRelay {
 public:
  explicit ProgressRelay(py::object callback) : mCallback(std::move(callback)) {}
  /// From the work's threads: (done, total) and, for comparisons, what is being rendered.
  void store(std::size_t done, std::size_t total, const std::string& what = "") {
    std::lock_guard<std::mutex> lock(mMutex);
    if (done < mDone && total == mTotal) return;  // tiles finish out of order: keep the furthest
    mDone = done;
    mTotal = total;
    mWhat = what;
  }
  /// With the GIL: calls back when something changed (or, at the end, when the last report was
  /// not the final one). False, with the Python error set, when the callback raised.
  bool poll(bool final, bool withWhat) {
    if (mCallback.is_none()) return true;
    std::size_t done, total;
    std::string what;
    {
      std::lock_guard<std::mutex> lock(mMutex);
      done = final && !withWhat ? mTotal : mDone;
      total = mTotal;
      what = mWhat;
    }
    if (total == 0 || (done == mReportedDone && total == mReportedTotal)) return true;
    mReportedDone = done;
    mReportedTotal = total;
    try {
      if (withWhat)
        mCallback(done, total, what);
      else
        mCallback(done, total);
    } catch (py::error_already_set& e) {
      e.restore();
      return false;
    }
    return true;
  }

 private:
  py::object mCallback;
  std::mutex mMutex;
  std::size_t mDone = 0, mTotal = 0, mReportedDone = std::size_t(-1), mReportedTotal = 0;
  std::string mWhat;
};

// ---- Arguments --------------------------------------------------------------------------------

glm::dvec3 vec3(const std::array<double, 3>& a) { return {a[0], a[1], a[2]}; }
py::tuple tuple3(const glm::dvec3& v) { return py::make_tuple(v.x, v.y, v.z); }
py::tuple tuple3(const glm::ivec3& v) { return py::make_tuple(v.x, v.y, v.z); }

/// A material from True (the defaults), a dict of its fields, or a 4-sequence.
Material materialFrom(const py::handle& spec, const std::string& what) {
  Material m;
  if (py::isinstance<py::bool_>(spec)) return m;
  if (py::isinstance<py::dict>(spec)) {
    for (const auto& [key, value] : py::reinterpret_borrow<py::dict>(spec)) {
      const std::string k = py::str(key);
      const double v = value.cast<double>();
      if (k == "ambient")
        m.ambient = v;
      else if (k == "diffuse")
        m.diffuse = v;
      else if (k == "specular")
        m.specular = v;
      else if (k == "shininess")
        m.shininess = v;
      else
        throw std::invalid_argument(what + ": unknown key '" + k + "' (ambient, diffuse, specular, shininess)");
    }
  } else {
    const auto v = spec.cast<std::vector<double>>();
    if (v.size() != 4) throw std::invalid_argument(what + ": (ambient, diffuse, specular, shininess) has 4 numbers");
    m = Material{v[0], v[1], v[2], v[3]};
  }
  checkMaterial(m);
  return m;
}

std::pair<int, int> imageSize(const std::array<int, 2>& size) {
  if (size[0] < 1 || size[1] < 1)
    throw std::invalid_argument("size (" + std::to_string(size[0]) + ", " + std::to_string(size[1]) +
                                "): width and height must be at least 1");
  if (size[0] > kMaxImageSide || size[1] > kMaxImageSide)  // as the CLI's --size
    throw std::invalid_argument("size (" + std::to_string(size[0]) + ", " + std::to_string(size[1]) +
                                "): width and height must be at most " + std::to_string(kMaxImageSide));
  return {size[0], size[1]};
}

/// What render() takes besides the camera and size, by keyword.
struct RenderArgs {
  StepPolicyRequest policy;  ///< sampling= and its parameters: the library's names and defaults, as the CLI's
  bool jitter = false;
  bool skipEmpty = true;
  double earlyExit = kDefaultEarlyExit;
  bool precise = false;
  std::string sampler = "dense";
  int threads = 0;
  double maxSamples = kDefaultMaxSamples;
  std::optional<double> tfBandwidth;
  py::object shading = py::none();
  std::optional<std::array<double, 3>> light;
  std::string lightSpace = "camera";
  std::string shadingStep = "off";
  std::optional<std::array<double, 6>> clipBox;
  bool clipBoxWorld = false;
  std::vector<std::array<double, 4>> clipPlanes;
  std::string simd = "auto";
  std::string normals = "auto";
  bool estimateError = true;
  std::optional<double> targetSnr;  ///< target_snr=: renderToTarget() chooses the plan (target_snr.h)
};

ShadingOptions shadingFrom(const py::object& shading, const std::optional<std::array<double, 3>>& light,
                           const std::string& lightSpace, const std::string& stepTerm) {
  ShadingOptions s;
  if (py::isinstance<py::bool_>(shading))
    s.enabled = shading.cast<bool>();
  else if (!shading.is_none()) {
    s.enabled = true;
    s.material = materialFrom(shading, "shading");
  }
  if (lightSpace == "world")
    s.light.space = Light::Space::World;
  else if (lightSpace != "camera")
    throw std::invalid_argument("light_space '" + lightSpace + "': must be camera or world");
  if (light) {
    s.light.direction = vec3(*light);
    if (!(glm::length(s.light.direction) > 0.0)) throw std::invalid_argument("light: the direction must not be zero");
  }
  s.stepTerm = parseShadingStepTerm(stepTerm);
  return s;
}

ClipOptions clipFrom(const std::optional<std::array<double, 6>>& box, bool world,
                     const std::vector<std::array<double, 4>>& planes) {
  ClipOptions c;
  if (box) c.box = ClipOptions::Box{{(*box)[0], (*box)[1], (*box)[2]}, {(*box)[3], (*box)[4], (*box)[5]}, world};
  for (const auto& p : planes) c.planes.emplace_back(p[0], p[1], p[2], p[3]);
  checkClip(c);
  return c;
}

RenderOptions optionsFrom(const RenderArgs& a) {
  RenderOptions o;
  o.step = parseStepPolicy(a.policy);
  o.jitter = a.jitter;
  o.engine.skipEmpty = a.skipEmpty;
  o.earlyExitThreshold = a.earlyExit;
  o.engine.integrator = a.precise ? Integrator::Reference : Integrator::Fast;
  o.engine.simd = a.simd;
  o.engine.normals = a.normals;
  o.estimateError = a.estimateError;
  o.engine.sampler = parseSamplerKind(a.sampler);
  o.execution.threads = a.threads;
  o.execution.maxSamples = a.maxSamples;
  o.tfBandwidth = a.tfBandwidth;
  o.shading = shadingFrom(a.shading, a.light, a.lightSpace, a.shadingStep);
  o.clip = clipFrom(a.clipBox, a.clipBoxWorld, a.clipPlanes);
  validate(o);
  return o;
}

py::object parseJson(const std::string& text) { return py::module_::import("json").attr("loads")(text); }

/// A JSON value as the Python object json.loads makes of its text (objects keep their key order;
/// a non-finite number, which the text writes as null, becomes None), without the text.
py::object pyFromJson(const nlohmann::ordered_json& j) {
  switch (j.type()) {
    case nlohmann::ordered_json::value_t::boolean: return py::bool_(j.get<bool>());
    case nlohmann::ordered_json::value_t::number_integer: return py::int_(j.get<std::int64_t>());
    case nlohmann::ordered_json::value_t::number_unsigned: return py::int_(j.get<std::uint64_t>());
    case nlohmann::ordered_json::value_t::number_float: {
      const double x = j.get<double>();
      return std::isfinite(x) ? py::object(py::float_(x)) : py::object(py::none());
    }
    case nlohmann::ordered_json::value_t::string: return py::str(j.get_ref<const std::string&>());
    case nlohmann::ordered_json::value_t::array: {
      py::list out;
      for (const auto& v : j) out.append(pyFromJson(v));
      return py::object(std::move(out));
    }
    case nlohmann::ordered_json::value_t::object: {
      py::dict out;
      for (const auto& [key, v] : j.items()) out[py::str(key)] = pyFromJson(v);
      return py::object(std::move(out));
    }
    default: return py::none();  // null (binary and discarded values are never made here)
  }
}

/// A renderer: the ray caster with its cache of derived data, and the transfer function's name.
struct Renderer {
  Volume volume;
  std::string tfName;
  std::shared_ptr<const RayCaster> caster;
  bool oneDimensional = true;  ///< kraus and pre-integration are 1D constructions
};

Renderer makeRenderer(const Volume& volume, const py::object& tf) {
  if (py::isinstance<TransferFunction>(tf)) {
    const auto& t = tf.cast<const TransferFunction&>();
    return {volume, t.name(), std::make_shared<const RayCaster>(volume, t), true};
  }
  if (py::isinstance<TransferFunction2D>(tf)) {
    const auto& t = tf.cast<const TransferFunction2D&>();
    return {volume, t.name(), std::make_shared<const RayCaster>(volume, t), false};
  }
  throw std::invalid_argument("tf: expected a nyqvol.TransferFunction or TransferFunction2D, got " +
                              std::string(py::str(py::type::of(tf).attr("__name__"))));
}

/// The size a render takes when none is given: the one Camera.orbit framed the camera for (its
/// framed_size attribute), else the CLI's default 512x512.
std::array<int, 2> defaultSize(const py::object& camera) {
  if (py::hasattr(camera, "framed_size")) {
    const auto t = camera.attr("framed_size").cast<std::pair<int, int>>();
    return {t.first, t.second};
  }
  return {512, 512};
}

py::tuple renderWith(const Renderer& r, const Camera& camera, const std::array<int, 2>& size, const RenderArgs& a,
                     const py::object& progress) {
  const auto [w, h] = imageSize(size);
  RenderOptions o = optionsFrom(a);
  std::atomic<bool> cancel{false};
  ProgressRelay relay(progress);
  o.execution.progress = [&cancel, &relay](std::size_t done, std::size_t total) {
    if (cancel) throw Interrupted();
    relay.store(done, total);
  };
  const auto caster = r.caster;
  if (a.targetSnr) {
    checkTargetSnr(*a.targetSnr);
    // The planner's base: the adaptive window, minimum step and bound as given.
    StepPolicyRequest adaptive = a.policy;
    adaptive.sampling = "adaptive";
    o.step = parseStepPolicy(adaptive);
    TargetResult t = interruptible([&] { return renderToTarget(*caster, camera, w, h, o, *a.targetSnr); }, cancel,
                                   [&relay](bool final) { return relay.poll(final, false); });
    nlohmann::ordered_json stats = statsJson(t.result.stats);
    stats["target"] = targetJson(t);
    return py::make_tuple(imageToArray(std::move(t.result.image)), pyFromJson(stats));
  }
  RayCaster::Result result = interruptible([&] { return caster->render(camera, w, h, o); }, cancel,
                                           [&relay](bool final) { return relay.poll(final, false); });
  py::object stats = pyFromJson(statsJson(result.stats));
  return py::make_tuple(imageToArray(std::move(result.image)), stats);
}

/// nyqvol.InputError and the translation of the library's exceptions.
void bindErrors(py::module_& m) {
  static py::exception<InputError> inputError(m, "InputError", PyExc_RuntimeError);
  inputError.doc() = "A file or its contents is wrong: missing, truncated, a bad header, malformed JSON, NaN voxels.";
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const InputError& e) {
      PyErr_SetString(inputError.ptr(), e.what());
    } catch (const Interrupted&) {
      PyErr_SetNone(PyExc_KeyboardInterrupt);
    }
  });
}

/// The Volume class, built from a numpy array and copied back into one.
py::class_<Volume> bindVolumeConstruction(py::module_& m) {
  py::class_<Volume> volume(m, "Volume", R"doc(
An immutable scalar volume.

Volume(array, spacing=(1, 1, 1), origin=(0, 0, 0), name="array", copy=False) builds one from a
C-contiguous 3D numpy array indexed [z, y, x]: x varies fastest in memory, as in the library's
(and the raw files') order, so a[k, j, i] is voxel (i, j, k). spacing and origin are given in
(x, y, z) order, the array's axes reversed. uint8, int8, uint16, int16, uint32, int32, float32 and
float64 are accepted as they are (no astype needed).

uint8, int8, uint16, int16 and float32 arrays are borrowed: the volume keeps a reference to the
array and renders its buffer where it lies, in its own precision, as a memory-mapped raw file's
voxels (no copy; the OpenVDB grid is built only when a sampler, integrator or policy needs it).
The array stays alive as long as the volume (and any Renderer of it) does, even after `del a`.
The volume does not follow later changes: mutating a borrowed array afterwards is undefined
(its value range, and whatever has been derived from it already, keep the old values), and the
array's writeable flag is left as it is. copy=True copies the voxels, as they are, into memory
the volume owns: the safe choice for an array that will change. uint32, int32 and float64 are
converted once to float32 voxels the volume owns (copy makes no difference), as are arrays over
1 GiB into an OpenVDB float grid.
Non-contiguous, non-3D, empty arrays, other dtypes and NaN, infinite or out-of-float32-range
values raise ValueError.
)doc");
  volume
      .def(py::init([](const py::handle& array, std::array<double, 3> spacing, std::array<double, 3> origin,
                       std::string name, bool copy) {
             return volumeFromArray(array, vec3(spacing), vec3(origin), std::move(name), copy);
           }),
           "array"_a, "spacing"_a = std::array<double, 3>{1.0, 1.0, 1.0},
           "origin"_a = std::array<double, 3>{0.0, 0.0, 0.0}, "name"_a = "array", py::kw_only(), "copy"_a = false)
      .def("to_numpy", &volumeToArray,
           "The domain box's values as a new float32 array [z, y, x] (a dense copy, owned by the array).");
  return volume;
}

/// The Volume class's read-only properties (metadata, geometry, storage) and its repr.
void bindVolumeAccessors(py::class_<Volume>& volume) {
  volume.def_property_readonly("name", &Volume::name)
      .def_property_readonly(
          "dims", [](const Volume& v) { return tuple3(v.dims()); }, "Voxels along (x, y, z).")
      .def_property_readonly(
          "shape", [](const Volume& v) { return py::make_tuple(v.dims().z, v.dims().y, v.dims().x); },
          "Voxels along (z, y, x): the shape of to_numpy().")
      .def_property_readonly(
          "spacing", [](const Volume& v) { return tuple3(v.spacing()); }, "World units per voxel, (x, y, z).")
      .def_property_readonly(
          "origin", [](const Volume& v) { return tuple3(v.origin()); }, "World position of voxel (0, 0, 0).")
      .def_property_readonly("index_min", [](const Volume& v) { return tuple3(v.indexMin()); })
      .def_property_readonly("value_range", [](const Volume& v) { return py::make_tuple(v.minValue(), v.maxValue()); })
      .def_property_readonly("memory_bytes", &Volume::memoryBytes)
      .def_property_readonly(
          "mapped", [](const Volume& v) { return v.mapped() && !isBorrowed(v); },
          "Whether the voxels are read through a memory map of the file.")
      .def_property_readonly("borrowed", &isBorrowed,
                             "Whether the voxels are a numpy array's buffer, read where it lies (Volume(array)).")
      .def_property_readonly("source_path", [](const Volume& v) { return v.sourcePath().string(); })
      .def_property_readonly("load_note", &Volume::loadNote)
      .def_property_readonly(
          "world_box",
          [](const Volume& v) {
            const WorldBox b = worldBox(v);
            return py::make_tuple(tuple3(b.lo), tuple3(b.hi));
          },
          "((x0, y0, z0), (x1, y1, z1)): the world bounds of the voxel centres.")
      .def("__repr__", [](const Volume& v) {
        return "nyqvol.Volume('" + v.name() + "', dims=(" + std::to_string(v.dims().x) + ", " +
               std::to_string(v.dims().y) + ", " + std::to_string(v.dims().z) + "))";
      });
}

/// load()'s keywords as the library's LoadOptions, checked in the order the keywords come.
LoadOptions loadOptionsFrom(std::optional<std::string> grid, std::optional<std::array<int, 3>> dims,
                            std::optional<std::string> dtype, std::optional<std::array<double, 3>> spacing,
                            std::optional<std::array<double, 3>> origin, std::optional<int> frame,
                            std::optional<std::string> series, const std::string& map,
                            std::optional<double> memoryBudget, std::optional<int> channel, bool skipBadDicom) {
  LoadOptions o;
  if (map == "always")
    o.map = MapMode::Always;
  else if (map == "never")
    o.map = MapMode::Never;
  else if (map != "auto")
    throw std::invalid_argument("map must be 'auto', 'always' or 'never' (got '" + map + "')");
  if (memoryBudget) {
    if (!(*memoryBudget > 0.0)) throw std::invalid_argument("memory_budget must be a number of bytes > 0");
    o.memoryBudgetBytes = *memoryBudget;
  }
  o.gridName = grid.value_or("");
  if (dims) o.rawDims = glm::ivec3((*dims)[0], (*dims)[1], (*dims)[2]);
  if (dtype) o.rawType = scalarTypeFromString(*dtype);
  if (spacing) o.spacing = vec3(*spacing);
  if (origin) o.origin = vec3(*origin);
  o.frame = frame;
  o.seriesUid = series.value_or("");
  o.channel = channel;
  o.skipBadDicomFiles = skipBadDicom;
  return o;
}

/// load()'s docstring.
constexpr const char* kLoadDoc = R"doc(
Loads a volume file: .vdb (grid: its name), raw (NAME_XxYxZ_TYPE.raw, or dims=(x, y, z) and
dtype="uint8"...), .nrrd/.nhdr, .nii/.nii.gz or .hdr/.img pairs (frame: of a 4D file), .mhd/.mha,
TIFF stacks (channel: of an ImageJ hyperstack), DICOM series (series: the SeriesInstanceUID;
skip_bad_dicom: leave out unreadable files, named in the load note, instead of refusing). spacing and origin (x, y, z) override the file's for raw and TIFF.
map="auto" | "always" | "never": read raw and NRRD voxels through a memory map instead of copying them
("auto": when the in-memory load would exceed memory_budget bytes, default half the memory available).
Raises nyqvol.InputError naming the file and the problem.
)doc";

/// The module's load(): the file read with the GIL released.
void bindVolumeLoading(py::module_& m) {
  m.def(
      "load",
      [](const std::filesystem::path& path, std::optional<std::string> grid, std::optional<std::array<int, 3>> dims,
         std::optional<std::string> dtype, std::optional<std::array<double, 3>> spacing,
         std::optional<std::array<double, 3>> origin, std::optional<int> frame, std::optional<std::string> series,
         const std::string& map, std::optional<double> memoryBudget, std::optional<int> channel, bool skipBadDicom) {
        const LoadOptions o = loadOptionsFrom(std::move(grid), dims, std::move(dtype), spacing, origin, frame,
                                              std::move(series), map, memoryBudget, channel, skipBadDicom);
        py::gil_scoped_release release;
        return loadVolume(path, o);
      },
      "path"_a, "grid"_a = py::none(), "dims"_a = py::none(), "dtype"_a = py::none(), "spacing"_a = py::none(),
      "origin"_a = py::none(), "frame"_a = py::none(), "series"_a = py::none(), "map"_a = "auto",
      "memory_budget"_a = py::none(), "channel"_a = py::none(), "skip_bad_dicom"_a = false, kLoadDoc);
}

/// The module's Volume class and load().
void bindVolume(py::module_& m) {
  py::class_<Volume> volume = bindVolumeConstruction(m);
  bindVolumeAccessors(volume);
  bindVolumeLoading(m);
}

/// TransferFunction(points, domain, name, shading): domain defaults to the points' range (one
/// unit wide when they all sit at one value).
TransferFunction transferFunctionFromPoints(const std::vector<std::tuple<double, std::array<float, 3>, double>>& points,
                                            std::optional<std::array<double, 2>> domain, const std::string& name,
                                            const py::object& shading) {
  std::vector<TfPoint> p;
  for (const auto& [v, c, tau] : points) p.push_back({v, {c[0], c[1], c[2]}, tau});
  if (p.empty()) throw std::invalid_argument("transfer function '" + name + "': needs at least one point");
  std::array<double, 2> d = domain ? *domain : std::array<double, 2>{p.front().value, p.back().value};
  if (!domain && !(d[1] > d[0])) d[1] = d[0] + 1.0;
  TransferFunction tf(std::move(p), d, name);
  return shading.is_none() ? tf : tf.withMaterial(materialFrom(shading, "shading"));
}

/// TransferFunction.load: a file or a preset, refusing a 2D function's JSON.
TransferFunction loadTransferFunction(const std::string& fileOrPreset) {
  const std::filesystem::path path = resolveTransferFunction(fileOrPreset);
  const std::string text = readFile(path);
  if (TransferFunction2D::isTwoDimensional(text))
    throw std::invalid_argument("transfer function '" + path.string() +
                                "' is two-dimensional: load it with nyqvol.TransferFunction2D.load");
  return TransferFunction::parse(text, path.string());
}

/// The TransferFunction class: its constructor, files, presets and JSON.
py::class_<TransferFunction> bindTransferFunctionConstruction(py::module_& m) {
  py::class_<TransferFunction> tfClass(m, "TransferFunction", R"doc(
A 1D transfer function: data value -> colour (linear RGB) and extinction tau per voxel length,
piecewise linear between points sorted by value.

TransferFunction(points=[(value, (r, g, b), tau), ...], domain=None, name="python", shading=None):
domain (lo, hi) defaults to the points' range; shading is a material for gradient shading (True
for the defaults, or a dict of ambient, diffuse, specular, shininess).
)doc");
  tfClass
      .def(py::init([](const std::vector<std::tuple<double, std::array<float, 3>, double>>& points,
                       std::optional<std::array<double, 2>> domain, std::string name, const py::object& shading) {
             return transferFunctionFromPoints(points, domain, name, shading);
           }),
           "points"_a, "domain"_a = py::none(), "name"_a = "python", "shading"_a = py::none())
      .def_static(
          "load", [](const std::string& fileOrPreset) { return loadTransferFunction(fileOrPreset); },
          "file_or_preset"_a, "A transfer-function JSON file, or a preset's name (TransferFunction.presets()).")
      .def_static(
          "from_json",
          [](const std::string& text, const std::string& name) { return TransferFunction::parse(text, name); },
          "text"_a, "name"_a = "python")
      .def_static("presets", &transferFunctionPresets)
      .def("to_json", &TransferFunction::toJson);
  return tfClass;
}

/// The TransferFunction class's evaluation (bandwidth, a call at a value), properties and repr.
void bindTransferFunctionAccessors(py::class_<TransferFunction>& tfClass) {
  tfClass
      .def(
          "bandwidth", [](const TransferFunction& tf) { return transferFunctionBandwidth(tf); },
          "v_g: the essential bandwidth, cycles per data unit (paper eq. 13's v_g).")
      .def(
          "__call__",
          [](const TransferFunction& tf, double v) {
            const TfSampleD s = tf.evaluateDouble(v);
            return py::make_tuple(py::make_tuple(s.color.x, s.color.y, s.color.z), s.extinction);
          },
          "value"_a, "((r, g, b), tau) at a data value.")
      .def_property_readonly(
          "points",
          [](const TransferFunction& tf) {
            py::list l;
            for (const TfPoint& p : tf.points())
              l.append(py::make_tuple(p.value, py::make_tuple(p.color.x, p.color.y, p.color.z), p.extinction));
            return l;
          })
      .def_property_readonly("domain",
                             [](const TransferFunction& tf) { return py::make_tuple(tf.domain()[0], tf.domain()[1]); })
      .def_property_readonly("name", &TransferFunction::name)
      .def_property_readonly("shading",
                             [](const TransferFunction& tf) -> py::object {
                               if (!tf.material()) return py::none();
                               const Material& mt = *tf.material();
                               return py::dict("ambient"_a = mt.ambient, "diffuse"_a = mt.diffuse,
                                               "specular"_a = mt.specular, "shininess"_a = mt.shininess);
                             })
      .def("__repr__", [](const TransferFunction& tf) {
        return "nyqvol.TransferFunction('" + tf.name() + "', " + std::to_string(tf.points().size()) + " points)";
      });
}

/// The TransferFunction2D class.
void bindTransferFunction2D(py::module_& m) {
  py::class_<TransferFunction2D>(m, "TransferFunction2D", R"doc(
A 2D transfer function over (value, |grad f|) (paper §3.5), from its JSON (docs/conventions.md):
TransferFunction2D.load(path), TransferFunction2D.from_json(text) or TransferFunction2D(dict).
)doc")
      .def(py::init([](const py::dict& spec, const std::string& name) {
             return TransferFunction2D::parse(
                 py::str(py::module_::import("json").attr("dumps")(spec)).cast<std::string>(), name);
           }),
           "spec"_a, "name"_a = "python")
      .def_static("load", &TransferFunction2D::load, "path"_a)
      .def_static("from_json", &TransferFunction2D::parse, "text"_a, "name"_a = "python")
      .def(
          "bandwidth",
          [](const TransferFunction2D& tf) {
            const auto b = tf.axisBandwidths();
            return py::make_tuple(b[0], b[1]);
          },
          "(v along the value axis, v along the gradient axis), cycles per data unit.")
      .def(
          "__call__",
          [](const TransferFunction2D& tf, double v, double g) {
            const TfSample s = tf.evaluateExact(v, g);
            return py::make_tuple(py::make_tuple(s.color.x, s.color.y, s.color.z), s.extinction);
          },
          "value"_a, "gradient"_a)
      .def_property_readonly("name", &TransferFunction2D::name);
}

/// The module's TransferFunction and TransferFunction2D.
void bindTransferFunctions(py::module_& m) {
  py::class_<TransferFunction> tfClass = bindTransferFunctionConstruction(m);
  bindTransferFunctionAccessors(tfClass);
  bindTransferFunction2D(m);
}

/// The module's Camera.
void bindCamera(py::module_& m) {
  py::class_<Camera>(m, "Camera", "A pinhole (perspective) or orthographic camera in world space.", py::dynamic_attr())
      .def_static(
          "orbit",
          [](const Volume& volume, double azimuth, double elevation, const std::string& up, double fov,
             const std::string& projection, std::array<int, 2> size) {
            const auto [w, h] = imageSize(size);
            Projection p;
            if (projection == "perspective")
              p = Projection::Perspective;
            else if (projection == "orthographic")
              p = Projection::Orthographic;
            else
              throw std::invalid_argument("projection '" + projection + "': must be perspective or orthographic");
            glm::dvec3 axis;
            try {
              axis = parseSignedAxis(up);
            } catch (const std::invalid_argument& e) {
              throw std::invalid_argument(std::string("up ") + e.what());
            }
            // The size it frames for is the size a render of it takes by default (Renderer.render).
            py::object camera =
                py::cast(Camera::orbit(volume, azimuth, elevation, double(w) / double(h), p, fov, axis));
            camera.attr("framed_size") = py::make_tuple(w, h);
            return camera;
          },
          "volume"_a, "azimuth"_a = 30.0, "elevation"_a = 20.0, "up"_a = "+y", "fov"_a = 30.0,
          "projection"_a = "perspective", "size"_a = std::array<int, 2>{512, 512},
          "The CLI's --view orbit: a camera on a sphere around the volume framing it for an image of `size` (width, "
          "height).")
      .def_static(
          "look_at",
          [](std::array<double, 3> eye, std::array<double, 3> target, std::array<double, 3> up, double fov) {
            return Camera::perspective(vec3(eye), vec3(target), vec3(up), fov);
          },
          "eye"_a, "target"_a, "up"_a = std::array<double, 3>{0.0, 1.0, 0.0}, "fov"_a = 30.0, "A perspective camera.")
      .def_static(
          "orthographic",
          [](std::array<double, 3> eye, std::array<double, 3> target, std::array<double, 3> up, double height) {
            return Camera::orthographic(vec3(eye), vec3(target), vec3(up), height);
          },
          "eye"_a, "target"_a, "up"_a = std::array<double, 3>{0.0, 1.0, 0.0}, "height"_a = 1.0)
      .def_static("load", &Camera::load, "path"_a, "A camera JSON file (docs/conventions.md).")
      .def_static("from_json", &Camera::parse, "text"_a, "name"_a = "python")
      .def("to_json", &Camera::toJson)
      .def_property_readonly("eye", [](const Camera& c) { return tuple3(c.eye()); })
      .def_property_readonly("target", [](const Camera& c) { return tuple3(c.target()); })
      .def(
          "ray",
          [](const Camera& c, double x, double y, std::array<int, 2> size) {
            const auto [w, h] = imageSize(size);
            const Ray r = c.ray(x, y, w, h);
            return py::make_tuple(tuple3(r.origin), tuple3(r.direction));
          },
          "x"_a, "y"_a, "size"_a, "(origin, direction) of the ray through image position (x, y) in pixels.");
}

/// Renderer.render's docstring.
constexpr const char* kRenderDoc = R"doc(
Renders an image; returns (image, stats).

size: (width, height); None is the size Camera.orbit framed the camera for, else (512, 512).

image: float32 array (height, width, 4), premultiplied linear RGBA, row 0 at the top; not a copy
(its base is a capsule that owns the renderer's buffer). stats: a dict with the keys of
`nyqvol render --stats`'s "stats" object. The GIL is released while rendering; Ctrl-C stops the
render at its next image tile and raises KeyboardInterrupt.

sampling: "uniform" or "preintegrated" (at `step` voxels), "global", "kraus" or "adaptive" (at
oversampling q = `oversample`; adaptive with max-filter window `window` voxels and `bound`
"composite" or "paper", and `adaptive_refine` the refinements of its per-cell steps: "auto"
(what measured best, docs/theory.md), "none" or a comma list of "cell-band", "pow2", "amplitude",
"balance", "transmittance", each optionally "no-"); min_step clamps the Nyquist policies' steps. precise: the double
reference integrator. shading: None (as the transfer function says), True, False, or a material
dict; light: a direction (x, y, z) towards the light in `light_space` "camera" (x right, y up,
z towards the viewer) or "world"; None is the headlight. shading_step: how shading enters the
global and adaptive steps, "off" (the default), "median" (each macro-cell's opacity-weighted median
normal turn rate) or "max" (its largest). clip_box: (x0, y0, z0, x1, y1, z1) in
voxels (world units with clip_box_world); clip_planes: (a, b, c, d) keeping a x + b y + c z + d >= 0.
simd: ray packets on the fast uniform and adaptive marches, "auto" (the widest kernel this CPU runs), "off", or
one of nyqvol.simd_kernels(); the image is the same bit for bit. normals: the fast path's shading
normals, "auto" (precomputed for domains up to 64 Mi voxels), "central" or "precomputed".
estimate_error: also render pilots at half and twice the step and report stats["estimated_snr_db"].
target_snr: a target SNR in dB (above 0, at most 80): the uniform step, global or adaptive q predicted
to reach it in the least work is chosen from reduced-resolution pilots and rendered (sampling, step
and oversample are then not read; window, min_step and bound are); stats["target"] holds the plan,
its estimate and the passes (docs/quality.md).
Bad parameters raise ValueError, work over max_samples too (before anything is rendered).
progress: a callable given (tiles done, tiles in all), from the calling thread, at most every
50 ms and once at the end; if it raises, the render stops and the exception propagates.
)doc";

/// Renderer.render's policy keywords as a request, by field (a field it does not take keeps its
/// default).
StepPolicyRequest policyRequest(const std::string& sampling, double step, double oversample, int window, double minStep,
                                const std::string& bound, const std::string& refine, int tableResolution,
                                double tableOversample) {
  StepPolicyRequest policy;
  policy.sampling = sampling;
  policy.stepVoxels = step;
  policy.oversampling = oversample;
  policy.windowVoxels = window;
  policy.minStepVoxels = minStep;
  policy.adaptiveBound = bound;
  policy.adaptiveRefinements = refine;
  policy.tableResolution = tableResolution;
  policy.tableOversampling = tableOversample;
  return policy;
}

/// The module's Renderer.
void bindRenderer(py::module_& m) {
  const RenderArgs d;
  py::class_<Renderer>(m, "Renderer", R"doc(
Renderer(volume, tf): renders one volume with one transfer function, keeping what it derives
(dense copy, gradient and max-filtered grids, macro-cells, tables) for later renders.
)doc")
      .def(py::init(&makeRenderer), "volume"_a, "tf"_a)
      .def(
          "render",
          [](const Renderer& r, const py::object& cameraObject, std::optional<std::array<int, 2>> size,
             const std::string& sampling, double step, double oversample, int window, double minStep,
             const std::string& bound, const std::string& refine, bool jitter, bool skipEmpty, double earlyExit,
             bool precise, const std::string& sampler, int threads, double maxSamples,
             std::optional<double> tfBandwidth, const py::object& shading, std::optional<std::array<double, 3>> light,
             const std::string& lightSpace, const std::string& shadingStep, int tableResolution, double tableOversample,
             std::optional<std::array<double, 6>> clipBox, bool clipBoxWorld,
             const std::vector<std::array<double, 4>>& clipPlanes, const std::string& simd, const std::string& normals,
             bool estimateError, std::optional<double> targetSnr, const py::object& progress) {
            const StepPolicyRequest policy = policyRequest(sampling, step, oversample, window, minStep, bound, refine,
                                                           tableResolution, tableOversample);
            const RenderArgs a{policy,       jitter,      skipEmpty, earlyExit, precise,       sampler,     threads,
                               maxSamples,   tfBandwidth, shading,   light,     lightSpace,    shadingStep, clipBox,
                               clipBoxWorld, clipPlanes,  simd,      normals,   estimateError, targetSnr};
            return renderWith(r, cameraObject.cast<const Camera&>(), size ? *size : defaultSize(cameraObject), a,
                              progress);
          },
          "camera"_a, py::kw_only(), "size"_a = py::none(), "sampling"_a = d.policy.sampling,
          "step"_a = d.policy.stepVoxels, "oversample"_a = d.policy.oversampling, "window"_a = d.policy.windowVoxels,
          "min_step"_a = d.policy.minStepVoxels, "bound"_a = d.policy.adaptiveBound,
          "adaptive_refine"_a = d.policy.adaptiveRefinements, "jitter"_a = d.jitter, "skip_empty"_a = d.skipEmpty,
          "early_exit"_a = d.earlyExit, "precise"_a = d.precise, "sampler"_a = d.sampler, "threads"_a = d.threads,
          "max_samples"_a = d.maxSamples, "tf_bandwidth"_a = py::none(), "shading"_a = py::none(),
          "light"_a = py::none(), "light_space"_a = d.lightSpace, "shading_step"_a = d.shadingStep,
          "table_resolution"_a = d.policy.tableResolution, "table_oversample"_a = d.policy.tableOversampling,
          "clip_box"_a = py::none(), "clip_box_world"_a = false, "clip_planes"_a = std::vector<std::array<double, 4>>{},
          "simd"_a = d.simd, "normals"_a = d.normals, "estimate_error"_a = d.estimateError, "target_snr"_a = py::none(),
          "progress"_a = py::none(), kRenderDoc)
      .def(
          "sample_bound",
          [](const Renderer& r, const Camera& camera, std::array<int, 2> size, const std::string& sampling, double step,
             double oversample, int window) {
            const auto [w, h] = imageSize(size);
            RenderArgs a;
            a.policy.sampling = sampling;
            a.policy.stepVoxels = step;
            a.policy.oversampling = oversample;
            a.policy.windowVoxels = window;
            const RenderOptions o = optionsFrom(a);
            py::gil_scoped_release release;
            return r.caster->sampleBound(camera, w, h, o);
          },
          "camera"_a, py::kw_only(), "size"_a = std::array<int, 2>{512, 512}, "sampling"_a = d.policy.sampling,
          "step"_a = d.policy.stepVoxels, "oversample"_a = d.policy.oversampling, "window"_a = d.policy.windowVoxels,
          "An upper bound on the samples render() would take with these settings.")
      .def_property_readonly("volume", [](const Renderer& r) { return r.volume; });
}

/// The module's info().
void bindInfo(py::module_& m) {
  m.def(
      "info",
      [](const Volume& volume, const py::object& tf, double oversample, int window, double minStep,
         std::optional<double> tfBandwidth) {
        py::dict out = parseJson(volumeInfoJson(volume));
        if (!tf.is_none()) {
          if (!py::isinstance<TransferFunction>(tf))
            throw std::invalid_argument(
                "info: tf must be a nyqvol.TransferFunction (the estimates are for 1D functions)");
          const auto& t = tf.cast<const TransferFunction&>();
          std::string nyquist;
          {
            py::gil_scoped_release release;
            const SamplingSummary s = summarizeSampling(RayCaster(volume, t), oversample, window, minStep, tfBandwidth);
            nyquist = samplingSummaryJson({t.name(), oversample, window, minStep}, s);
          }
          out["nyquist"] = parseJson(nyquist);
        }
        return out;
      },
      "volume"_a, "tf"_a = py::none(), py::kw_only(), "oversample"_a = kDefaultOversampling,
      "window"_a = kDefaultWindowVoxels, "min_step"_a = kDefaultMinStepVoxels, "tf_bandwidth"_a = py::none(),
      R"doc(
`nyqvol info --json` as a dict: the volume's metadata and, with a transfer function, the Nyquist
estimates under "nyquist" (v_g, max|f'|, v_h = v_g max|f'| (eq. 13), the global, kraus and
adaptive steps and samples per ray, the composite bound's cells).
)doc");
}

/// Runs the comparison's renders with the GIL released, relaying (render index, renders in all,
/// what) to `progress`; Ctrl-C or a raising callback stops it as the next render starts.
Comparison runSweep(const Renderer& r, const Camera& camera, int w, int h, const SweepConfig& config,
                    const py::object& progress) {
  std::atomic<bool> cancel{false};
  ProgressRelay relay(progress);
  const auto caster = r.caster;
  return interruptible(
      [&] {
        return runComparison(*caster, camera, w, h, config,
                             [&cancel, &relay](std::size_t i, std::size_t n, const std::string& what) {
                               if (cancel) throw Interrupted();
                               relay.store(i, n, what);
                             });
      },
      cancel, [&relay](bool final) { return final || relay.poll(false, true); });
}

/// The sweep's runs as dicts, after writing the HTML report when asked; warns when the ground
/// truth is not good enough.
py::list comparisonRuns(const Comparison& c, const ReportInfo& info, const std::optional<std::filesystem::path>& report,
                        bool overwrite) {
  if (report) {
    py::gil_scoped_release release;
    writeReport(c, info, *report, overwrite);
  }
  py::dict results = parseJson(resultsJson(c, info));
  if (!results["truth"]["good_enough"].cast<bool>())
    PyErr_WarnEx(PyExc_RuntimeWarning,
                 "nyqvol.compare: the ground truth is not 10 dB better than the best sweep run; its SNRs "
                 "rank poorly (lower truth_step or raise refinements)",
                 1);
  return py::list(results["runs"]);
}

/// The module's compare().
void bindCompare(py::module_& m) {
  m.def(
      "compare",
      [](const Volume& volume, const py::object& tf, const Camera& camera, std::array<int, 2> size,
         std::vector<double> steps, std::vector<double> oversample, std::vector<int> windows,
         std::vector<double> preintegratedSteps, double truthStep, int refinements, bool globalNyquist, bool kraus,
         bool paper, bool jitter, bool precise, const py::object& shading, int threads, double maxSamples,
         std::optional<std::filesystem::path> report, bool overwrite, const py::object& progress) {
        const auto [w, h] = imageSize(size);
        const Renderer r = makeRenderer(volume, tf);
        SweepConfig config;
        config.uniformSteps = std::move(steps);
        config.oversampling = std::move(oversample);
        config.windows = std::move(windows);
        config.preintegratedSteps = std::move(preintegratedSteps);
        config.truthStepVoxels = truthStep;
        config.maxTruthRefinements = refinements;
        config.global = globalNyquist;
        config.kraus = kraus && r.oneDimensional;
        if (!r.oneDimensional) config.preintegratedSteps.clear();
        config.paperAdaptive = paper;
        config.jitter = jitter;
        config.integrator = precise ? Integrator::Reference : Integrator::Fast;
        config.shading = shadingFrom(shading, std::nullopt, "camera", "median");
        config.threads = threads;
        config.maxSamples = maxSamples;
        const Comparison c = runSweep(r, camera, w, h, config, progress);
        const ReportInfo info{volume.sourcePath().string(), r.tfName, camera, "python: nyqvol.compare", w, h};
        return comparisonRuns(c, info, report, overwrite);
      },
      "volume"_a, "tf"_a, "camera"_a, py::kw_only(), "size"_a = std::array<int, 2>{128, 128},
      "steps"_a = SweepConfig{}.uniformSteps, "oversample"_a = SweepConfig{}.oversampling,
      "windows"_a = SweepConfig{}.windows, "preintegrated_steps"_a = SweepConfig{}.preintegratedSteps,
      "truth_step"_a = SweepConfig{}.truthStepVoxels, "refinements"_a = SweepConfig{}.maxTruthRefinements,
      "global_nyquist"_a = true, "kraus"_a = true, "paper"_a = true, "jitter"_a = false, "precise"_a = false,
      "shading"_a = py::none(), "threads"_a = 0, "max_samples"_a = kDefaultMaxSamples, "report"_a = py::none(),
      "overwrite"_a = false, "progress"_a = py::none(),
      R"doc(
`nyqvol compare`: renders a fine-step ground truth (refined until it is 10 dB better than the
best run) and a sweep of uniform, global, kraus, adaptive (composite and paper bounds) and
pre-integrated renders, and returns the sweep as a list of dicts (the "runs" of the report's
results.json: mode, label, step_voxels, samples, samples_nonzero, seconds, snr_db, psnr_db, ...,
stats). report: a folder to write the HTML report into (new or empty; overwrite=True replaces an
earlier report). Warns (RuntimeWarning) when the truth is not good enough. progress: a callable
given (render index, renders in all, what), from the calling thread, as each render starts
(polled every 50 ms, so a quick render may be skipped); if it raises, the comparison stops there.
)doc");
}

/// The module's simd_kernels(), snr() and the image files.
void bindImages(py::module_& m) {
  m.def("simd_kernels", &simdKernels,
        "The ray-packet kernels this build runs on this CPU, widest first (render's simd=\"auto\" takes the first).");
  m.def(
      "snr",
      [](const py::handle& truth, const py::handle& test) {
        const Image a = imageFromArray(truth, "truth"), b = imageFromArray(test, "test");
        return paperSnr(a, b);
      },
      "truth"_a, "test"_a, R"doc(
The paper's SNR in dB of `test` against `truth` (docs/conventions.md, "SNR"): both float arrays
(height, width, 4) (or 3 channels, alpha 1) of the same size; infinite when they are equal.
)doc");

  m.def(
      "read_image",
      [](const std::filesystem::path& path) {
        Image image;
        {
          py::gil_scoped_release release;
          image = readImage(path);
        }
        return imageToArray(std::move(image));
      },
      "path"_a,
      "An image file (.exr, .tif, .png, ...) as float32 (height, width, 4), as the CLI writes and reads them.");
  m.def(
      "write_image",
      [](const std::filesystem::path& path, const py::handle& array) {
        const Image image = imageFromArray(array, "image");
        py::gil_scoped_release release;
        writeImage(image, path);
      },
      "path"_a, "image"_a, R"doc(
Writes a premultiplied linear RGBA float array (height, width, 4) as the CLI does: .exr and .tif
keep the floats exactly; .png and .jpg are 8-bit sRGB (PNG with unassociated alpha).
)doc");

  m.attr("DEFAULT_MAX_SAMPLES") = kDefaultMaxSamples;
  m.attr("__version__") = NYQVOL_VERSION;
}

}  // namespace

PYBIND11_MODULE(_nyqvol, m) {
  m.doc() = "nyqvol: Nyquist-aware volume ray casting (Bergner et al. 2006) from numpy";
  bindErrors(m);
  bindVolume(m);
  bindTransferFunctions(m);
  bindCamera(m);
  bindRenderer(m);
  bindInfo(m);
  bindCompare(m);
  bindImages(m);
}
