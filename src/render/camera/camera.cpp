#include <nyqvol/core/io.h>
#include <nyqvol/data/volume.h>
#include <nyqvol/render/camera.h>

#include <nlohmann/json.hpp>

#include "core/json_fields.h"
#include "render/camera/camera_json.h"

#include <glm/gtc/constants.hpp>

#include <algorithm>
#include <charconv>
#include <cmath>

namespace nyqvol {

namespace fs = std::filesystem;
using Json = nlohmann::json;

namespace {

/// |normalize(up) x forward| below this means up gives no usable sideways direction.
constexpr double kParallelTolerance = 1e-9;
/// Margin around the bounding sphere in orbit(), so the volume does not touch the image border.
constexpr double kOrbitMargin = 1.05;
/// Orthographic orbit cameras sit this many radii from the centre: outside the box, which keeps
/// the whole volume in front of the image plane.
constexpr double kOrthoDistanceRadii = 3.0;
/// Below this |cos(elevation)| the +y up vector is too close to the view direction, so orbit()
/// switches to +z (about 0.06 degrees from the pole).
constexpr double kPoleCosine = 1e-3;

std::string formatNumber(double x) {
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof buf, x);
  return std::string(buf, r.ptr);
}

std::string formatVec(const glm::dvec3& v) {
  return "[" + formatNumber(v.x) + ", " + formatNumber(v.y) + ", " + formatNumber(v.z) + "]";
}

bool isFinite(const glm::dvec3& v) { return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z); }

/// What is wrong with these parameters, or an empty string; shared by the factories (which
/// throw "camera: ...") and parse() (which names the file).
std::string problem(Projection projection, const glm::dvec3& eye, const glm::dvec3& target, const glm::dvec3& up,
                    double fovYDeg, double height) {
  if (!isFinite(eye)) return "eye " + formatVec(eye) + " must be finite";
  if (!isFinite(target)) return "target " + formatVec(target) + " must be finite";
  if (!isFinite(up)) return "up " + formatVec(up) + " must be finite";
  const glm::dvec3 view = target - eye;
  const double scale = std::max({1.0, glm::length(eye), glm::length(target)});
  // Relative test: far from the origin, a tiny difference is rounding, not a direction.
  if (!(glm::length(view) > 1e-12 * scale)) return "eye " + formatVec(eye) + " equals target (no view direction)";
  if (!(glm::length(up) > 0.0)) return "up " + formatVec(up) + " must not be zero";
  const glm::dvec3 forward = glm::normalize(view);
  if (glm::length(glm::cross(glm::normalize(up), forward)) < kParallelTolerance)
    return "up " + formatVec(up) + " is parallel to the view direction " + formatVec(forward);
  if (projection == Projection::Perspective) {
    if (!(fovYDeg > 0.0 && fovYDeg < 180.0)) return "fov_y_deg " + formatNumber(fovYDeg) + " must be in (0, 180)";
  } else if (!(height > 0.0) || !std::isfinite(height)) {
    return "height " + formatNumber(height) + " must be finite and > 0";
  }
  return {};
}

std::string prefix(const std::string& name) { return "camera '" + name + "': "; }

glm::dvec3 requireVec3(const Json& j, const char* key, const std::string& name) {
  const auto it = j.find(key);
  if (it == j.end()) throw InputError(prefix(name) + "missing field '" + key + "'");
  if (!it->is_array() || it->size() != 3 ||
      !std::all_of(it->begin(), it->end(), [](const Json& c) { return c.is_number(); }))
    throw InputError(prefix(name) + "'" + key + "' must be an array of 3 numbers [x,y,z]");
  return {(*it)[0].get<double>(), (*it)[1].get<double>(), (*it)[2].get<double>()};
}

double requireNumber(const Json& j, const char* key, const std::string& name) {
  const auto it = j.find(key);
  if (it == j.end()) throw InputError(prefix(name) + "missing field '" + key + "'");
  if (!it->is_number()) throw InputError(prefix(name) + "'" + key + "' must be a number");
  return it->get<double>();
}

