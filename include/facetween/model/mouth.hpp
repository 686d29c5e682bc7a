#pragma once
// Closing the mouth opening of a face model for drawing.

#include <optional>
#include <vector>

#include <Eigen/Core>

#include "facetween/core/geometry.hpp"
#include "facetween/model/face_model.hpp"

namespace facetween::model {

/// The boundary loops of a triangle mesh: chains of the edges that belong to one triangle only,
/// each an ordered list of vertices (in the direction of the triangle that owns each edge).
std::vector<std::vector<int>> boundary_loops(const MatrixX3i& triangles);

/// The boundary loop of a hole of an open face mesh nearest to `point` (model units), other
/// than the outer border (the longest loop), ordered counter-clockwise in the x-y plane of
/// `vertices`; empty when the mesh has no such hole.
std::vector<int> hole_loop(const MatrixX3f& vertices, const MatrixX3i& triangles,
                           const Eigen::Vector3f& point);

/// Triangles that close the hole of an open face mesh nearest to `point` (model units), e.g. the
/// SFM's mouth slit between the inner lips, so that the background does not show through the
/// lips. The hole's boundary loop (edges with one triangle) is ear-clipped in the x-y plane of
/// `vertices` (#V x 3, a frontal shape such as the mean); the triangles use existing vertices
/// only (their uvs and normals come from the lips) and are counter-clockwise seen from +z.
/// Returns #C x 3 (empty when no boundary loop other than the mesh's outer border exists).
MatrixX3i hole_cap(const MatrixX3f& vertices, const MatrixX3i& triangles,
                   const Eigen::Vector3f& point);

/// The centroid, on the mean shape, of the inner-lip landmarks (ibug 61-68) that `face` maps to
/// vertices; nothing when it maps none.
std::optional<Eigen::Vector3f> inner_lip_centre(const FaceModel& face);

/// The cap of `face`'s mouth slit: hole_cap on the mean shape at inner_lip_centre (empty when
/// the model maps no inner-lip landmark or has no hole there).
MatrixX3i mouth_cap(const FaceModel& face);

}  // namespace facetween::model
