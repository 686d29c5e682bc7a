#pragma once
// Internal to the texture module: fine skin detail for the texels no photo saw well, made from
// the skin the photos did see (fuse_textures' last step).

#include <cstdint>
#include <vector>

#include "facetween/core/image.hpp"
#include "facetween/texture/uv_raster.hpp"

namespace facetween::texture::detail {

/// Replaces the fine detail of `color` (size x size RGB, filled everywhere) where `trust` (per
/// texel, 0..1: how much of its detail a photo really saw) is below 1: there the texture becomes
/// trust x itself + (1 - trust) x (its low frequencies + detail synthesised from seen skin).
/// The detail is the high-passed colour (less a Gaussian blur of 3 texels at 1024, scaled) of
/// patches of well-seen skin (trust 1 throughout, fine-detail energy within a factor of two of
/// the median patch's, so not an eye, brow or lip), each chosen among random candidates as the
/// one nearest in UV, laid with overlapping Hann windows whose sum of squares is normalised (so
/// the detail keeps its energy). Deterministic for a given `seed`. Texels outside the face are
/// left alone; nothing changes when fewer than 4 skin patches are seen.
void synthesise_skin_detail(Image& color, const std::vector<float>& trust, const UvRaster& raster,
                            std::uint32_t seed);

}  // namespace facetween::texture::detail