/// "clip_box": {"lo": [x,y,z], "hi": [x,y,z], "space": "index"|"world"} and "clip_planes":
/// [[a,b,c,d], ...] of a camera file.
ClipOptions parseClip(const Json& j, const std::string& name) {
  ClipOptions clip;
  if (const auto it = j.find("clip_box"); it != j.end()) {
    if (!it->is_object()) throw InputError(prefix(name) + "'clip_box' must be an object {\"lo\", \"hi\", \"space\"}");
    if (const std::string p = detail::unknownField(*it, {"lo", "hi", "space"}); !p.empty())
      throw InputError(prefix(name) + "clip_box: " + p);
    ClipOptions::Box box;
    box.lo = requireVec3(*it, "lo", name);
    box.hi = requireVec3(*it, "hi", name);
    if (const auto s = it->find("space"); s != it->end()) {
      if (!s->is_string() || (*s != "index" && *s != "world"))
        throw InputError(prefix(name) + "clip_box 'space' must be \"index\" or \"world\"");
      box.world = *s == "world";
    }
    clip.box = box;
  }
  if (const auto it = j.find("clip_planes"); it != j.end()) {
    if (!it->is_array()) throw InputError(prefix(name) + "'clip_planes' must be an array of [a,b,c,d]");
    if (it->size() > kMaxClipPlanes)
      throw InputError(prefix(name) + "'clip_planes' holds " + std::to_string(it->size()) + " planes; at most " +
                       std::to_string(kMaxClipPlanes));
    for (const Json& p : *it) {
      if (!p.is_array() || p.size() != 4 ||
          !std::all_of(p.begin(), p.end(), [](const Json& c) { return c.is_number(); }))
        throw InputError(prefix(name) + "each of 'clip_planes' must be an array of 4 numbers [a,b,c,d]");
      clip.planes.emplace_back(p[0].get<double>(), p[1].get<double>(), p[2].get<double>(), p[3].get<double>());
    }
  }
  return clip;
}

}  // namespace

void checkClip(const ClipOptions& clip) {
  if (clip.planes.size() > kMaxClipPlanes)
    throw std::invalid_argument(std::to_string(clip.planes.size()) + " clip planes: at most " +
                                std::to_string(kMaxClipPlanes));
  for (const glm::dvec4& p : clip.planes)
    if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z) || !std::isfinite(p.w) ||
        !(glm::length(glm::dvec3(p)) > 0.0))
      throw std::invalid_argument("clip plane: a, b, c, d must be finite and (a, b, c) not zero");
  if (const auto& b = clip.box) {
    for (int a = 0; a < 3; ++a) {
      if (!std::isfinite(b->lo[a]) || !std::isfinite(b->hi[a]))
        throw std::invalid_argument("clip box: its corners must be finite");
      else if (b->lo[a] > b->hi[a])  // a swapped pair is a mistake to report, not to guess at
        throw std::invalid_argument("clip box: its low corner must not exceed its high corner (axis " +
                                    std::string(1, "xyz"[a]) + ": " + formatNumber(b->lo[a]) + " > " +
                                    formatNumber(b->hi[a]) + "); give lo,lo,lo,hi,hi,hi");
    }
  }
}

Camera Camera::withClip(ClipOptions clip) const {
  checkClip(clip);
  Camera copy = *this;
  copy.mClip = std::move(clip);
  return copy;
}

Camera::Camera(Projection projection, glm::dvec3 eye, glm::dvec3 target, glm::dvec3 up, double fovYDeg, double height)
    : mProjection(projection), mEye(eye), mTarget(target), mUp(up), mFovYDeg(fovYDeg), mHeight(height) {
  if (const std::string p = problem(projection, eye, target, up, fovYDeg, height); !p.empty())
    throw std::invalid_argument("camera: " + p);
  mForward = glm::normalize(target - eye);
  mRight = glm::normalize(glm::cross(mForward, up));
  mTrueUp = glm::cross(mRight, mForward);
  mTanHalfFov = std::tan(0.5 * glm::radians(mFovYDeg));
}

Camera Camera::perspective(glm::dvec3 eye, glm::dvec3 target, glm::dvec3 up, double fovYDeg) {
  return Camera(Projection::Perspective, eye, target, up, fovYDeg, 0.0);
}

Camera Camera::orthographic(glm::dvec3 eye, glm::dvec3 target, glm::dvec3 up, double height) {
  return Camera(Projection::Orthographic, eye, target, up, 0.0, height);
}

