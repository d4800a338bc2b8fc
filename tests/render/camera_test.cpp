#include <nyqvol/core/io.h>
#include <nyqvol/data/volume.h>
#include <nyqvol/render/camera.h>

#include <catch2/catch.hpp>

#include "support/files.h"

#include <glm/gtc/constants.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <limits>
#include <stdexcept>
#include <string>

namespace fs = std::filesystem;
using namespace nyqvol;

namespace {

/// Unit vectors and angles computed in double through a few trig calls and a normalize.
constexpr double kDirectionMargin = 1e-12;
/// Positions built from world coordinates of order 100: a few ulps of those.
constexpr double kPositionMargin = 1e-10;
/// An acos of a dot product of unit vectors: relative error of a few thousand ulps near the
/// small angles involved.
constexpr double kAngleEpsilon = 1e-12;
/// The length of a normalized double vector: within an ulp or two of 1.
constexpr double kUnitLengthEpsilon = 1e-15;

/// An empty folder of its own for each test case (ctest runs cases in parallel processes).
fs::path freshFolder(const std::string& name) { return test::freshFolder("camera_test", name); }

/// Componentwise |actual - expected| <= margin, with no relative slack (Catch's default epsilon
/// would loosen it for large coordinates).
void checkVec(const glm::dvec3& actual, const glm::dvec3& expected, double margin) {
  INFO("actual (" << actual.x << ", " << actual.y << ", " << actual.z << "), expected (" << expected.x << ", "
                  << expected.y << ", " << expected.z << ")");
  CHECK(actual.x == Approx(expected.x).epsilon(0.0).margin(margin));
  CHECK(actual.y == Approx(expected.y).epsilon(0.0).margin(margin));
  CHECK(actual.z == Approx(expected.z).epsilon(0.0).margin(margin));
}

/// Where a world point lands in normalised image coordinates (u right, v up, both in [-1,1] on
/// the image); the inverse of Camera::ray, written out independently.
glm::dvec2 project(const Camera& c, const glm::dvec3& p, double aspect) {
  const glm::dvec3 d = p - c.eye();
  const double x = glm::dot(d, c.right());
  const double y = glm::dot(d, c.trueUp());
  const double z = glm::dot(d, c.forward());
  if (c.projection() == Projection::Orthographic) return {x / (0.5 * c.height() * aspect), y / (0.5 * c.height())};
  const double t = std::tan(0.5 * glm::radians(c.fovYDeg()));
  REQUIRE(z > 0.0);
  return {x / (z * t * aspect), y / (z * t)};
}

}  // namespace

TEST_CASE("a default look along +z with up +y puts world +x on the left of the image", "[camera]") {
  const Camera c = Camera::perspective({0, 0, 0}, {0, 0, 1}, {0, 1, 0}, 60.0);
  checkVec(c.forward(), {0, 0, 1}, kDirectionMargin);
  checkVec(c.right(), {-1, 0, 0}, kDirectionMargin);
  checkVec(c.trueUp(), {0, 1, 0}, kDirectionMargin);
  constexpr int kW = 64, kH = 48;
  const Ray left = c.ray(0.5, kH / 2.0, kW, kH);
  const Ray right = c.ray(kW - 0.5, kH / 2.0, kW, kH);
  const Ray top = c.ray(kW / 2.0, 0.5, kW, kH);
  const Ray bottom = c.ray(kW / 2.0, kH - 0.5, kW, kH);
  CHECK(left.direction.x > 0.0);
  CHECK(right.direction.x < 0.0);
  CHECK(top.direction.y > 0.0);  // row 0 is the top of the image
  CHECK(bottom.direction.y < 0.0);
  // direction() is the ray's direction before normalising; an orthographic camera's is forward.
  for (const double x : {0.5, 17.25, kW - 0.5}) {
    const glm::dvec3 d = c.direction(x, 11.5, kW, kH);
    CHECK(glm::normalize(d) == c.ray(x, 11.5, kW, kH).direction);
  }
  CHECK_THROWS_AS(c.direction(0.5, 0.5, 0, kH), std::invalid_argument);

  const Camera o = Camera::orthographic({0, 0, 0}, {0, 0, 1}, {0, 1, 0}, 10.0);
  CHECK(o.ray(0.5, kH / 2.0, kW, kH).origin.x > 0.0);
  CHECK(o.ray(kW - 0.5, kH / 2.0, kW, kH).origin.x < 0.0);
  CHECK(o.ray(kW / 2.0, 0.5, kW, kH).origin.y > 0.0);
  CHECK(o.direction(3.5, 2.5, kW, kH) == o.forward());
}

