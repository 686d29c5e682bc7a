#pragma once
// Delaunay triangulation of 2D point sets [paper: Morphed Texture Images; Fig. 7, the 2D morph].

#include <vector>

#include <Eigen/Core>

#include "facetween/core/geometry.hpp"

namespace facetween::morph {

/// Delaunay triangulation (OpenCV Subdiv2D) of `points` (any 2D unit, e.g. pixels).
/// Returns #T x 3 0-based indices into `points`, each triangle with positive signed area
/// (e1.x * e2.y - e1.y * e2.x > 0): counter-clockwise when y points up, clockwise on screen. A
/// point that coincides with an earlier one (within about 1e-4 of the bounding-box size) is left
/// out: no triangle refers to it. Throws Error(usage) when there are fewer than 3 points, a
/// coordinate is not finite, or all points lie on one line (no triangle).
MatrixX3i delaunay_triangulation(const std::vector<Eigen::Vector2f>& points);

}  // namespace facetween::morph
