/// @file fuzz_common.h
/// Shared by the libFuzzer targets: bytes to a temporary file, and the documented-exception filter.
#pragma once

#include <nyqvol/core/fwd.h>

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string>

#include <unistd.h>

namespace nyqvol::fuzz {

/// A private folder for this fuzzing process (loaders read files, so inputs become files).
inline const std::filesystem::path& scratchFolder() {
  static const std::filesystem::path dir = [] {
    const std::filesystem::path d =
        std::filesystem::temp_directory_path() / ("nyqvol-fuzz-" + std::to_string(::getpid()));
    std::filesystem::create_directories(d);
    return d;
  }();
  return dir;
}

/// Writes the input to scratchFolder()/name and returns the path.
inline std::filesystem::path writeInput(const std::string& name, const std::uint8_t* data, std::size_t size) {
  const std::filesystem::path path = scratchFolder() / name;
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(data), std::streamsize(size));
  return path;
}

/// Runs f; the exceptions the library documents for bad input (InputError, std::invalid_argument)
/// are the expected outcome. Anything else escapes, and libFuzzer reports it as a crash.
template <typename F>
void expectOnlyDocumentedErrors(F&& f) {
  try {
    f();
  } catch (const InputError&) {
  } catch (const std::invalid_argument&) {
  }
}

}  // namespace nyqvol::fuzz