TEST_CASE("the ray through the image centre is the forward direction", "[camera]") {
  const Camera p = Camera::perspective({3, -2, 7}, {-1, 4, 0.5}, {0, 1, 0}, 35.0);
  const Camera o = Camera::orthographic({3, -2, 7}, {-1, 4, 0.5}, {0, 1, 0}, 12.0);
  for (const auto& size : {std::array<int, 2>{64, 64}, std::array<int, 2>{31, 17}, std::array<int, 2>{1, 1}}) {
    const int w = size[0], h = size[1];
    const Ray rp = p.ray(w / 2.0, h / 2.0, w, h);
    checkVec(rp.direction, p.forward(), kDirectionMargin);
    checkVec(rp.origin, p.eye(), kPositionMargin);
    const Ray ro = o.ray(w / 2.0, h / 2.0, w, h);
    checkVec(ro.direction, o.forward(), kDirectionMargin);
    checkVec(ro.origin, o.eye(), kPositionMargin);
  }
}

TEST_CASE("perspective rays at the image edges span the field of view", "[camera]") {
  constexpr double kFov = 40.0;
  constexpr int kW = 300, kH = 200;
  const Camera c = Camera::perspective({1, 2, 3}, {4, 2, -1}, {0, 1, 0}, kFov);
  const auto angleToForward = [&](const Ray& r) { return std::acos(glm::dot(r.direction, c.forward())); };
  const double halfV = glm::radians(kFov / 2.0);
  const double halfH = std::atan(std::tan(halfV) * double(kW) / kH);
  CHECK(angleToForward(c.ray(kW / 2.0, 0, kW, kH)) == Approx(halfV).epsilon(kAngleEpsilon));
  CHECK(angleToForward(c.ray(kW / 2.0, kH, kW, kH)) == Approx(halfV).epsilon(kAngleEpsilon));
  CHECK(angleToForward(c.ray(0, kH / 2.0, kW, kH)) == Approx(halfH).epsilon(kAngleEpsilon));
  const Ray r = c.ray(17.25, 133.5, kW, kH);
  CHECK(glm::length(r.direction) == Approx(1.0).epsilon(kUnitLengthEpsilon));
}

TEST_CASE("orthographic rays are parallel and start on the image plane through the eye", "[camera]") {
  constexpr double kHeight = 8.0;
  constexpr int kW = 40, kH = 20;
  const Camera c = Camera::orthographic({5, 5, 5}, {0, 0, 0}, {0, 1, 0}, kHeight);
  for (const auto& xy : {glm::dvec2(0, 0), glm::dvec2(kW, kH), glm::dvec2(13.5, 2.5), glm::dvec2(kW, 0)}) {
    const Ray r = c.ray(xy.x, xy.y, kW, kH);
    checkVec(r.direction, c.forward(), kDirectionMargin);
    CHECK(glm::dot(r.origin - c.eye(), c.forward()) == Approx(0.0).margin(kPositionMargin));
  }
  // The top-left corner lies half the plane's width to the left and half its height up.
  const double aspect = double(kW) / kH;
  const glm::dvec3 corner = c.eye() - c.right() * (kHeight * aspect / 2) + c.trueUp() * (kHeight / 2);
  checkVec(c.ray(0, 0, kW, kH).origin, corner, kPositionMargin);
}

