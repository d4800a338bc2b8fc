#include <nyqvol/output/stats_file.h>
#include <nyqvol/output/stats_json.h>
#include <nyqvol/render/camera.h>
#include <nyqvol/render/ray_caster.h>

#include "render/camera/camera_json.h"

namespace nyqvol {

std::string renderStatsJson(const RenderRecord& record, const Camera& camera, const nlohmann::ordered_json& stats) {
  nlohmann::ordered_json j;
  j["volume"] = record.volume;
  j["transfer_function"] = record.transferFunction;
  j["camera"] = detail::cameraJson(camera);
  j["image"] = record.image;
  j["stats"] = nlohmann::json(stats);  // a json object keeps its keys in name order, as documents always had
  return j.dump(2) + "\n";
}

std::string renderStatsJson(const RenderRecord& record, const Camera& camera, const RenderStats& stats) {
  return renderStatsJson(record, camera, statsJson(stats));
}

}  // namespace nyqvol
