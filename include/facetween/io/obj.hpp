#pragma once
// Wavefront OBJ meshes with an MTL material, as the export stage writes them for every key frame
// (meshes/t0.0.obj ... t1.0.obj) and as Blender, MeshLab and the SFM reference mesh read them.
//
// Our uvs use the image convention (v = 0 at the top of the texture, as glTF and the SFM files);
// OBJ texture coordinates are bottom-up, so the writer stores 1 - v and the reader flips it back.

#include <filesystem>
#include <string>
#include <string_view>

#include "facetween/core/mesh.hpp"

namespace facetween::io {

/// Writes `mesh` as OBJ text at `obj` and an MTL file beside it (same stem, `.mtl`), both
/// atomically (temporary file + rename):
/// - `mtllib STEM.mtl`, `usemtl face`, then `v x y z` (#V), `vt u 1-v` (#V, when mesh.uvs is not
///   empty), `vn x y z` (#V, when mesh.normals is not empty), and one `f a/a/a b/b/b c/c/c` per
///   triangle (1-based; `a/a`, `a//a` or `a` when uvs and/or normals are absent).
///   Numbers are printed with the shortest text that reads back to the same float.
/// - the MTL defines material `face` (white diffuse, no specular); when `texture_png` is not
///   empty it adds `map_Kd texture_png` (a path relative to the OBJ's folder, written as given).
/// Throws Error(internal) when the mesh is inconsistent (uvs / normals with a row count other
/// than #V, a triangle index outside [0, #V)), Error(output) naming the file when a file cannot
/// be written (then neither the OBJ nor the MTL is left half-written).
void write_obj(const std::filesystem::path& obj, const Mesh& mesh,
               const std::string& texture_png = "");

/// The OBJ text write_obj writes for `mesh` (`mtl_name` is the file named by `mtllib`; none when
/// empty). For callers that keep the text in memory (benchmarks, archives).
std::string format_obj(const Mesh& mesh, const std::string& mtl_name = "");

/// Reads an OBJ mesh: the subset write_obj writes, and plain `v` / `f` files (such as the SFM's
/// sfm_reference.obj). Supported: `v x y z [w | r g b]`, `vt u v [w]`, `vn x y z`, and `f` with
/// 3 or more corners `v`, `v/vt`, `v//vn` or `v/vt/vn` (1-based or negative = relative indices;
/// polygons are split into a triangle fan). Comments, blank lines and `mtllib`, `usemtl`, `o`,
/// `g`, `s`, `l`, `p`, `vp` statements are ignored.
/// Texture coordinates and normals are per vertex in Mesh, so a vertex used with two different
/// `vt` (or `vn`) values (a UV seam) is refused; uvs (normals) are filled only when every face
/// corner has one. uvs are flipped back to the image convention (v = 1 - vt.v).
/// Throws Error(input) naming `file:line` on malformed content (an unknown statement, a number
/// that does not parse or is not finite, a missing coordinate, an index of 0 or outside the
/// elements defined so far, faces of fewer than 3 corners, corners with and without vt / vn mixed,
/// a seam) and Error(input) naming the file when it is missing, unreadable, larger than 1 GiB,
/// or has no vertex.
Mesh read_obj(const std::filesystem::path& obj);

/// Parses OBJ text (see read_obj); `name` is used in the messages.
Mesh parse_obj(std::string_view text, const std::string& name);

}  // namespace facetween::io
