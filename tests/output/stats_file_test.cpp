#include <nyqvol/output/stats_file.h>
#include <nyqvol/render/camera.h>
#include <nyqvol/render/ray_caster.h>

#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>

using namespace nyqvol;

TEST_CASE("renderStatsJson holds the record, the camera and every statistic", "[stats_file]") {
  const Camera camera = Camera::perspective({0, 0, 50}, {0, 0, 0}, {0, 1, 0}, 35.0);
  RenderStats stats;
  stats.mode = "adaptive";
  stats.samples = 1234;
  stats.shadingFrequency = 0.75;
  stats.shaded = true;
  const RenderRecord record{"data/tooth.raw", "tooth", "out/tooth.png"};
  const auto j = nlohmann::json::parse(renderStatsJson(record, camera, stats));
  CHECK(j.at("volume") == "data/tooth.raw");
  CHECK(j.at("transfer_function") == "tooth");
  CHECK(j.at("image") == "out/tooth.png");
  CHECK(j.contains("camera"));
  CHECK(j.at("stats").at("mode") == "adaptive");
  CHECK(j.at("stats").at("samples") == 1234);
  CHECK(j.at("stats").at("shaded") == true);
  CHECK(j.at("stats").at("shading_frequency").get<double>() == 0.75);
  // The stats object is RenderStats::toJson, whole.
  CHECK(j.at("stats") == nlohmann::json::parse(stats.toJson()));
}