TEST_CASE("the camera basis is orthonormal and right-handed", "[camera]") {
  const Camera c = Camera::perspective({-3, 8, 2}, {1, 1, 1}, {0.3, 1, 0.2}, 50);
  CHECK(glm::length(c.forward()) == Approx(1.0).epsilon(kUnitLengthEpsilon));
  CHECK(glm::length(c.right()) == Approx(1.0).epsilon(kUnitLengthEpsilon));
  CHECK(glm::length(c.trueUp()) == Approx(1.0).epsilon(kUnitLengthEpsilon));
  CHECK(glm::dot(c.forward(), c.right()) == Approx(0.0).margin(kDirectionMargin));
  CHECK(glm::dot(c.forward(), c.trueUp()) == Approx(0.0).margin(kDirectionMargin));
  CHECK(glm::dot(c.right(), c.trueUp()) == Approx(0.0).margin(kDirectionMargin));
  checkVec(glm::cross(c.right(), c.trueUp()), -c.forward(), kDirectionMargin);
  CHECK(glm::dot(c.trueUp(), c.up()) > 0.0);  // true up leans the way the given up does
}

TEST_CASE("orbit frames a box: all eight corners project inside the image", "[camera]") {
  const glm::dvec3 lo(-10, 0, 5), hi(90, 40, 25);
  for (const Projection projection : {Projection::Perspective, Projection::Orthographic})
    for (const double aspect : {1.0, 16.0 / 9.0, 0.5})
      for (const double az : {0.0, 37.0, 90.0, 200.0})
        for (const double el : {-90.0, -30.0, 0.0, 25.0, 90.0}) {
          const Camera c = Camera::orbit(lo, hi, az, el, aspect, projection, 30.0);
          INFO("projection " << int(projection) << " aspect " << aspect << " az " << az << " el " << el);
          checkVec(c.target(), 0.5 * (lo + hi), kPositionMargin);
          for (int i = 0; i < 8; ++i) {
            const glm::dvec3 corner(i & 1 ? hi.x : lo.x, i & 2 ? hi.y : lo.y, i & 4 ? hi.z : lo.z);
            const glm::dvec2 uv = project(c, corner, aspect);
            CHECK(std::abs(uv.x) < 1.0);
            CHECK(std::abs(uv.y) < 1.0);
            // Orthographic rays start at the eye: the box must lie in front of it.
            CHECK(glm::dot(corner - c.eye(), c.forward()) > 0.0);
          }
        }
}

TEST_CASE("orbit frames a cube tightly rather than leaving it small in the middle", "[camera]") {
  // A cube seen face-on reaches 1/(1.05 sqrt 3) = 0.55 of the limiting half-extent even
  // orthographically; an elongated box seen end-on may legitimately be smaller.
  constexpr double kMinExtent = 0.5;
  for (const Projection projection : {Projection::Perspective, Projection::Orthographic})
    for (const double aspect : {1.0, 2.0, 0.5}) {
      const Camera c = Camera::orbit({0, 0, 0}, {64, 64, 64}, 0, 0, aspect, projection, 30.0);
      double extent = 0.0;
      for (int i = 0; i < 8; ++i) {
        const glm::dvec3 corner(i & 1 ? 64 : 0, i & 2 ? 64 : 0, i & 4 ? 64 : 0);
        const glm::dvec2 uv = project(c, corner, aspect);
        extent = std::max({extent, std::abs(uv.x), std::abs(uv.y)});
      }
      INFO("projection " << int(projection) << " aspect " << aspect);
      CHECK(extent > kMinExtent);
      CHECK(extent < 1.0);
    }
}

