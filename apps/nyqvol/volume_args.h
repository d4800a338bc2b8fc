// The volume options every command that loads a volume takes (render, compare, info).
#pragma once

#include <nyqvol/data/volume.h>

#include <CLI/CLI.hpp>

#include <optional>
#include <string>

namespace nyqvol::app {

struct VolumeArgs {
  std::string path;
  std::string grid;
  std::string dims;
  std::string type;
  std::string spacing;
  std::string series;
  bool allowOutsideData = false;
  std::optional<int> frame;
  std::optional<int> channel;
  bool skipBadDicom = false;
  std::string map = "auto";
  std::string memoryBudget;
  /// Set by render: under mpirun, each rank maps the file and scans only its slab (sort_last_command.h).
  bool rankSlab = false;
};

/// --memory-budget: bytes, with an optional K, M, G or T (powers of 1024, an optional 'iB' or
/// 'B' after it), e.g. 512M, 1.5G, 8GiB. @throw UsageError otherwise.
double memoryBudgetFromArg(const std::string& text);

/// Registers VOLUME and the options that say how to read it.
void addVolumeOptions(CLI::App* cmd, VolumeArgs& args);

/// Loads the volume as the options say. @throw UsageError for a malformed option, InputError for
/// a file that cannot be read.
Volume loadFromArgs(const VolumeArgs& args);

}  // namespace nyqvol::app
