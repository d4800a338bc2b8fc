/// @file file_identity.h
/// Which files a command reads and which it writes, compared by identity (device and inode) rather
/// than by spelling, so that an output never replaces an input or another output of the same command
/// (docs/conventions.md, "Files").
#pragma once

#include <nyqvol/core/export.h>

#include <filesystem>
#include <string>
#include <vector>

namespace nyqvol {

/// A path with what it is to the command, for messages: "--stats", "the volume", "the camera".
struct RolePath {
  std::string role;
  std::filesystem::path path;
};

/// Refuses outputs that are the same file as an input or as another output.
/// An existing output is compared by the device and inode it resolves to (so symbolic and hard
/// links count); one that does not exist yet by its folder's identity and its name. Inputs that do
/// not exist are ignored (their readers report them). Empty paths are ignored.
/// @throw InputError "'<out>' (--stats) is the same file as '<in>' (the volume): refusing to replace it"
NYQVOL_API void checkOutputsAreNotInputs(const std::vector<RolePath>& outputs, const std::vector<RolePath>& inputs);

/// Refuses an output folder (a report) that is, or lies above, the folder of an input: replacing
/// it would replace the input. Compared by identity, as above; a folder that does not exist yet
/// holds nothing.
/// @throw InputError "'<dir>' (--report) holds '<in>' (the volume): refusing to replace an input"
NYQVOL_API void checkFolderHoldsNoInputs(const RolePath& folder, const std::vector<RolePath>& inputs);

/// The files of a loaded input (Volume::inputFiles()) as roles for the checks above: the first is
/// `role`, the others "<role>'s file".
NYQVOL_API std::vector<RolePath> inputRoles(const std::string& role, const std::vector<std::filesystem::path>& files);

}  // namespace nyqvol
