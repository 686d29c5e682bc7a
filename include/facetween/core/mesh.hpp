#pragma once
// A triangle mesh with per-vertex texture coordinates, as produced by the morphable model.

#include "facetween/core/geometry.hpp"

namespace facetween {

/// A triangle mesh. All per-vertex arrays have one row per vertex (#V rows).
/// - vertices: #V x 3, model units (the SFM's are millimetre-scale), y up, z towards the viewer
///   of a frontal face.
/// - triangles: #F x 3, 0-based, counter-clockwise seen from outside.
/// - uvs: #V x 2 in [0, 1], image convention: (0, 0) is the top-left corner of the texture image
///   and v grows downwards (as in glTF, in eos and in the SFM files; texel column u * width, row
///   v * height). OBJ stores 1 - v: the OBJ writer and reader flip it. May be empty.
/// - normals: #V x 3 unit vectors, or empty when not computed.
struct Mesh {
    MatrixX3f vertices;
    MatrixX3i triangles;
    MatrixX2f uvs;
    MatrixX3f normals;

    Eigen::Index vertex_count() const noexcept { return vertices.rows(); }
    Eigen::Index triangle_count() const noexcept { return triangles.rows(); }
};

}  // namespace facetween
