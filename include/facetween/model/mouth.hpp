#pragma once
// Closing the mouth opening of a face model for drawing.

#include <Eigen/Core>

#include "facetween/core/geometry.hpp"

namespace facetween::model {

/// Triangles that close the hole of an open face mesh nearest to `point` (model units), e.g. the
/// SFM's mouth slit between the inner lips, so that the background does not show through the
/// lips. The hole's boundary loop (edges with one triangle) is ear-clipped in the x-y plane of
/// `vertices` (#V x 3, a frontal shape such as the mean); the triangles use existing vertices
/// only (their uvs and normals come from the lips) and are counter-clockwise seen from +z.
/// Returns #C x 3 (empty when no boundary loop other than the mesh's outer border exists).
MatrixX3i hole_cap(const MatrixX3f& vertices, const MatrixX3i& triangles,
                   const Eigen::Vector3f& point);

}  // namespace facetween::model