TEST_CASE("orbit places azimuth 0 on +z and azimuth 90 on +x", "[camera]") {
  const glm::dvec3 lo(0, 0, 0), hi(2, 2, 2), centre(1, 1, 1);
  const Camera front = Camera::orbit(lo, hi, 0, 0, 1.0);
  checkVec(front.forward(), {0, 0, -1}, kDirectionMargin);
  CHECK(front.eye().z > centre.z);
  const Camera side = Camera::orbit(lo, hi, 90, 0, 1.0);
  checkVec(side.forward(), {-1, 0, 0}, kDirectionMargin);
  const Camera above = Camera::orbit(lo, hi, 0, 90, 1.0);
  checkVec(above.forward(), {0, -1, 0}, kDirectionMargin);
  checkVec(above.up(), {0, 0, 1}, 0.0);
  const Camera lifted = Camera::orbit(lo, hi, 0, 30, 1.0);
  CHECK(lifted.eye().y > centre.y);
  checkVec(lifted.up(), {0, 1, 0}, 0.0);
}

TEST_CASE("camera JSON parses both projections and fills in the defaults", "[camera]") {
  const Camera p = Camera::parse(R"({"eye": [0, 0, -5], "target": [0, 0, 0]})", "p.json");
  CHECK(p.projection() == Projection::Perspective);
  checkVec(p.up(), {0, 1, 0}, 0.0);
  CHECK(p.fovYDeg() == 30.0);
  const Camera o = Camera::parse(
      R"({"projection": "orthographic", "eye": [1,2,3], "target": [1,2,0], "up": [1,0,0], "height": 200})", "o.json");
  CHECK(o.projection() == Projection::Orthographic);
  CHECK(o.height() == 200.0);
  checkVec(o.up(), {1, 0, 0}, 0.0);
  const Camera f =
      Camera::parse(R"({"projection": "perspective", "eye": [1,2,3], "target": [0,0,0], "fov_y_deg": 45.5})", "f.json");
  CHECK(f.fovYDeg() == 45.5);
}

TEST_CASE("toJson round-trips through parse exactly", "[camera]") {
  const Camera p = Camera::perspective({0.1, -1.0 / 3.0, 1e5}, {2, 0.7, -3}, {0.01, 1, 0}, 33.3);
  const Camera pb = Camera::parse(p.toJson(), "p");
  CHECK(pb.projection() == p.projection());
  CHECK(pb.eye() == p.eye());
  CHECK(pb.target() == p.target());
  CHECK(pb.up() == p.up());
  CHECK(pb.fovYDeg() == p.fovYDeg());
  const Camera o = Camera::orbit({0, 0, 0}, {102, 93, 160}, 30, 20, 1.5, Projection::Orthographic);
  const Camera ob = Camera::parse(o.toJson(), "o");
  CHECK(ob.projection() == Projection::Orthographic);
  CHECK(ob.eye() == o.eye());
  CHECK(ob.target() == o.target());
  CHECK(ob.height() == o.height());
}

TEST_CASE("load reads a camera file and names a missing one", "[camera]") {
  const fs::path dir = freshFolder("load");
  writeTextFile(dir / "cam.json", R"({"eye": [0, 0, 10], "target": [0, 0, 0], "fov_y_deg": 20})");
  CHECK(Camera::load(dir / "cam.json").fovYDeg() == 20.0);
  REQUIRE_THROWS_AS(Camera::load(dir / "missing.json"), InputError);
  REQUIRE_THROWS_WITH(Camera::load(dir / "missing.json"), Catch::Contains("missing.json"));
}

