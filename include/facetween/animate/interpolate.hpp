#pragma once
// Interpolation of mesh coordinates (paper: Interpolation of Mesh Coordinates): both meshes
// share the model's topology, so an in-between mesh is a per-vertex linear blend.

#include "facetween/core/geometry.hpp"

namespace facetween::animate {

/// out = (1 - t) a + t b, vertex by vertex. a, b and out are #V x 3 (model units); out must
/// already have a.rows() rows (nothing is allocated: this runs once per frame). t = 0 gives a
/// and t = 1 gives b exactly; t outside [0, 1] extrapolates. out may alias a or b.
/// Throws Error(internal) when the row counts differ.
void interpolate_vertices(const MatrixX3f& a, const MatrixX3f& b, float t, MatrixX3f& out);

}  // namespace facetween::animate
