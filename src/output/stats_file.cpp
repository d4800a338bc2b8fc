#include <nyqvol/output/stats_file.h>
#include <nyqvol/render/camera.h>
#include <nyqvol/render/ray_caster.h>

#include "render/camera/camera_json.h"

#include <nlohmann/json.hpp>

namespace nyqvol {

std::string renderStatsJson(const RenderRecord& record, const Camera& camera, const RenderStats& stats) {
  nlohmann::ordered_json j;
  j["volume"] = record.volume;
  j["transfer_function"] = record.transferFunction;
  j["camera"] = detail::cameraJson(camera);
  j["image"] = record.image;
  j["stats"] = nlohmann::json::parse(stats.toJson());  // RenderStats offers its JSON only as text
  return j.dump(2) + "\n";
}

}  // namespace nyqvol