TEST_CASE("the factories reject impossible cameras", "[camera]") {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  SECTION("eye equal to target") {
    REQUIRE_THROWS_AS(Camera::perspective({1, 2, 3}, {1, 2, 3}, {0, 1, 0}, 30), std::invalid_argument);
    REQUIRE_THROWS_AS(Camera::orthographic({1, 2, 3}, {1, 2, 3}, {0, 1, 0}, 10), std::invalid_argument);
  }
  SECTION("up parallel to the view direction") {
    REQUIRE_THROWS_AS(Camera::perspective({0, 0, 0}, {0, 5, 0}, {0, 1, 0}, 30), std::invalid_argument);
    REQUIRE_THROWS_AS(Camera::perspective({0, 0, 0}, {0, 5, 0}, {0, -3, 0}, 30), std::invalid_argument);
    REQUIRE_THROWS_WITH(Camera::perspective({0, 0, 0}, {0, 5, 0}, {0, 1, 0}, 30), Catch::Contains("parallel"));
  }
  SECTION("zero up") {
    REQUIRE_THROWS_AS(Camera::perspective({0, 0, 0}, {0, 0, 1}, {0, 0, 0}, 30), std::invalid_argument);
  }
  SECTION("a field of view outside (0, 180)") {
    for (const double fov : {0.0, -5.0, 180.0, 200.0, nan, inf}) {
      INFO("fov " << fov);
      REQUIRE_THROWS_AS(Camera::perspective({0, 0, 0}, {0, 0, 1}, {0, 1, 0}, fov), std::invalid_argument);
    }
  }
  SECTION("an orthographic height that is not positive") {
    for (const double height : {0.0, -1.0, nan, inf}) {
      INFO("height " << height);
      REQUIRE_THROWS_AS(Camera::orthographic({0, 0, 0}, {0, 0, 1}, {0, 1, 0}, height), std::invalid_argument);
    }
  }
  SECTION("non-finite vectors") {
    REQUIRE_THROWS_AS(Camera::perspective({nan, 0, 0}, {0, 0, 1}, {0, 1, 0}, 30), std::invalid_argument);
    REQUIRE_THROWS_AS(Camera::perspective({0, 0, 0}, {0, inf, 1}, {0, 1, 0}, 30), std::invalid_argument);
    REQUIRE_THROWS_AS(Camera::perspective({0, 0, 0}, {0, 0, 1}, {0, nan, 0}, 30), std::invalid_argument);
  }
}

TEST_CASE("camera parse rejects malformed JSON and ill-typed fields", "[camera]") {
  const auto parseFails = [](const std::string& json, const std::string& expected) {
    INFO(json);
    REQUIRE_THROWS_AS(Camera::parse(json, "cam.json"), InputError);
    REQUIRE_THROWS_WITH(Camera::parse(json, "cam.json"),
                        Catch::StartsWith("camera 'cam.json': ") && Catch::Contains(expected));
  };
  SECTION("malformed JSON") { parseFails(R"({"eye": [0, 0, 1)", "malformed JSON"); }
  SECTION("not an object") { parseFails("[0, 0, 1]", "object"); }
  SECTION("missing eye") { parseFails(R"({"target": [0, 0, 0]})", "missing field 'eye'"); }
  SECTION("missing target") { parseFails(R"({"eye": [0, 0, 0]})", "missing field 'target'"); }
  SECTION("eye of the wrong length") { parseFails(R"({"eye": [0, 0], "target": [0, 0, 1]})", "'eye' must be"); }
  SECTION("up with a string") {
    parseFails(R"({"eye": [0, 0, 0], "target": [0, 0, 1], "up": [0, "1", 0]})", "'up' must be");
  }
  SECTION("unknown projection") {
    parseFails(R"({"projection": "fisheye", "eye": [0, 0, 0], "target": [0, 0, 1]})", "fisheye");
  }
  SECTION("projection not a string") {
    parseFails(R"({"projection": 1, "eye": [0, 0, 0], "target": [0, 0, 1]})", "'projection'");
  }
  SECTION("orthographic without height") {
    parseFails(R"({"projection": "orthographic", "eye": [0, 0, 0], "target": [0, 0, 1]})", "missing field 'height'");
  }
  SECTION("fov not a number") {
    parseFails(R"({"eye": [0, 0, 0], "target": [0, 0, 1], "fov_y_deg": "wide"})", "'fov_y_deg' must be a number");
  }
}

