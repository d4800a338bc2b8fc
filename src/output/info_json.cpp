#include <nyqvol/data/volume.h>
#include <nyqvol/output/info_json.h>
#include <nyqvol/render/sampling_summary.h>

#include <nlohmann/json.hpp>

namespace nyqvol {

std::string volumeInfoJson(const Volume& v) {
  nlohmann::ordered_json j;
  j["name"] = v.name();
  j["file"] = v.sourcePath().string();
  j["grid"] = v.gridName();
  nlohmann::json grids = nlohmann::json::array();
  for (const auto& g : v.gridsInFile()) grids.push_back({{"name", g.name}, {"type", g.valueType}});
  j["grids_in_file"] = grids;
  j["load_note"] = v.loadNote();
  j["dims"] = {v.dims().x, v.dims().y, v.dims().z};
  j["index_min"] = {v.indexMin().x, v.indexMin().y, v.indexMin().z};
  j["spacing"] = {v.spacing().x, v.spacing().y, v.spacing().z};
  j["origin"] = {v.origin().x, v.origin().y, v.origin().z};
  j["value_range"] = {v.minValue(), v.maxValue()};
  j["background"] = v.background();
  j["active_voxels"] = v.activeVoxelCount();
  j["memory_bytes"] = v.memoryBytes();
  j["mapped_bytes"] = v.mappedBytes();
  return j.dump();
}

std::string samplingSummaryJson(const SamplingParameters& p, const SamplingSummary& nyq) {
  nlohmann::ordered_json n;
  n["transfer_function"] = p.transferFunction;
  n["oversampling"] = p.oversampling;
  n["window_voxels"] = p.windowVoxels;
  n["min_step_voxels"] = p.minStepVoxels;
  n["tf_bandwidth"] = nyq.tfBandwidth;
  n["max_gradient"] = nyq.maxGradient;
  n["v_h"] = nyq.vh;
  n["global_step_voxels"] = nyq.globalStep;
  n["data_bandwidth"] = nyq.dataBandwidth;
  n["kraus_step_voxels"] = nyq.krausStep;
  n["filtered_gradient_percentiles"] = {{"p0", nyq.filteredPercentiles[0]},
                                        {"p50", nyq.filteredPercentiles[1]},
                                        {"p90", nyq.filteredPercentiles[2]},
                                        {"p99", nyq.filteredPercentiles[3]},
                                        {"p100", nyq.filteredPercentiles[4]}};
  n["adaptive_samples_per_voxel"] = nyq.adaptiveSamplesPerVoxel;
  n["ray_length_voxels"] = nyq.rayLengthVoxels;
  n["predicted_samples_per_ray"] = {
      {"global", nyq.globalSamplesPerRay}, {"kraus", nyq.krausSamplesPerRay}, {"adaptive", nyq.adaptiveSamplesPerRay}};
  n["composite"] = {
      {"cells", {{"empty", nyq.emptyCells}, {"constant", nyq.constantCells}, {"stepped", nyq.steppedCells}}},
      {"max_local_tf_bandwidth", nyq.maxLocalTfBandwidth},
      {"median_frequency", nyq.compositeMedianFrequency},
      {"max_frequency", nyq.compositeMaxFrequency},
      {"samples_per_voxel", nyq.compositeSamplesPerVoxel},
      {"paper_cell_samples_per_voxel", nyq.paperCellSamplesPerVoxel},
      {"table_seconds", nyq.rangeTableSeconds}};
  return n.dump();
}

}  // namespace nyqvol
