#include <nyqvol/output/stats_json.h>
#include <nyqvol/render/ray_caster.h>

namespace nyqvol {

nlohmann::ordered_json statsJson(const RenderStats& s) {
  nlohmann::ordered_json j;
  j["mode"] = s.mode;
  j["step_voxels"] = s.stepVoxels;
  j["oversampling"] = s.oversampling;
  j["window_voxels"] = s.windowVoxels;
  j["min_step_voxels"] = s.minStepVoxels;
  j["tf_bandwidth"] = s.tfBandwidth;
  j["max_gradient"] = s.maxGradient;
  j["data_bandwidth"] = s.dataBandwidth;
  j["adaptive_bound"] = s.adaptiveBound;
  j["adaptive_refinements"] = s.adaptiveRefinements;
  j["constant_cells"] = s.constantCells;
  j["stepped_cells"] = s.steppedCells;
  j["jitter"] = s.jitter;
  j["sampler"] = s.sampler;
  j["dense_storage"] = s.denseStorage;
  j["integrator"] = s.integrator;
  j["mapped"] = s.mapped;
  j["cell_cache"] = s.cellCache;
  j["simd"] = s.simd;
  j["packet_lane_steps"] = s.packetLaneSteps;
  j["table_seconds"] = s.tableSeconds;
  j["table_bytes"] = s.tableBytes;
  j["skipping"] = s.skipping;
  j["shaded"] = s.shaded;
  j["shading_threshold"] = s.shadingThreshold;
  j["shading_frequency"] = s.shadingFrequency;
  j["clipped"] = s.clipped;
  j["width"] = s.width;
  j["height"] = s.height;
  j["rays"] = s.rays;
  j["rays_hit"] = s.raysHit;
  j["rays_terminated_early"] = s.raysTerminatedEarly;
  j["samples"] = s.samples;
  j["samples_nonzero"] = s.samplesNonzero;
  j["samples_skipped"] = s.samplesSkipped;
  j["marched_length_voxels"] = s.marchedLength;
  j["skipped_length_voxels"] = s.skippedLength;
  j["mean_step_voxels"] = s.meanStepVoxels;
  j["smallest_step_voxels"] = s.smallestStepVoxels;
  j["early_exit_threshold"] = s.earlyExitThreshold;
  j["threads"] = s.threads;
  j["setup_seconds"] = s.setupSeconds;
  j["render_seconds"] = s.renderSeconds;
  j["samples_per_second"] = s.samplesPerSecond();
  if (s.estimatedSnrDb) {  // only where the render estimated its error; an infinite estimate is null
    j["estimated_snr_db"] = *s.estimatedSnrDb;
    j["estimate_seconds"] = s.estimateSeconds;
  }
  return j;
}

}  // namespace nyqvol
