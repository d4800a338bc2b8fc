/// @file io.h
/// File helpers: whole-file reads with clear errors and the temporary-file-then-rename rule.
#pragma once

#include <nyqvol/fwd.h>

#include <filesystem>
#include <functional>
#include <string>
#include <string_view>

namespace nyqvol {

/// Reads a whole file. @throw InputError "'<path>': cannot open (...)" and similar.
std::string readFile(const std::filesystem::path& path);

/// Throws InputError unless path's folder exists and is a folder ("output folder '<dir>' does not exist").
void checkOutputFolder(const std::filesystem::path& path);

/// A temporary name beside path that keeps its extension (so format-by-extension writers work):
/// FOLDER/.STEM.tmp-PID-N.EXT
std::filesystem::path temporaryPathFor(const std::filesystem::path& path);

/// Calls write(temporary) then renames the temporary onto path; on any exception the temporary
/// is removed and the exception rethrown, so no partial file is left behind.
void writeAtomically(const std::filesystem::path& path,
                     const std::function<void(const std::filesystem::path&)>& write);

/// Called with each temporary file writeAtomically() creates, and again when it is renamed or
/// removed: lets an application delete unfinished temporaries when it is interrupted (the CLI's
/// SIGINT handler). Hooks must be set before any writing starts; null turns them off.
using TemporaryFileHook = void (*)(const std::filesystem::path&);
void setTemporaryFileHooks(TemporaryFileHook created, TemporaryFileHook finished);

/// Calls the hooks for a temporary a writer made itself, e.g. the folder writeReport() fills
/// before renaming it into place (a hook receiving a folder removes it with its contents).
void temporaryCreated(const std::filesystem::path& path);
void temporaryFinished(const std::filesystem::path& path);

/// Writes text to path atomically. @throw InputError naming the path.
void writeTextFile(const std::filesystem::path& path, std::string_view text);

}  // namespace nyqvol