Camera Camera::parse(std::string_view jsonText, const std::string& sourceName) {
  Json j;
  try {
    j = Json::parse(jsonText.begin(), jsonText.end());
  } catch (const Json::exception& e) {
    throw InputError(prefix(sourceName) + "malformed JSON: " + e.what());
  }
  if (!j.is_object()) throw InputError(prefix(sourceName) + "must be a JSON object");
  if (const std::string problem = detail::unknownField(
          j, {"description", "projection", "eye", "target", "up", "fov_y_deg", "height", "clip_box", "clip_planes"});
      !problem.empty())
    throw InputError(prefix(sourceName) + problem);

  Projection projection = Projection::Perspective;
  if (const auto it = j.find("projection"); it != j.end()) {
    if (!it->is_string())
      throw InputError(prefix(sourceName) + "'projection' must be \"perspective\" or \"orthographic\"");
    const std::string p = it->get<std::string>();
    if (p == "orthographic")
      projection = Projection::Orthographic;
    else if (p != "perspective")
      throw InputError(prefix(sourceName) + "projection '" + p + "' must be perspective or orthographic");
  }
  const glm::dvec3 eye = requireVec3(j, "eye", sourceName);
  const glm::dvec3 target = requireVec3(j, "target", sourceName);
  const glm::dvec3 up = j.contains("up") ? requireVec3(j, "up", sourceName) : glm::dvec3(0.0, 1.0, 0.0);
  double fov = 0.0;
  double height = 0.0;
  // The other projection's field would be ignored: refused, like an unknown one.
  if (projection == Projection::Perspective) {
    if (j.contains("height"))
      throw InputError(prefix(sourceName) + "'height' is for orthographic cameras (perspective ones take 'fov_y_deg')");
    fov = j.contains("fov_y_deg") ? requireNumber(j, "fov_y_deg", sourceName) : 30.0;
  } else {
    if (j.contains("fov_y_deg"))
      throw InputError(prefix(sourceName) + "'fov_y_deg' is for perspective cameras (orthographic ones take 'height')");
    height = requireNumber(j, "height", sourceName);
  }

  if (const std::string p = problem(projection, eye, target, up, fov, height); !p.empty())
    throw std::invalid_argument(prefix(sourceName) + p);
  const ClipOptions clip = parseClip(j, sourceName);
  try {
    return Camera(projection, eye, target, up, fov, height).withClip(clip);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(prefix(sourceName) + e.what());
  }
}

Camera Camera::load(const fs::path& path) { return parse(readFile(path), path.string()); }

Camera Camera::orbit(const Volume& volume, double azimuthDeg, double elevationDeg, double aspect, Projection projection,
                     double fovYDeg, glm::dvec3 upAxis) {
  const WorldBox box = worldBox(volume);
  return orbit(box.lo, box.hi, azimuthDeg, elevationDeg, aspect, projection, fovYDeg, upAxis);
}

glm::dvec3 parseSignedAxis(std::string_view name) {
  static const char* const kNames[] = {"+x", "+y", "+z", "-x", "-y", "-z"};
  for (int i = 0; i < 6; ++i)
    if (name == kNames[i] || (i < 3 && name == kNames[i] + 1)) {
      glm::dvec3 axis(0.0);
      axis[i % 3] = i < 3 ? 1.0 : -1.0;
      return axis;
    }
  throw std::invalid_argument("'" + std::string(name) + "': must be one of +x +y +z -x -y -z");
}

Camera Camera::orbit(glm::dvec3 boxMin, glm::dvec3 boxMax, double azimuthDeg, double elevationDeg, double aspect,
                     Projection projection, double fovYDeg, glm::dvec3 upAxis) {
  if (!isFinite(boxMin) || !isFinite(boxMax) || glm::any(glm::lessThan(boxMax, boxMin)))
    throw std::invalid_argument("camera orbit: box " + formatVec(boxMin) + " - " + formatVec(boxMax) +
                                " must be finite with min <= max");
  if (!(aspect > 0.0) || !std::isfinite(aspect))
    throw std::invalid_argument("camera orbit: aspect " + formatNumber(aspect) + " must be finite and > 0");
  if (!std::isfinite(azimuthDeg) || !std::isfinite(elevationDeg))
    throw std::invalid_argument("camera orbit: azimuth " + formatNumber(azimuthDeg) + " and elevation " +
                                formatNumber(elevationDeg) + " must be finite");
  if (projection == Projection::Perspective && !(fovYDeg > 0.0 && fovYDeg < 180.0))
    throw std::invalid_argument("camera orbit: fov_y_deg " + formatNumber(fovYDeg) + " must be in (0, 180)");

  const glm::dvec3 centre = 0.5 * (boxMin + boxMax);
  const double radius = 0.5 * glm::length(boxMax - boxMin);
  if (!(radius > 0.0))
    throw std::invalid_argument("camera orbit: box " + formatVec(boxMin) + " - " + formatVec(boxMax) +
                                " has zero size");
  int axis = -1;
  for (int a = 0; a < 3; ++a)
    if (std::abs(upAxis[a]) == 1.0 && upAxis[(a + 1) % 3] == 0.0 && upAxis[(a + 2) % 3] == 0.0) axis = a;
  if (axis < 0)
    throw std::invalid_argument("camera orbit: up axis " + formatVec(upAxis) +
                                " must be a signed unit axis such as [0,0,1]");
  // Frame: u = up axis, a = the next axis in cyclic order (azimuth 0), b = u x a (azimuth 90).
  glm::dvec3 front(0.0);
  front[(axis + 1) % 3] = 1.0;
  const glm::dvec3 side = glm::cross(upAxis, front);
  const double az = glm::radians(azimuthDeg);
  const double el = glm::radians(elevationDeg);
  const glm::dvec3 dir = std::cos(el) * (std::sin(az) * side + std::cos(az) * front) + std::sin(el) * upAxis;
  const glm::dvec3 up = std::abs(std::cos(el)) < kPoleCosine ? front : upAxis;

  if (projection == Projection::Orthographic) {
    double height = 2.0 * radius * kOrbitMargin;
    if (aspect < 1.0) height /= aspect;  // the width, not the height, must hold the sphere
    return orthographic(centre + dir * (radius * kOrthoDistanceRadii), centre, up, height);
  }
  // A centred sphere projects to a disc; it fits when its angular radius asin(r/d) is within the
  // smaller of the vertical and horizontal half-angles.
  const double tanHalfY = std::tan(0.5 * glm::radians(fovYDeg));
  const double halfAngle = std::min(std::atan(tanHalfY), std::atan(tanHalfY * aspect));
  const double distance = radius * kOrbitMargin / std::sin(halfAngle);
  return perspective(centre + dir * distance, centre, up, fovYDeg);
}

