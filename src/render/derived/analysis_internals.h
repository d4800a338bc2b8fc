/// @file analysis_internals.h
/// What the render part reaches of a VolumeAnalysis beyond its public getters: the chunked copy
/// (a type private to the library) and whether a piece of derived data is built yet.
#pragma once

#include "render/derived/chunked_grid.h"
#include "render/derived/derived_cache.h"

#include <nyqvol/render/volume_analysis.h>

#include <memory>

namespace nyqvol {

/// The chunked copy of the domain the fast integrator reads where the dense copy would exceed
/// kMaxDenseBytes (built on first use and kept, thread safe, like the public getters).
std::shared_ptr<const ChunkedGrid> chunkedVolume(const VolumeAnalysis& analysis);

/// Whether the analysis holds the value of `need` already (read under its lock).
bool holds(const VolumeAnalysis& analysis, const Need& need);

}  // namespace nyqvol
