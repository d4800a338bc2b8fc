/// @file transfer_function.h
/// 1D transfer functions: data value -> colour k(v) (linear RGB) and extinction tau(v) per voxel length.
#pragma once

#include <nyqvol/fwd.h>

#include <glm/glm.hpp>

#include <array>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

namespace nyqvol {

/// One control point of a piecewise-linear transfer function.
struct TfPoint {
  double value = 0.0;              ///< data value (file units)
  glm::vec3 color{0.0f};           ///< linear RGB in [0,1]
  double extinction = 0.0;         ///< tau >= 0, per voxel length
};

/// Colour and extinction at one data value.
struct TfSample {
  glm::vec3 color{0.0f};
  float extinction = 0.0f;
};

/// Piecewise linear colour + extinction between points sorted by value, constant beyond the ends
/// (the JSON format of docs/conventions.md).
/// @note Immutable; thread safe.
class TransferFunction {
 public:
  /// @param points at least one, sorted by value (equal values allowed: a step), finite,
  ///        colours in [0,1], extinction >= 0.
  /// @param domain the data range the function is designed for (informational; lo < hi).
  /// @param name used in messages and statistics.
  /// @throw std::invalid_argument naming the function, the point and what is wrong.
  TransferFunction(std::vector<TfPoint> points, std::array<double, 2> domain, std::string name);

  /// Parses the JSON format. @param sourceName names the text in messages (usually the file).
  /// @throw InputError for malformed JSON or missing/ill-typed fields; std::invalid_argument for
  ///        invalid points (both messages start with "transfer function '<sourceName>': ").
  static TransferFunction parse(std::string_view jsonText, const std::string& sourceName);
  /// Reads and parses a file. @throw InputError if it cannot be read, plus what parse() throws.
  static TransferFunction load(const std::filesystem::path& path);

  /// Colour and extinction at data value v.
  TfSample operator()(float v) const;
  /// Extinction alone at data value v.
  float extinction(float v) const;

  const std::vector<TfPoint>& points() const { return mPoints; }
  std::array<double, 2> domain() const { return mDomain; }
  const std::string& name() const { return mName; }
  /// Largest extinction over all values.
  double maxExtinction() const;
  /// Per-channel largest colour over all values.
  glm::vec3 maxColor() const;
  /// The JSON text of this function (parse(toJson()) gives an equal function).
  std::string toJson() const;

 private:
  std::vector<TfPoint> mPoints;
  std::vector<float> mValues;  // mPoints[i].value as float, for the lookup
  std::array<double, 2> mDomain;
  std::string mName;
};

/// Resolves a --tf argument: an existing file, or the name of a preset in the data folder
/// (data/tf/NAME.json). The data folder is $NYQVOL_DATA_DIR, else the source tree's data/,
/// else the installed share/nyqvol.
/// @throw InputError naming the argument and listing the presets when neither exists.
std::filesystem::path resolveTransferFunction(const std::string& fileOrPreset);
/// Names of the presets in the data folder (sorted).
std::vector<std::string> transferFunctionPresets();
/// The preset whose name is a prefix of the volume's name (e.g. "tooth" for tooth_103x94x161_uint8),
/// the longest such, or an empty string.
std::string presetForVolumeName(const std::string& volumeName);
/// The data folder used for presets and bundled volumes.
std::filesystem::path dataDirectory();

}  // namespace nyqvol
