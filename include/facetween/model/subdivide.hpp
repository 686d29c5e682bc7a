#pragma once
// Finer copies of a face model by edge splitting: the Surrey Face Model also comes at 16759 and
// 29587 vertices (licensed files), and the paper's Table 1 measures all three resolutions; where
// the finer files are absent, a subdivision of the 3448-vertex model has exactly their size.

#include <array>
#include <vector>

#include <Eigen/Core>

#include "facetween/core/geometry.hpp"
#include "facetween/model/face_model.hpp"
#include "facetween/model/morphable_model.hpp"

namespace facetween::model {

/// The result of split_longest_edges: which vertices each new vertex lies between, and the
/// refined triangles.
struct EdgeSplits {
    /// New vertex V + i is the midpoint of parents[i][0] and parents[i][1]; both are below V + i
    /// (they may be new vertices themselves), so one pass in order computes any per-vertex array.
    std::vector<std::array<int, 2>> parents;
    MatrixX3i triangles;  ///< #F' x 3, counter-clockwise like the input, grouped by input triangle
};

/// The edge splits that take the mesh (`vertices` #V x 3, `triangles` #F x 3, 0-based, CCW) to
/// exactly `vertex_count` vertices, longest edge first (see subdivide below for the rule and
/// what it guarantees). Throws Error(usage) when vertex_count < #V; Error(model) when an index
/// is out of range, a triangle repeats a vertex or an edge is shared by more than two triangles.
EdgeSplits split_longest_edges(const MatrixX3f& vertices, const MatrixX3i& triangles,
                               Eigen::Index vertex_count);

/// The model refined by edge splits until it has exactly `vertex_count` vertices.
///
/// How: longest edge first. The edge that is longest in the mean shape (ties broken by the
/// smaller vertex index pair) is split at its midpoint, which bisects each of its one or two
/// triangles through the opposite corner; repeated until the count is reached, so each split
/// adds exactly one vertex. The edge split is always the longest of the whole mesh, hence the
/// longest of every triangle it bisects: this is Rivara's longest-edge bisection, under which no
/// angle ever falls below half the smallest angle of the triangle it came from, and the large
/// triangles are refined first (the edge lengths become more even).
///
/// What is kept: vertices 0 .. V-1 keep their indices and data (so landmark mappings and
/// contour vertex lists stay valid); new vertices are appended in the order they are made. A new
/// vertex is the average of its edge's two end vertices in every per-vertex array (mean, every
/// basis column, every blendshape, uvs), so every shape instance of the result is the subdivision
/// of the same instance of `model` (instance(alpha, psi) at the new vertices is the average of
/// its end vertices). The eigenvalues and names are unchanged; the basis columns are no longer
/// orthonormal (interpolated rows). Triangles stay counter-clockwise and the pieces of each input
/// triangle are stored together, in the input's triangle order (so the mesh keeps the input's
/// locality, which renderers that process triangles in order benefit from). Boundary edges stay
/// boundary edges, so the number of boundary loops (the outline, the mouth slit) and the Euler
/// characteristic are unchanged.
///
/// Throws Error(usage) when vertex_count < model.vertex_count(); Error(model) when the mesh
/// has an edge shared by more than two triangles, a triangle with a repeated vertex, or
/// inconsistently sized arrays.
MorphableModel subdivide(const MorphableModel& model, Eigen::Index vertex_count);

/// The same for a whole model folder's contents: the morphable model subdivided as above, the
/// landmark mapping and the contours unchanged (old indices are kept), the edge topology rebuilt
/// for the new triangles (edge_topology), `dir` unchanged.
FaceModel subdivide(const FaceModel& model, Eigen::Index vertex_count);

/// Every edge of `triangles` (#F x 3, 0-based) with its one or two faces (the second -1 on a
/// boundary), end vertices in increasing order, edges sorted by end vertices. Throws
/// Error(model) when an edge has more than two faces.
EdgeTopology edge_topology(const MatrixX3i& triangles);

}  // namespace facetween::model
