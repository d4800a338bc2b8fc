/// @file plugin_loader.h
/// (internal) Opens the plugins (plugin_api.h) on first use. A plugin is looked for in the folder
/// of libnyqvol itself (found with dladdr(): the build tree's src/, or the install prefix's
/// library folder, where the plugins lie beside it), then by the loader's own search (rpath,
/// LD_LIBRARY_PATH, the system's folders). The environment variable NYQVOL_PLUGIN_DIR, when set,
/// names the one folder searched instead. A static libnyqvol has them built in.
#pragma once

#include "plugins/plugin_api.h"

#include <filesystem>
#include <string>
#include <vector>

namespace nyqvol::plugins {

/// The folders searched, in order (empty: the loader's own search only).
std::vector<std::filesystem::path> pluginFolders();

/// The plugins' tables, opened once (a failed open is tried again next time). context says what
/// needed it ("reading 'x.dcm'"), format what it reads ("DICOM").
/// @throw InputError "<context>: <format> support (libnyqvol_<name>.so) is not installed: <why>"
const ImageFunctions& oiioPlugin(const std::string& context, const std::string& format);
const DicomFunctions& dicomPlugin(const std::string& context);
const VolumeReaderFunctions& niftiPlugin(const std::string& context);
const VolumeReaderFunctions& nrrdPlugin(const std::string& context);

/// The table of a plugin built into this library (builtin_plugins.cpp: a static libnyqvol and
/// nyqvol_internal), else nullptr (no_builtin_plugins.cpp: the shared libnyqvol). name: "oiio",
/// "dicom", "nifti", "nrrd".
const void* builtinPlugin(const std::string& name);

}  // namespace nyqvol::plugins
