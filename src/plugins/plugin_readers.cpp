// The readers whose libraries live in plugins, as libnyqvol declares them (readers.h,
// dicom_io.h, nyqvol/data/dicom.h): each opens its plugin (plugin_loader.h) and calls it.
#include "data/dicom_io.h"
#include "data/format_names.h"
#include "data/readers.h"
#include "plugins/plugin_loader.h"

namespace nyqvol {

namespace readers {

Volume loadNrrd(const std::filesystem::path& path, const LoadOptions& options) {
  return plugins::nrrdPlugin("reading " + quoted(path)).load(path, options);
}

Volume loadNifti(const std::filesystem::path& path, const LoadOptions& options) {
  return plugins::niftiPlugin("reading " + quoted(path)).load(path, options);
}

Volume loadTiffStack(const std::filesystem::path& path, const LoadOptions& options) {
  return plugins::oiioPlugin("reading " + quoted(path), "TIFF").loadTiffStack(path, options);
}

}  // namespace readers

Volume loadDicom(const std::filesystem::path& path, const LoadOptions& options) {
  return plugins::dicomPlugin("reading " + readers::quoted(path)).loadDicom(path, options);
}

std::vector<DicomSeriesInfo> listDicomSeries(const std::filesystem::path& path, bool skipBadFiles) {
  return plugins::dicomPlugin("reading " + readers::quoted(path)).listDicomSeries(path, skipBadFiles);
}

std::vector<DicomSeriesInfo> listDicomSeries(const std::filesystem::path& path) { return listDicomSeries(path, false); }

}  // namespace nyqvol
