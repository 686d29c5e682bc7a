#pragma once
// How real the part of a fused texture that no photo saw well looks: streaks (detail that runs
// one way, as a photo stretched over a surface seen edge-on gives) and missing or excess fine
// detail against the skin the photos did see.

#include <vector>

#include "facetween/core/image.hpp"
#include "facetween/texture/uv_raster.hpp"

namespace facetween::texture {

struct FillQuality {
    /// Gradient energy across the main direction over along it, in the filled region: the
    /// region's tiles' largest structure-tensor eigenvalues summed over their smallest, each tile
    /// with its own direction. 1 for detail without direction; streaks give several.
    double streak_ratio = 0;
    /// Fine-detail energy of the filled region over that of the well-seen skin: the median over
    /// tiles of the mean square of the high-passed luminance (less a Gaussian blur of 2 texels at
    /// 1024, scaled with the size), so eyes, brows and lips, a minority of the tiles, do not count.
    double detail_ratio = 0;
    int filled_tiles = 0, seen_tiles = 0;  ///< tiles of 32 x 32 texels at 1024 (scaled)
};

/// Measures `texture` (size x size RGB, the raster's) over two regions given per texel by
/// `seen` (the best confidence any photo had there, 0..1): filled where it is below 0.5, seen
/// skin where it is 0.7 or more; a tile counts for a region when at least half its face texels
/// are in it. Face texels within 3 blur radii of the face's UV border are left out (the step to
/// what lies outside the face would count as detail). Zeros where a region has no tile. Throws
/// Error(usage) for sizes that disagree.
FillQuality measure_fill(const Image& texture, const std::vector<float>& seen,
                         const UvRaster& raster);

}  // namespace facetween::texture