namespace {

/// Image position (x, y) in pixels on the image plane: u and v in [-1, 1] (v up) and the aspect.
struct PlanePoint {
  double u, v, aspect;
};

PlanePoint planePoint(double x, double y, int width, int height) {
  if (width < 1 || height < 1)
    throw std::invalid_argument("camera ray: image size " + std::to_string(width) + "x" + std::to_string(height) +
                                " must be at least 1x1");
  return {2.0 * x / width - 1.0, 1.0 - 2.0 * y / height, double(width) / double(height)};
}

}  // namespace

glm::dvec3 Camera::direction(double x, double y, int width, int height) const {
  const PlanePoint p = planePoint(x, y, width, height);
  if (mProjection != Projection::Perspective) return mForward;
  const double tanHalf = mTanHalfFov;
  return mForward + (p.u * tanHalf * p.aspect) * mRight + (p.v * tanHalf) * mTrueUp;
}

Ray Camera::ray(double x, double y, int width, int height) const {
  if (mProjection == Projection::Perspective) return {mEye, glm::normalize(direction(x, y, width, height))};
  const PlanePoint p = planePoint(x, y, width, height);
  const glm::dvec3 o = mEye + (p.u * mHeight * p.aspect * 0.5) * mRight + (p.v * mHeight * 0.5) * mTrueUp;
  return {o, mForward};
}

std::string Camera::toJson() const { return detail::cameraJson(*this).dump(2) + "\n"; }

namespace detail {

namespace {

/// The number that formatNumber()'s text reads back as: an integer when it has no fraction or exponent.
Json jsonNumber(double x) {
  const std::string text = formatNumber(x);
  // Whole numbers as integers, where a long long holds them (2^63 prints without an exponent).
  if (text.find_first_of(".e") == std::string::npos && std::abs(x) < 1e15) return std::stoll(text);
  return x;
}

Json jsonVec(const glm::dvec3& v) { return Json::array({jsonNumber(v.x), jsonNumber(v.y), jsonNumber(v.z)}); }

}  // namespace

Json cameraJson(const Camera& camera) {
  const bool perspective = camera.projection() == Projection::Perspective;
  Json j = {{"projection", perspective ? "perspective" : "orthographic"},
            {"eye", jsonVec(camera.eye())},
            {"target", jsonVec(camera.target())},
            {"up", jsonVec(camera.up())}};
  if (perspective)
    j["fov_y_deg"] = jsonNumber(camera.fovYDeg());
  else
    j["height"] = jsonNumber(camera.height());
  const ClipOptions& clip = camera.clip();
  if (clip.box)
    j["clip_box"] = {
        {"lo", jsonVec(clip.box->lo)}, {"hi", jsonVec(clip.box->hi)}, {"space", clip.box->world ? "world" : "index"}};
  if (!clip.planes.empty()) {
    Json planes = Json::array();
    for (const glm::dvec4& p : clip.planes)
      planes.push_back({jsonNumber(p.x), jsonNumber(p.y), jsonNumber(p.z), jsonNumber(p.w)});
    j["clip_planes"] = planes;
  }
  return j;
}

}  // namespace detail

}  // namespace nyqvol
