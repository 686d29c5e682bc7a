#pragma once
// glTF 2.0 binary (OUT/morph.glb) of the morph: mesh A with one morph target to mesh B and an
// animation of its weight, so that any glTF viewer plays the interpolation of the paper's
// "Interpolation of Mesh Coordinates" section (v(w) = a + w (b - a), w = t).

#include <filesystem>

#include "facetween/core/geometry.hpp"
#include "facetween/core/image.hpp"
#include "facetween/core/mesh.hpp"

namespace facetween::exporter {

struct GlbInput {
    /// Mesh A: vertices (#V x 3), triangles (#F x 3), uvs (#V x 2, image convention, as glTF;
    /// may be empty: then no texture is written), normals (#V x 3; computed when empty).
    Mesh a;
    /// Mesh B on the same topology: vertices (#V x 3) and normals (#V x 3; computed when empty).
    MatrixX3f b_vertices;
    MatrixX3f b_normals;
    /// The face texture (RGB or RGBA), embedded as PNG; none when empty.
    Image texture;
    /// The animation: weight 0 at 0 s, 1 at duration_s / 2, 0 again at duration_s (linear).
    double duration_s = 2.0;
    /// Scale from model units to glTF metres, set on the node (the SFM is in millimetres).
    double metres_per_unit = 0.001;
};

/// Writes `input` as one GLB file atomically: a scene with one node and one mesh (POSITION,
/// NORMAL, TEXCOORD_0, 16- or 32-bit indices) for the face and one more for each of a's parts
/// (Mesh::parts: the eyes, the mouth), each with morph target "B" (POSITION and NORMAL deltas
/// b - a) and weights [0], an animation "morph" of every node's weights 0 -> 1 -> 0, a matte
/// material (metallic 0, roughness 0.8) whose base colour is the embedded PNG texture.
/// The file passes the Khronos glTF validator with no errors (tests/export checks this).
/// Throws Error(internal) when the meshes are inconsistent (row counts, triangle indices outside
/// [0, #V), non-finite values, duration not positive), Error(output) naming `path` when it cannot
/// be written.
void write_glb(const std::filesystem::path& path, const GlbInput& input);

}  // namespace facetween::exporter