TEST_CASE("camera parse reports impossible cameras as invalid_argument naming the file", "[camera]") {
  const std::string parallel = R"({"eye": [0, 0, 0], "target": [0, 10, 0], "up": [0, 1, 0]})";
  REQUIRE_THROWS_AS(Camera::parse(parallel, "cam.json"), std::invalid_argument);
  REQUIRE_THROWS_WITH(Camera::parse(parallel, "cam.json"),
                      Catch::StartsWith("camera 'cam.json': ") && Catch::Contains("parallel"));
  REQUIRE_THROWS_AS(Camera::parse(R"({"eye": [1, 1, 1], "target": [1, 1, 1]})", "cam.json"), std::invalid_argument);
  REQUIRE_THROWS_AS(Camera::parse(R"({"eye": [0, 0, 0], "target": [0, 0, 1], "fov_y_deg": 180})", "cam.json"),
                    std::invalid_argument);
  REQUIRE_THROWS_AS(
      Camera::parse(R"({"projection": "orthographic", "eye": [0, 0, 0], "target": [0, 0, 1], "height": 0})",
                    "cam.json"),
      std::invalid_argument);
}

TEST_CASE("orbit rejects boxes, aspects and fields of view it cannot frame", "[camera]") {
  REQUIRE_THROWS_AS(Camera::orbit({0, 0, 0}, {-1, 1, 1}, 0, 0, 1.0), std::invalid_argument);
  REQUIRE_THROWS_AS(Camera::orbit({1, 1, 1}, {1, 1, 1}, 0, 0, 1.0), std::invalid_argument);
  REQUIRE_THROWS_AS(Camera::orbit({0, 0, 0}, {1, 1, 1}, 0, 0, 0.0), std::invalid_argument);
  REQUIRE_THROWS_AS(Camera::orbit({0, 0, 0}, {1, 1, 1}, 0, 0, 1.0, Projection::Perspective, 180.0),
                    std::invalid_argument);
  REQUIRE_THROWS_AS(Camera::orbit({0, 0, 0}, {1, 1, 1}, std::nan(""), 0, 1.0), std::invalid_argument);
}

TEST_CASE("ray rejects an empty image size", "[camera]") {
  const Camera c = Camera::perspective({0, 0, 0}, {0, 0, 1}, {0, 1, 0}, 30);
  REQUIRE_THROWS_AS(c.ray(0, 0, 0, 10), std::invalid_argument);
  REQUIRE_THROWS_AS(c.ray(0, 0, 10, 0), std::invalid_argument);
}

TEST_CASE("an orbit about +z keeps +z up and looks from +x at azimuth 0", "[camera]") {
  const nyqvol::Camera cam =
      nyqvol::Camera::orbit({0, 0, 0}, {10, 10, 20}, 0.0, 0.0, 1.0, nyqvol::Projection::Perspective, 30.0, {0, 0, 1});
  CHECK(cam.eye().x > 10.0);
  CHECK(cam.eye().y == Approx(5.0).margin(1e-9));
  CHECK(cam.trueUp().z == Approx(1.0).margin(1e-12));
  const nyqvol::Camera side =
      nyqvol::Camera::orbit({0, 0, 0}, {10, 10, 20}, 90.0, 0.0, 1.0, nyqvol::Projection::Perspective, 30.0, {0, 0, 1});
  CHECK(side.eye().y > 10.0);  // up x front = z x x = +y
  CHECK_THROWS_AS(
      nyqvol::Camera::orbit({0, 0, 0}, {1, 1, 1}, 0.0, 0.0, 1.0, nyqvol::Projection::Perspective, 30.0, {0, 1, 1}),
      std::invalid_argument);
}

