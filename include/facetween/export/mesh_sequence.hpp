#pragma once
// The key frames of a morph as OBJ files (OUT/meshes/t0.0.obj ... t1.0.obj, each with its MTL
// and texture PNG), for tools that do not read glTF morph targets (paper: the 11 in-between
// models of the result figures, t = 0 to 1 by 0.1).

#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "facetween/core/geometry.hpp"
#include "facetween/core/image.hpp"
#include "facetween/core/mesh.hpp"

namespace facetween::exporter {

/// The file stem of key frame t among `all`: "t" and t with one decimal ("t0.3"), or more
/// decimals (up to 4) when one decimal would give two key frames the same name.
std::string key_frame_stem(float t, const std::vector<float>& all);

/// Writes, for each t[i], the in-between mesh v = (1 - t) a + t b (vertices interpolated, normals
/// recomputed area-weighted, uvs and triangles of `a`) as
///   folder/meshes/<stem>.obj + folder/meshes/<stem>.mtl   (stem: key_frame_stem, e.g. t0.3)
///   folder/meshes/textures/<stem>.png                     (map_Kd of that MTL)
/// `textures` holds one texture per t (the texture morph at t), a single texture shared by all
/// key frames (written once, as textures/texture.png), or none (no map_Kd). `folder` (normally
/// the job's staged OUT folder) must exist; meshes/ and meshes/textures/ are created. Every file
/// is written atomically. The PNGs are encoded on two threads.
/// Throws Error(internal) when b_vertices has another row count than a.vertices, a t is outside
/// [0, 1] or not finite, or textures.size() is neither 0, 1 nor t.size(); Error(output) naming
/// the file or folder that cannot be written.
void write_mesh_sequence(const std::filesystem::path& folder, const Mesh& a,
                         const MatrixX3f& b_vertices, const std::vector<float>& t,
                         const std::vector<Image>& textures);

/// Key frame i's texture into `out` (resized as needed). Called from two threads at once, each
/// with its own `out`.
using KeyFrameTexture = std::function<void(std::size_t i, Image& out)>;

/// The same with one texture per t, each made as it is written (`texture(i, out)`), so that no
/// more than two are held at a time.
void write_mesh_sequence_from(const std::filesystem::path& folder, const Mesh& a,
                              const MatrixX3f& b_vertices, const std::vector<float>& t,
                              const KeyFrameTexture& texture);

}  // namespace facetween::exporter
