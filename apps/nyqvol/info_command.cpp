#include "info_command.h"

#include <nyqvol/data/dicom.h>
#include <nyqvol/output/info_json.h>
#include <nyqvol/render/sampling_summary.h>
#include <nyqvol/theory/presets.h>
#include <nyqvol/theory/transfer_function.h>

#include <nlohmann/json.hpp>

#include <cstdio>
#include <iostream>
#include <vector>

namespace nyqvol::app {

void addInfoCommand(CLI::App& app, InfoArgs& info) {
  CLI::App* infoCmd = app.add_subcommand("info",
                                         "Print a volume's dims, spacing, value range, grids and memory; "
                                         "with --tf, the Nyquist estimates");
  addVolumeOptions(infoCmd, info.volume);
  infoCmd->add_flag("--json", info.json, "Print JSON");
  infoCmd->add_option("--tf", info.tf, "Transfer function (file or preset): also print v_g, max|f'|, v_h, steps");
  infoCmd->add_option("--oversample", info.oversample, "Oversampling factor q")->capture_default_str();
  infoCmd->add_option("--window", info.window, "Max-filter window W in voxels")->capture_default_str();
  infoCmd->add_option("--min-step", info.minStep, "Smallest step in voxels")->capture_default_str();
  infoCmd->add_option("--tf-bandwidth", info.tfBandwidth, "Override v_g (cycles per data unit)");
}

namespace {

void printVolume(const Volume& v) {
  std::printf("name           %s\n", v.name().c_str());
  std::printf("file           %s\n", v.sourcePath().string().c_str());
  std::printf("grid           %s\n", v.gridName().c_str());
  if (!v.gridsInFile().empty()) {
    std::string names;
    for (const auto& g : v.gridsInFile()) names += (names.empty() ? "" : ", ") + g.name + " (" + g.valueType + ")";
    std::printf("grids in file  %s\n", names.c_str());
  }
  if (!v.loadNote().empty()) std::printf("loaded as      %s\n", v.loadNote().c_str());
  std::printf("dims           %d x %d x %d\n", v.dims().x, v.dims().y, v.dims().z);
  std::printf("index min      %d, %d, %d\n", v.indexMin().x, v.indexMin().y, v.indexMin().z);
  std::printf("spacing        %g, %g, %g\n", v.spacing().x, v.spacing().y, v.spacing().z);
  std::printf("origin         %g, %g, %g\n", v.origin().x, v.origin().y, v.origin().z);
  std::printf("value range    %g .. %g\n", v.minValue(), v.maxValue());
  std::printf("background     %g\n", v.background());
  std::printf("active voxels  %llu\n", (unsigned long long)v.activeVoxelCount());
  std::printf("memory         %.2f MB\n", double(v.memoryBytes()) / 1e6);
  if (v.mapped())
    std::printf("mapped         %.2f MB of the file (read through a memory map)\n", double(v.mappedBytes()) / 1e6);
}

void printNyquist(const InfoArgs& a, const SamplingSummary& nyq) {
  std::printf("\nNyquist (q = %g, W = %d, min step %g)\n", a.oversample, a.window, a.minStep);
  std::printf("v_g            %.6g cycles per data unit (transfer function)\n", nyq.tfBandwidth);
  std::printf("max|f'|        %.6g data units per voxel\n", nyq.maxGradient);
  std::printf("v_h            %.6g cycles per voxel (eq. 13: v_g max|f'|)\n", nyq.vh);
  std::printf("global step    %.6g voxels\n", nyq.globalStep);
  std::printf("v_f            %.6g cycles per voxel (data)\n", nyq.dataBandwidth);
  std::printf("kraus step     %.6g voxels (pi v_f v_g)\n", nyq.krausStep);
  std::printf("filtered |f'|  p0 %.4g  p50 %.4g  p90 %.4g  p99 %.4g  max %.4g\n", nyq.filteredPercentiles[0],
              nyq.filteredPercentiles[1], nyq.filteredPercentiles[2], nyq.filteredPercentiles[3],
              nyq.filteredPercentiles[4]);
  std::printf("samples / ray  global %.0f  kraus %.0f  adaptive %.1f  (a ray of %.0f voxels)\n",
              nyq.globalSamplesPerRay, nyq.krausSamplesPerRay, nyq.adaptiveSamplesPerRay, nyq.rayLengthVoxels);
  std::printf("\nBounds per macro-cell (%llu empty, %llu constant, %llu stepped)\n", (unsigned long long)nyq.emptyCells,
              (unsigned long long)nyq.constantCells, (unsigned long long)nyq.steppedCells);
  std::printf("paper          v_g m: %.4g samples per voxel over the non-empty cells\n", nyq.paperCellSamplesPerVoxel);
  std::printf("composite      max(v_f, v_g(I) m): %.4g samples per voxel; v_h median %.4g, max %.4g cycles per voxel\n",
              nyq.compositeSamplesPerVoxel, nyq.compositeMedianFrequency, nyq.compositeMaxFrequency);
  std::printf("v_g(I)         largest %.6g cycles per data unit (table built in %.1f ms)\n", nyq.maxLocalTfBandwidth,
              1e3 * nyq.rangeTableSeconds);
}

nlohmann::ordered_json seriesJson(const std::vector<DicomSeriesInfo>& list) {
  nlohmann::ordered_json out = nlohmann::ordered_json::array();
  for (const DicomSeriesInfo& s : list)
    out.push_back({{"uid", s.uid},
                   {"description", s.description},
                   {"modality", s.modality},
                   {"files", s.files},
                   {"dims", {s.dims.x, s.dims.y, s.dims.z}},
                   {"spacing_mm", {s.spacingMm.x, s.spacingMm.y, s.spacingMm.z}},
                   {"transfer_syntax", s.transferSyntax},
                   {"problem", s.problem}});
  return out;
}

void printSeries(const std::vector<DicomSeriesInfo>& list) {
  std::printf("DICOM series   %zu\n", list.size());
  for (const DicomSeriesInfo& s : list) {
    std::printf("  %s  %s  '%s'  %d files  %d x %d x %d  spacing %g, %g, %g mm  %s\n", s.uid.c_str(),
                s.modality.c_str(), s.description.c_str(), s.files, s.dims.x, s.dims.y, s.dims.z, s.spacingMm.x,
                s.spacingMm.y, s.spacingMm.z, s.transferSyntax.c_str());
    if (!s.problem.empty()) std::printf("    not loadable: %s\n", s.problem.c_str());
  }
}

}  // namespace

int runInfo(const InfoArgs& a) {
  // A DICOM folder is listed first; with several series and no --series, the list is the answer.
  std::optional<std::vector<DicomSeriesInfo>> series;
  if (isDicomInput(a.volume.path)) series = listDicomSeries(a.volume.path, a.volume.skipBadDicom);
  if (series && series->size() > 1 && a.volume.series.empty()) {
    if (a.json) {
      nlohmann::ordered_json j;
      j["file"] = a.volume.path;
      j["dicom_series"] = seriesJson(*series);
      std::cout << j.dump(2) << "\n";
    } else {
      printSeries(*series);
      std::printf("(several series: pass --series UID to load one)\n");
    }
    return 0;
  }
  const Volume v = loadFromArgs(a.volume);
  nlohmann::ordered_json j = nlohmann::ordered_json::parse(volumeInfoJson(v));
  if (series) j["dicom_series"] = seriesJson(*series);
  std::optional<SamplingSummary> nyq;
  if (!a.tf.empty()) {
    const TransferFunction tf = TransferFunction::load(resolveTransferFunction(a.tf));
    nyq = summarizeSampling(RayCaster(v, tf), a.oversample, a.window, a.minStep, a.tfBandwidth);
    j["nyquist"] =
        nlohmann::ordered_json::parse(samplingSummaryJson({tf.name(), a.oversample, a.window, a.minStep}, *nyq));
  }
  if (a.json) {
    std::cout << j.dump(2) << "\n";
    return 0;
  }
  printVolume(v);
  if (series) printSeries(*series);
  if (nyq) printNyquist(a, *nyq);
  return 0;
}

}  // namespace nyqvol::app