TEST_CASE("a camera file may carry a clip box and planes, which round-trip and are validated", "[camera]") {
  const std::string text = R"({"projection": "perspective", "eye": [0, 0, 100], "target": [0, 0, 0], "up": [0, 1, 0],
    "fov_y_deg": 30, "clip_box": {"lo": [1, 2, 3], "hi": [10, 20, 30], "space": "world"},
    "clip_planes": [[0, -1, 0, 47], [1, 0, 0, -2.5]]})";
  const Camera c = Camera::parse(text, "clip.json");
  REQUIRE(c.clip().box);
  CHECK(c.clip().box->world);
  CHECK(c.clip().box->lo == glm::dvec3(1, 2, 3));
  CHECK(c.clip().box->hi == glm::dvec3(10, 20, 30));
  REQUIRE(c.clip().planes.size() == 2);
  CHECK(c.clip().planes[1] == glm::dvec4(1, 0, 0, -2.5));
  const Camera again = Camera::parse(c.toJson(), "round trip");
  REQUIRE(again.clip().box);
  CHECK(again.clip().box->hi == c.clip().box->hi);
  CHECK(again.clip().planes == c.clip().planes);
  // Without clipping the JSON has no clip fields.
  CHECK(Camera::perspective({0, 0, 5}, {0, 0, 0}, {0, 1, 0}, 30.0).toJson().find("clip") == std::string::npos);
  const auto bad = [](const std::string& fields) {
    return R"({"eye": [0, 0, 100], "target": [0, 0, 0], )" + fields + "}";
  };
  CHECK_THROWS_AS(Camera::parse(bad(R"("clip_planes": [[0, 0, 0, 1]])"), "zero.json"), std::invalid_argument);
  CHECK_THROWS_AS(Camera::parse(bad(R"("clip_planes": [[0, 1, 0]])"), "three.json"), InputError);
  CHECK_THROWS_AS(
      Camera::parse(bad(R"("clip_planes": [[0,1,0,0],[0,1,0,0],[0,1,0,0],[0,1,0,0],[0,1,0,0],[0,1,0,0],[0,1,0,0]])"),
                    "seven.json"),
      InputError);
  CHECK_THROWS_AS(Camera::parse(bad(R"("clip_box": {"lo": [0,0,0], "hi": [1,1,1], "space": "voxel"})"), "space.json"),
                  InputError);
  CHECK_THROWS_AS(Camera::parse(bad(R"("clip_box": {"lo": [0,0,0], "high": [1,1,1]})"), "field.json"), InputError);
  CHECK_THROWS_AS(Camera::parse(bad(R"("clip_box": [0,0,0,1,1,1])"), "array.json"), InputError);
}

TEST_CASE("parseSignedAxis reads the six signed axes and refuses anything else by name", "[camera]") {
  CHECK(parseSignedAxis("+x") == glm::dvec3(1, 0, 0));
  CHECK(parseSignedAxis("y") == glm::dvec3(0, 1, 0));
  CHECK(parseSignedAxis("-z") == glm::dvec3(0, 0, -1));
  for (const char* bad : {"", "z+", "+w", "--x", "-"}) {
    INFO(bad);
    try {
      parseSignedAxis(bad);
      FAIL("accepted");
    } catch (const std::invalid_argument& e) {
      CHECK(std::string(e.what()).find("'" + std::string(bad) + "'") != std::string::npos);
    }
  }
}

TEST_CASE("orbit around a volume is orbit around its world box", "[camera]") {
  const Volume v = makeDenseVolume({4, 3, 2}, std::vector<float>(24, 1.0f), "box", {0.5, 2.0, 1.0}, {10, 20, 30});
  const WorldBox box = worldBox(v);
  CHECK(box.lo == glm::dvec3(10, 20, 30));
  CHECK(box.hi == glm::dvec3(11.5, 24, 31));
  const Camera a = Camera::orbit(v, 40.0, 15.0, 1.5, Projection::Perspective, 25.0, {0, 0, 1});
  const Camera b = Camera::orbit(box.lo, box.hi, 40.0, 15.0, 1.5, Projection::Perspective, 25.0, {0, 0, 1});
  const Ray ra = a.ray(3.5, 7.25, 30, 20), rb = b.ray(3.5, 7.25, 30, 20);
  CHECK(ra.origin == rb.origin);
  CHECK(ra.direction == rb.direction);
}
