/// @file file_identity.h
/// Which files a command reads and which it writes, compared by identity (device and inode) rather
/// than by spelling, so that an output never replaces an input or another output of the same command
/// (docs/conventions.md, "Files").
#pragma once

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
void checkOutputsAreNotInputs(const std::vector<RolePath>& outputs, const std::vector<RolePath>& inputs);

}  // namespace nyqvol
