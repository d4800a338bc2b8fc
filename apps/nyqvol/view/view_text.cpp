// ViewSession's texts: the scene's description for the page and the `nyqvol render` command
// line that reproduces a frame.
#include "view_session.h"

#include "../cli_common.h"

#include <nyqvol/core/io.h>
#include <nyqvol/core/numeric.h>
#include <nyqvol/theory/presets.h>
#include <nyqvol/theory/transfer_function_2d.h>

namespace nyqvol::app {

namespace {

using Json = nlohmann::ordered_json;

/// `text` as one shell word (single quotes where it holds anything but safe characters).
std::string shellWord(const std::string& text) {
  const bool safe = !text.empty() && text.find_first_not_of(
                                         "abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ"
                                         "0123456789_-+=.,/:@%") == std::string::npos;
  if (safe) return text;
  std::string q = "'";
  for (const char c : text) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

/// The volume's options as the command was given them (those that differ from the defaults).
std::string volumeFlags(const VolumeArgs& v) {
  std::string s;
  const auto add = [&s](const char* flag, const std::string& value) {
    if (!value.empty()) s += std::string(" ") + flag + " " + shellWord(value);
  };
  add("--grid", v.grid);
  add("--dims", v.dims);
  add("--type", v.type);
  add("--spacing", v.spacing);
  add("--series", v.series);
  if (v.frame) add("--frame", std::to_string(*v.frame));
  if (v.channel) add("--channel", std::to_string(*v.channel));
  if (v.skipBadDicom) s += " --skip-bad-dicom";
  if (v.allowOutsideData) s += " --allow-outside-data";
  if (v.map != "auto") add("--map", v.map);
  add("--memory-budget", v.memoryBudget);
  return s;
}

/// A here-document writing `text` to `file`.
std::string hereDocument(const std::string& file, const std::string& text) {
  return "cat > " + file + " <<'EOF'\n" + text + (text.empty() || text.back() != '\n' ? "\n" : "") + "EOF\n";
}

/// The canonical text of a transfer function's JSON, or "" when it does not parse.
std::string canonicalTf(const std::string& json) {
  try {
    return TransferFunction::parse(json, "the page's").toJson();
  } catch (const std::exception&) {
    return "";
  }
}

/// --tf for the request: the command's own (or none: the same preset), a preset the page chose,
/// or the edited function written to view_tf.json first (`prefix`).
std::string tfFlag(const FrameRequest& r, const SceneArgs& args, const std::string& sceneTf, std::string& prefix) {
  const std::string tf = r.tfJson.empty() ? sceneTf : canonicalTf(r.tfJson);
  if (tf == sceneTf) return args.tf.empty() ? "" : " --tf " + shellWord(args.tf);
  if (!r.tfName.empty()) {
    for (const std::string& name : transferFunctionPresets())
      if (name == r.tfName && canonicalTf(readFile(resolveTransferFunction(name))) == tf) return " --tf " + name;
  }
  prefix += hereDocument("view_tf.json", tf);
  return " --tf view_tf.json";
}

}  // namespace

std::string ViewSession::commandLine(const FrameRequest& r, const std::string& program) const {
  std::string prefix;
  std::string cmd = program + " render " + shellWord(mArgs.volume.path) + volumeFlags(mArgs.volume);
  cmd += tfFlag(r, mArgs, mSceneTfJson, prefix);
  cmd += " --size " + std::to_string(r.size.x) + "x" + std::to_string(r.size.y);
  if (r.zoom == 1.0) {
    cmd += " --view " + formatNumber(r.azimuth) + "," + formatNumber(r.elevation) + " --up " + mArgs.upAxis;
    cmd += " --projection " + mArgs.projection + " --fov " + formatNumber(mArgs.fov);
  } else {
    prefix += hereDocument("view_camera.json", cameraFor(r).toJson());
    cmd += " --camera view_camera.json";
  }
  if (r.targetSnr)
    cmd += " --target-snr " + formatNumber(*r.targetSnr);
  else if (r.policy.sampling == "uniform")
    cmd += " --sampling uniform --step " + formatNumber(r.policy.stepVoxels);
  else
    cmd += " --sampling " + r.policy.sampling + " --oversample " + formatNumber(r.policy.oversampling);
  cmd += " --shading " + r.shading;
  if (r.light != "headlight") cmd += " --light " + r.light;
  if (mArgs.shadingStep != "off") cmd += " --shading-step " + mArgs.shadingStep;
  if (mArgs.gradientThreshold) cmd += " --gradient-threshold " + formatNumber(*mArgs.gradientThreshold);
  if (!mArgs.clipBox.empty()) cmd += " --clip-box " + shellWord(mArgs.clipBox);
  for (const std::string& p : mArgs.clipPlanes) cmd += " --clip-plane " + shellWord(p);
  for (const std::string& p : r.clipPlanes) cmd += " --clip-plane " + shellWord(p);
  if (!r.estimate) cmd += " --no-estimate";
  return prefix + cmd + " --out view.png\n";
}

nlohmann::ordered_json ViewSession::describe() const {
  const Volume& v = mScene.volume;
  const WorldBox box = worldBox(v);
  const glm::ivec3 d = v.dims();
  std::vector<std::string> presets;
  for (const std::string& name : transferFunctionPresets())
    if (!TransferFunction2D::isTwoDimensional(readFile(resolveTransferFunction(name)))) presets.push_back(name);
  const std::string tfName = mArgs.tf.empty() ? mScene.tfPath.stem().string() : mArgs.tf;
  const auto view = parseNumberList("--view", mArgs.view, ',', 2);
  return {{"volume", v.name()},
          {"path", mArgs.volume.path},
          {"dims", {d.x, d.y, d.z}},
          {"range", {v.minValue(), v.maxValue()}},
          {"box", {{"lo", {box.lo.x, box.lo.y, box.lo.z}}, {"hi", {box.hi.x, box.hi.y, box.hi.z}}}},
          {"histogram", mHistogram},
          {"tf", Json::parse(mSceneTfJson)},
          {"tf_name", tfName},
          {"presets", presets},
          {"view",
           {{"azimuth", view[0]},
            {"elevation", view[1]},
            {"up", mArgs.upAxis},
            {"projection", mArgs.projection},
            {"fov", mArgs.fov}}},
          {"size", {mScene.size.x, mScene.size.y}},
          {"shading", mArgs.shading},
          {"light", mArgs.light}};
}

}  // namespace nyqvol::app
