// A static libnyqvol (and nyqvol_internal): every plugin's objects are linked in, so their tables
// are called directly and no file is opened.
#include "plugins/plugin_loader.h"

namespace nyqvol::plugins {

const void* builtinPlugin(const std::string& name) {
  if (name == "oiio") return nyqvolOiioPlugin();
  if (name == "dicom") return nyqvolDicomPlugin();
  if (name == "nifti") return nyqvolNiftiPlugin();
  if (name == "nrrd") return nyqvolNrrdPlugin();
  return nullptr;
}

}  // namespace nyqvol::plugins
