#pragma once
// The viewer's scene: what `facetween view` needs to morph a face live, saved by `facetween
// morph` as OUT/viewer/ (format in docs/VIEWER.md). [paper: Interpolation of Mesh Coordinates,
// Morphed Texture Images: the two end meshes and textures the in-betweens are made from.]

#include <array>
#include <filesystem>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "facetween/core/geometry.hpp"
#include "facetween/core/image.hpp"
#include "facetween/core/light.hpp"
#include "facetween/core/mesh.hpp"

namespace facetween::io {

/// Both ends of one morph. a and b: #V x 3 vertices (model units) of the meshes of photo A and
/// B on one topology: triangles #F x 3 (0-based, CCW), uvs #V x 2 (image convention, v = 0 at
/// the top). mouth_cap: triangles drawn over the mouth slit besides `triangles` (drawing only:
/// normals come from `triangles`; may be empty). texture_a / texture_b: the fused RGB textures
/// (square, same size). uv_landmarks_a / _b: the 68 landmarks of each photo in uv (image
/// convention, [0, 1]), the texture morph's control points. framing: the camera framing of both
/// meshes (as in the rendered frames). albedo_a / _b: the same textures with the photos' light
/// divided out (texture/light.hpp), in photo A's exposure; texture_a / _b are these with each
/// photo's own light put back. lights: each photo's light in its camera frame, light_frames the
/// rotation of that frame from model space. Albedos and lights are absent (empty) for a job run
/// without the light stage. parts: the eyes and the mouth's interior, whose rows follow the
/// skin's in a, b, uvs and triangles (the skin's triangles then leave out the eyes' openings;
/// the mouth cap is drawn only without a "mouth" part); empty for a job without them.
/// A part of the face besides the skin (model/face_parts.hpp: an eyeball, the mouth's interior):
/// its vertices and triangles are rows of the scene's (MeshPart); patch: its square of the
/// textures (uv, image convention), which the texture morph holds still (several parts may
/// share one).
struct ScenePart : MeshPart {
    Rect patch;
};

/// The corners of the parts' patches (uv), the points the texture morph holds still.
std::vector<Eigen::Vector2f> part_patch_corners(const std::vector<ScenePart>& parts);

struct Scene {
    MatrixX3f a, b;
    MatrixX3i triangles;
    MatrixX3i mouth_cap;
    MatrixX2f uvs;
    Image texture_a, texture_b;
    Image albedo_a, albedo_b;
    std::array<ShLight, 2> lights;
    std::array<Eigen::Matrix3f, 2> light_frames{Eigen::Matrix3f::Identity(),
                                                Eigen::Matrix3f::Identity()};
    bool has_albedo() const noexcept { return !albedo_a.empty() && !albedo_b.empty(); }
    std::vector<Eigen::Vector2f> uv_landmarks_a, uv_landmarks_b;
    Framing framing;
    std::vector<ScenePart> parts;
};

/// What is drawn of `scene` (and exported): the skin's triangles, the mouth cap unless a part
/// named "mouth" is drawn, then the parts (none when `parts` is false).
MatrixX3i drawn_triangles(const Scene& scene, bool parts = true);
/// The scene's parts with their triangles' rows in drawn_triangles(scene) (empty when `parts`
/// is false).
std::vector<MeshPart> drawn_parts(const Scene& scene, bool parts = true);

/// Writes `scene` into folder `dir` (created if missing): scene.json, a.bin, b.bin,
/// triangles.bin, mouth_cap.bin (when there is a cap), uvs.bin, texture_a.png, texture_b.png,
/// albedo_a.png and albedo_b.png with the lights in scene.json (when there are albedos)
/// (docs/VIEWER.md). Throws Error(internal) for inconsistent shapes, Error(output) when a file
/// cannot be written.
void write_scene(const std::filesystem::path& dir, const Scene& scene);

/// Reads the scene written by write_scene. Every count, size and index is checked (the folder
/// is untrusted): Error(input) naming the file for a missing, truncated or inconsistent file,
/// an index out of range or a non-finite value.
Scene read_scene(const std::filesystem::path& dir);

}  // namespace facetween::io
