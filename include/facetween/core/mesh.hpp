#pragma once
// A triangle mesh with per-vertex texture coordinates, as produced by the morphable model.

#include <string>
#include <vector>

#include "facetween/core/geometry.hpp"

namespace facetween {

/// A named part of a mesh (an eyeball, the mouth's interior): vertex_count rows from
/// first_vertex and triangle_count triangles from first_triangle, whose indices lie in the
/// part's own rows. The rows before every part's are the main surface's (the face).
struct MeshPart {
    std::string name;
    Eigen::Index first_vertex = 0, vertex_count = 0;
    Eigen::Index first_triangle = 0, triangle_count = 0;
};

/// A triangle mesh. All per-vertex arrays have one row per vertex (#V rows).
/// - vertices: #V x 3, model units (the SFM's are millimetre-scale), y up, z towards the viewer
///   of a frontal face.
/// - triangles: #F x 3, 0-based, counter-clockwise seen from outside.
/// - uvs: #V x 2 in [0, 1], image convention: (0, 0) is the top-left corner of the texture image
///   and v grows downwards (as in glTF, in eos and in the SFM files; texel column u * width, row
///   v * height). OBJ stores 1 - v: the OBJ writer and reader flip it. May be empty.
/// - normals: #V x 3 unit vectors, or empty when not computed.
/// - parts: named parts besides the main surface, in the order of their rows (the OBJ writer
///   makes each an object, the glTF writer a mesh and node of its own); usually empty.
struct Mesh {
    MatrixX3f vertices;
    MatrixX3i triangles;
    MatrixX2f uvs;
    MatrixX3f normals;
    std::vector<MeshPart> parts;

    Eigen::Index vertex_count() const noexcept { return vertices.rows(); }
    Eigen::Index triangle_count() const noexcept { return triangles.rows(); }
};

/// What is wrong with `mesh`'s parts, for a writer's message: a part out of order (its rows
/// before the previous part's end), rows outside the mesh, or a triangle using a vertex outside
/// its part's rows (or, for the main surface, a part's vertex); empty when nothing is.
std::string mesh_parts_problem(const Mesh& mesh);

}  // namespace facetween
