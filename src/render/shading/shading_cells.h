/// @file shading_cells.h
/// Per macro-cell rates of the shading term (theory/shading_bandwidth.h): how fast the world
/// normal turns and how fast |grad f| changes where the fade is under way, from the Hessian of
/// the dense volume; internal to the render part.
#pragma once

#include <nyqvol/data/sampler.h>
#include <nyqvol/theory/transfer_function.h>

#include <glm/glm.hpp>

#include <vector>

namespace nyqvol {

/// Per cell of MacroCells(grid) (same order and footprint: the cell's voxels and one around),
/// (turn, gradient) as ShadingRates holds them, from central differences at the voxels:
///   turn     = max |(I - n n^T) normalMatrix H|_F / |normalMatrix g| over voxels with
///              |g| >= threshold / 2 (n the world normal: the part of H that turns it),
///   gradient = max |H|_F over voxels with |g| in [threshold / 2, 3 threshold],
/// g and H the index-space gradient and Hessian (the margins cover points between voxels). With
/// a transfer function, only voxels where tau > 0 somewhere over the values their stencil reads
/// count (a sample with tau = 0 emits nothing to shade). A cell with neither is unshaded or
/// evenly shaded: its term is 0. TBB-parallel, deterministic.
std::vector<glm::vec2> shadingCellRates(const DenseGrid& grid, const glm::dmat3& normalMatrix, double threshold,
                                        const TransferFunction* tf = nullptr, double fraction = 1.0);

}  // namespace nyqvol
