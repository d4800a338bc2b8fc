/// @file camera.h
/// Perspective and orthographic pinhole cameras in world space (docs/conventions.md).
#pragma once

#include <nyqvol/core/export.h>

#include <nyqvol/core/fwd.h>

#include <glm/glm.hpp>

#include <cstddef>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace nyqvol {

/// A ray in world space; direction has unit length.
struct Ray {
  glm::dvec3 origin{0.0};
  glm::dvec3 direction{0.0, 0.0, 1.0};
};

/// Clipping (docs/conventions.md, "Clipping"): rays are cut to the part of the volume inside an
/// axis-aligned box and on the kept side of every plane, before skipping and stepping, so clipped
/// regions cost nothing. A camera may carry one (its JSON's "clip_box" and "clip_planes"); a render
/// applies the camera's and the options' together.
struct ClipOptions {
  /// An axis-aligned box [lo, hi] in index space (voxels) or, with world set, in world space.
  struct Box {
    glm::dvec3 lo{0.0}, hi{0.0};
    bool world = false;
  };
  std::optional<Box> box;
  /// Up to kMaxClipPlanes world-space planes (a, b, c, d): the points with a x + b y + c z + d >= 0
  /// are kept.
  std::vector<glm::dvec4> planes;
};
inline constexpr std::size_t kMaxClipPlanes = 6;

/// @throw std::invalid_argument for more than kMaxClipPlanes planes, a plane whose (a, b, c) is
/// zero or any number that is not finite.
NYQVOL_API void checkClip(const ClipOptions& clip);

enum class Projection { Perspective, Orthographic };

/// Look-at camera: forward = normalize(target - eye), right = normalize(forward x up),
/// true up = right x forward. Pixel (col,row), row 0 at the top, col increasing along right.
/// @note Immutable; thread safe.
class NYQVOL_API Camera {
 public:
  /// @param fovYDeg full vertical field of view, in (0, 180).
  /// @throw std::invalid_argument for eye == target, up parallel to the view direction,
  ///        a field of view outside (0,180), non-finite vectors.
  static Camera perspective(glm::dvec3 eye, glm::dvec3 target, glm::dvec3 up, double fovYDeg);
  /// @param height height of the image plane in world units, > 0.
  static Camera orthographic(glm::dvec3 eye, glm::dvec3 target, glm::dvec3 up, double height);

  /// Parses the JSON format. @throw InputError for malformed JSON or fields; std::invalid_argument
  /// for an impossible camera (messages start with "camera '<sourceName>': ").
  static Camera parse(std::string_view jsonText, const std::string& sourceName);
  /// Reads and parses a file. @throw InputError if unreadable, plus what parse() throws.
  static Camera load(const std::filesystem::path& path);

  /// A camera on a sphere around the box [boxMin, boxMax] (world units) that frames the whole
  /// box for the given aspect (width / height). The orbit turns about upAxis (a signed world axis,
  /// +y by default): azimuth 0 looks from the next axis in cyclic order (+z for up +y, +x for up
  /// +z, +y for up +x), azimuth 90 from up x that axis (+x for up +y); elevation lifts towards
  /// upAxis. At |elevation| ~ 90 degrees the up vector becomes the azimuth-0 axis.
  /// @throw std::invalid_argument for an empty box, bad aspect/fov, or upAxis not a signed unit axis.
  static Camera orbit(glm::dvec3 boxMin, glm::dvec3 boxMax, double azimuthDeg, double elevationDeg, double aspect,
                      Projection projection = Projection::Perspective, double fovYDeg = 30.0,
                      glm::dvec3 upAxis = glm::dvec3(0.0, 1.0, 0.0));

  /// orbit() around a volume's domain box in world space (worldBox()).
  static Camera orbit(const Volume& volume, double azimuthDeg, double elevationDeg, double aspect,
                      Projection projection = Projection::Perspective, double fovYDeg = 30.0,
                      glm::dvec3 upAxis = glm::dvec3(0.0, 1.0, 0.0));

  /// The ray through image position (x, y) in pixels: (col + 0.5, row + 0.5) is a pixel centre.
  Ray ray(double x, double y, int width, int height) const;
  /// That ray's direction before it is normalised (the forward vector plus the image-plane
  /// offsets; the forward vector itself for orthographic cameras): cheaper where only its signs
  /// or ratios matter.
  glm::dvec3 direction(double x, double y, int width, int height) const;

  Projection projection() const { return mProjection; }
  glm::dvec3 eye() const { return mEye; }
  glm::dvec3 target() const { return mTarget; }
  glm::dvec3 up() const { return mUp; }
  glm::dvec3 forward() const { return mForward; }
  glm::dvec3 right() const { return mRight; }
  glm::dvec3 trueUp() const { return mTrueUp; }
  double fovYDeg() const { return mFovYDeg; }
  double height() const { return mHeight; }
  /// The clip box and planes that come with this camera (none unless set or read from JSON).
  const ClipOptions& clip() const { return mClip; }
  /// The same camera with this clip region. @throw std::invalid_argument as checkClip().
  Camera withClip(ClipOptions clip) const;
  /// The JSON text of this camera.
  std::string toJson() const;

 private:
  Camera(Projection projection, glm::dvec3 eye, glm::dvec3 target, glm::dvec3 up, double fovYDeg, double height);
  Projection mProjection;
  glm::dvec3 mEye, mTarget, mUp, mForward, mRight, mTrueUp;
  double mFovYDeg;
  double mHeight;
  double mTanHalfFov = 0.0;  ///< tan(fovYDeg / 2), once instead of per ray
  ClipOptions mClip;
};

/// A signed world axis by name: "+x", "+y", "+z" (or "x", "y", "z"), "-x", "-y", "-z".
/// @throw std::invalid_argument naming the text and the allowed names.
NYQVOL_API glm::dvec3 parseSignedAxis(std::string_view name);

}  // namespace nyqvol
