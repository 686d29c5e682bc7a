#pragma once
// Fusion and hole filling of the two photo textures: what one photo cannot see comes from the
// other, then from the left/right symmetric texel, then from a pull-push fill (or inpainting)
// [paper: Morphed Texture Images; goes beyond it: eos leaves these texels black].

#include <vector>

#include "facetween/core/image.hpp"
#include "facetween/core/mesh.hpp"
#include "facetween/texture/extract.hpp"
#include "facetween/texture/uv_raster.hpp"

namespace facetween::texture {

/// The left/right mirror of every vertex: the vertex of `mean_shape` (#V x 3, model units,
/// symmetric about a plane x = const) nearest to the vertex mirrored in x about the mean x.
/// Result: #V entries, each a vertex index. Throws Error(model) for an empty or non-finite mesh.
std::vector<int> build_symmetry_map(const Mesh& mean_shape);

/// How the texels that neither photo nor the mirror gives are synthesised.
enum class HoleFill {
    pull_push,  ///< pull-push pyramid (smooth, linear time; default)
    telea,      ///< OpenCV's Telea inpainting (cv::inpaint; about 50x slower at 1024 x 1024)
};

struct FuseOptions {
    /// A texel's own sample counts fully from this confidence up (0..1]; below, it is blended
    /// with the other photo's sample, then the mirrored one, in proportion.
    float full_confidence = 0.35f;
    /// Texels whose photo plus mirror weight stays below this (0..1) are synthesised (counted as
    /// inpainted); with pull_push the weight ramps smoothly to 0 below it, so that the fill blends
    /// into what was seen.
    float inpaint_below = 0.5f;
    /// A weakly seen sample (photo weight below 1) whose colour differs by this much or more
    /// (grey levels, largest channel) from what the fully seen texels around it predict (their
    /// pull-push fill) is dropped; up to half of it, kept; smoothly in between. It keeps the
    /// backdrop, hair or an ear that a photo shows next to the face outline out of the cheeks.
    /// 0 turns it off.
    float outlier_difference = 64.0f;
    HoleFill hole_fill = HoleFill::pull_push;
    /// Telea inpainting radius in texels at 1024 x 1024 (scaled with the size), 1..32; used only
    /// with HoleFill::telea.
    int inpaint_radius = 4;
    /// Texels outside the face are filled too (pull_push: the smooth extension of the face
    /// colours; telea: the nearest face colour), so that filtering at the UV border never picks
    /// up black.
    bool fill_outside = true;
    /// Where no photo saw a texel's detail (photo confidence below 0.6, and no mirrored sample
    /// seen better), its fine detail is synthesised from patches of the skin the photos saw
    /// (the low frequencies stay the fill's): no smear, no streaks of stretched samples.
    bool skin_detail = true;
    /// The other photo's samples are shifted by the smooth difference between the photos where
    /// both see well, and the mirrored samples by theirs from the photos' (a membrane, the smooth
    /// part of Poisson blending), so where one source takes over from another there is no seam
    /// of exposure, white balance or shading.
    bool seamless = true;

    /// Throws Error(usage) for a value out of range.
    void validate() const;
};

struct FusedTextures {
    Image a, b;  ///< size x size RGB, no holes
    /// Fraction of the face UV area taken from a real photo sample (this photo or the other, at
    /// the same texel) rather than synthesised (mirrored or inpainted): the mean over face
    /// texels of the photo weight, in [0, 1].
    double coverage_a = 0, coverage_b = 0;
    /// Fractions of the face UV area that were inpainted.
    double inpainted_a = 0, inpainted_b = 0;
};

/// Per texel (size * size, row-major), the weight in [0, 1] that fuse_textures gives to real
/// photo samples for texture `own`: its own sample, then the other photo's where its own is weak,
/// less the weakly seen samples that disagree with their surroundings (outlier_difference); 0
/// outside the face. Its mean over the face texels is FusedTextures::coverage_a (own = a).
/// Throws Error(usage) for bad options or textures of another size than `raster`.
std::vector<float> photo_weight(const ExtractedTexture& own, const ExtractedTexture& other,
                                const UvRaster& raster, const FuseOptions& options = {});

/// Fills each texture's unseen texels: from the other photo weighted by confidence, then from
/// the symmetric texel (through `symmetry`, see build_symmetry_map, and the mesh's triangles and
/// uvs), then by a pull-push pyramid fill (or OpenCV's Telea inpainting, see HoleFill). Weights
/// ramp smoothly, so there are no seams. The two textures are filled in parallel.
/// Throws Error(usage) when sizes or topology disagree with `raster`, or for bad options.
FusedTextures fuse_textures(const ExtractedTexture& a, const ExtractedTexture& b,
                            const UvRaster& raster, const std::vector<int>& symmetry,
                            const Mesh& mesh, const FuseOptions& options = {});

}  // namespace facetween::texture
