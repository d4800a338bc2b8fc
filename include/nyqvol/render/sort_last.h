/// @file sort_last.h
/// Sort-last rendering (issue 19, part 2's foundation): the domain's macro-cells split into boxes
/// by a k-d split, each box rendered on its own (RenderOptions::sampleCells: the whole domain's
/// lattices and steps, the other cells empty), and the partial images composited per pixel in
/// visibility order. Everything here runs in one process; an MPI transport hands the partial
/// images between ranks.
#pragma once

#include <nyqvol/core/image.h>
#include <nyqvol/data/volume.h>
#include <nyqvol/render/camera.h>
#include <nyqvol/render/ray_caster.h>

#include <glm/glm.hpp>

#include <vector>

namespace nyqvol {

/// Splits the cells [0, cells) into n boxes (n >= 1, at most the cell count) by a k-d split:
/// each box's longest axis, in proportion to the share of boxes on each side (n = a + b with
/// a = n / 2 taking the lower part), so the boxes hold about equal cell counts. Deterministic.
/// @throw std::invalid_argument for n < 1 or more boxes than cells.
std::vector<CellRegion> splitCells(glm::ivec3 cells, int n);

/// The macro-cell grid of a volume's domain (MacroCells::cellsFor(dims)).
glm::ivec3 domainCells(const Volume& volume);

/// Composites the renders of the boxes of a partition of the cells (parts[i] rendered with
/// sampleCells = boxes[i], premultiplied RGBA, one size) into the whole image: per pixel, the
/// parts in the order its ray enters their boxes (front to back; ties by index), each under the
/// ones before: C = C_front + (1 - A_front) C_back. Clip regions do not change the order (the
/// boxes are convex and disjoint along every ray).
/// @throw std::invalid_argument for no parts, sizes that differ, or as many boxes as parts not given.
Image compositeSortLast(const std::vector<Image>& parts, const std::vector<CellRegion>& boxes, const Volume& volume,
                        const Camera& camera);

}  // namespace nyqvol
