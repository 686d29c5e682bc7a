#pragma once
// The UV rasteriser: for one mesh topology (triangles + uvs) and one texture size, which triangle
// covers each texel and where [paper: Morphed Texture Images; the isomap of eos, built once].

#include <cstdint>
#include <vector>

#include "facetween/core/mesh.hpp"

namespace facetween::texture {

/// Every texel's triangle and barycentric coordinates in the UV map. Texel (x, y) (column x, row
/// y, y down) has its centre at uv ((x + 0.5) / size, (y + 0.5) / size).
/// Build it once per (model, size) and reuse it for every photo and frame: it depends only on
/// the topology and the uvs, not on the fitted shape.
struct UvRaster {
    int size = 0;
    std::vector<std::int32_t> triangle;  ///< size * size, row-major; -1 = no face at this texel
    std::vector<float> bary;             ///< size * size * 3, weights of the triangle's 3 corners
    std::int64_t triangle_count = 0;     ///< #F of the mesh it was built from (checked on use)
    std::int64_t vertex_count = 0;       ///< #V of the mesh it was built from (checked on use)
    std::int64_t face_texels = 0;        ///< texels with a triangle: the face's UV area

    bool covers(std::size_t texel) const noexcept { return triangle[texel] >= 0; }
};

/// Rasterises the triangles of `mesh` (#F x 3) in UV space (uvs #V x 2, image convention) at
/// size x size texels. Where triangles overlap in UV, the later one wins.
/// Throws Error(usage) when size is outside 16..8192, and Error(model) when the mesh has no uvs,
/// uvs and vertices differ in count, a uv is not finite, or a triangle index is out of range.
UvRaster build_uv_raster(const Mesh& mesh, int size);

}  // namespace facetween::texture
