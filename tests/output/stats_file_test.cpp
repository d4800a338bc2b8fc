#include <nyqvol/output/stats_file.h>
#include <nyqvol/output/stats_json.h>
#include <nyqvol/render/camera.h>
#include <nyqvol/render/ray_caster.h>

#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cstdint>
#include <string>
#include <vector>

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
  // The stats object is statsJson, whole.
  CHECK(j.at("stats") == nlohmann::json(statsJson(stats)));
}

TEST_CASE("renderStatsJson writes a caller's stats object whole with its keys in name order", "[stats_file]") {
  const Camera camera = Camera::perspective({0, 0, 50}, {0, 0, 0}, {0, 1, 0}, 35.0);
  RenderStats stats;
  stats.samples = 77;
  nlohmann::ordered_json object = statsJson(stats);
  object["ranks"] = 4;  // a caller's own figure, added last
  object["composite"] = "swap";
  const std::string text = renderStatsJson({"v.raw", "tooth", "v.png"}, camera, object);
  const auto j = nlohmann::ordered_json::parse(text);
  const nlohmann::ordered_json& written = j.at("stats");
  CHECK(written.size() == object.size());
  CHECK(written.at("ranks") == 4);
  CHECK(written.at("composite") == "swap");
  CHECK(written.at("samples") == 77);
  std::vector<std::string> keys;
  for (const auto& item : written.items()) keys.push_back(item.key());
  CHECK(std::is_sorted(keys.begin(), keys.end()));
  // The top level keeps its documented order.
  std::vector<std::string> top;
  for (const auto& item : j.items()) top.push_back(item.key());
  CHECK(top == std::vector<std::string>{"volume", "transfer_function", "camera", "image", "stats"});
  CHECK(text.back() == '\n');
}
