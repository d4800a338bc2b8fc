// statsJson (nyqvol/output/stats_json.h): a render's statistics as a JSON object.
#include <nyqvol/output/stats_json.h>
#include <nyqvol/render/ray_caster.h>

#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>

#include <cstdint>
#include <limits>

using namespace nyqvol;

TEST_CASE("statsJson is an object of what the render measured without the figures only the CLI fills", "[stats_json]") {
  RenderStats stats;
  stats.mode = "uniform";
  stats.samples = 600;
  stats.renderSeconds = 2.0;
  stats.mapped = true;
  stats.cellCache = "read";
  const nlohmann::ordered_json j = statsJson(stats);
  REQUIRE(j.is_object());
  CHECK(j.size() == 44);
  CHECK(j.begin().key() == "mode");
  CHECK((--j.end()).key() == "samples_per_second");
  CHECK(j.at("samples").get<std::uint64_t>() == 600);
  CHECK(j.at("samples_per_second").get<double>() == 300.0);
  CHECK(j.at("mapped") == true);
  CHECK(j.at("cell_cache") == "read");
  for (const char* cliOnly :
       {"mapped_resident_bytes", "ranks", "composite", "composite_seconds", "composite_bytes_per_rank"})
    CHECK_FALSE(j.contains(cliOnly));
}

TEST_CASE("statsJson writes a non-finite figure as null and keeps every field's value", "[stats_json]") {
  RenderStats stats;
  stats.mode = "adaptive";
  stats.adaptiveBound = "composite";
  stats.adaptiveRefinements = "balance";
  stats.meanStepVoxels = 0.25;
  stats.raysHit = 7;
  stats.smallestStepVoxels = std::numeric_limits<double>::infinity();
  const nlohmann::ordered_json j = statsJson(stats);
  CHECK(j.at("adaptive_bound") == "composite");
  CHECK(j.at("adaptive_refinements") == "balance");
  CHECK(j.at("mean_step_voxels").get<double>() == 0.25);
  CHECK(j.at("rays_hit").get<std::uint64_t>() == 7);
  // Its text is valid JSON whose numeric fields are numbers or null (JSON has no infinity).
  const nlohmann::ordered_json back = nlohmann::ordered_json::parse(j.dump());
  CHECK(back.at("smallest_step_voxels").is_null());
  CHECK(back.at("mean_step_voxels") == j.at("mean_step_voxels"));
  CHECK(back.size() == j.size());
}

TEST_CASE("statsJson writes the error estimate and its time only where the render made one", "[stats_json]") {
  RenderStats stats;
  CHECK_FALSE(statsJson(stats).contains("estimated_snr_db"));
  CHECK_FALSE(statsJson(stats).contains("estimate_seconds"));
  stats.estimatedSnrDb = 31.5;
  stats.estimateSeconds = 0.25;
  nlohmann::ordered_json j = statsJson(stats);
  CHECK(j.size() == 46);
  CHECK(j.at("estimated_snr_db").get<double>() == 31.5);
  CHECK(j.at("estimate_seconds").get<double>() == 0.25);
  // An infinite estimate (the pilot equals the image) is null, as JSON has no infinity.
  stats.estimatedSnrDb = std::numeric_limits<double>::infinity();
  j = nlohmann::ordered_json::parse(statsJson(stats).dump());
  CHECK(j.at("estimated_snr_db").is_null());
}
