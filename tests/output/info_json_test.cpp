#include <nyqvol/data/volume.h>
#include <nyqvol/output/info_json.h>
#include <nyqvol/render/sampling_summary.h>

#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>

using namespace nyqvol;

TEST_CASE("volumeInfoJson describes the volume: dims, spacing, origin and value range", "[info_json]") {
  const Volume ramp =
      makeDenseVolume({3, 2, 2}, {0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11}, "ramp", {0.5, 1.0, 2.0}, {1.0, -2.0, 3.0});
  const auto j = nlohmann::json::parse(volumeInfoJson(ramp));
  CHECK(j.at("name") == "ramp");
  CHECK(j.at("file") == "");
  CHECK(j.at("dims") == nlohmann::json::array({3, 2, 2}));
  CHECK(j.at("spacing") == nlohmann::json::array({0.5, 1.0, 2.0}));
  CHECK(j.at("origin") == nlohmann::json::array({1.0, -2.0, 3.0}));
  CHECK(j.at("value_range") == nlohmann::json::array({0.0, 11.0}));
  CHECK(j.at("grids_in_file").empty());
  CHECK(j.at("memory_bytes").get<double>() > 0.0);
}

TEST_CASE("samplingSummaryJson holds the parameters and every estimate under its key", "[info_json]") {
  SamplingSummary s;
  s.tfBandwidth = 0.25;
  s.maxGradient = 8.0;
  s.vh = 2.0;
  s.globalStep = 0.125;
  s.filteredPercentiles = {0.0, 1.0, 2.0, 3.0, 4.0};
  s.adaptiveSamplesPerRay = 17.5;
  s.steppedCells = 42;
  const auto j = nlohmann::json::parse(samplingSummaryJson({"tooth", 2.0, 4, 0.01}, s));
  CHECK(j.at("transfer_function") == "tooth");
  CHECK(j.at("oversampling") == 2.0);
  CHECK(j.at("window_voxels") == 4);
  CHECK(j.at("min_step_voxels") == 0.01);
  CHECK(j.at("tf_bandwidth") == 0.25);
  CHECK(j.at("max_gradient") == 8.0);
  CHECK(j.at("v_h") == 2.0);
  CHECK(j.at("global_step_voxels") == 0.125);
  CHECK(j.at("filtered_gradient_percentiles").at("p100") == 4.0);
  CHECK(j.at("predicted_samples_per_ray").at("adaptive") == 17.5);
  CHECK(j.at("composite").at("cells").at("stepped") == 42);
}
