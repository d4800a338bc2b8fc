/// @file camera_json.h
/// (internal) A camera as a JSON object, for the files that embed one (render --stats, compare's
/// results.json) without printing and re-parsing it.
#pragma once

#include <nyqvol/render/camera.h>

#include <nlohmann/json.hpp>

namespace nyqvol::detail {

/// {"eye", "fov_y_deg" or "height", "projection", "target", "up"}; each number as its shortest
/// round-trip text reads back, so whole numbers stay integers ("fov_y_deg": 30).
nlohmann::json cameraJson(const Camera& camera);

}  // namespace nyqvol::detail
