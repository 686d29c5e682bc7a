#pragma once
// Texture extraction from a photo through the fitted mesh, with visibility from a depth buffer
// [paper: Morphed Texture Images; replaces eos' extract_texture, which tests every vertex against
// every triangle and lets hidden surface and background into the texture].

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "facetween/core/camera.hpp"
#include "facetween/core/image.hpp"
#include "facetween/core/landmarks.hpp"
#include "facetween/core/mesh.hpp"
#include "facetween/texture/uv_raster.hpp"

namespace facetween::texture {

struct ExtractOptions {
    int size = 1024;  ///< texture width and height in texels, 256..4096; must equal raster.size
    /// A texel is visible when its surface point is within this distance of the front-most depth
    /// at its pixel, as a fraction of the projected face box diagonal (0..0.5); on steep surface
    /// the tolerance grows by the depth's change over the pixel.
    float depth_tolerance = 0.01f;
    /// Confidence fades to 0 over this distance from the face's silhouette in the photo, as a
    /// fraction of the projected face box width (0..0.5), and is 0 within 1.5 pixels of it, so
    /// that background next to the outline never gets into the texture with weight. Holes inside
    /// the outline (an open mouth) are no silhouette. 0 turns the fade and the margin off.
    float silhouette_fade = 0.03f;
    /// Within the fade (and 2 pixels beyond), a sample whose colour lies from the local skin
    /// colour towards the colour of the photo just outside the outline loses its confidence
    /// (all of it from about a quarter of the way, judged mostly by chroma): a fit a few pixels
    /// wider than the face, or a photo's chroma subsampling, lets the backdrop into the edge
    /// pixels, and the fusion's hole filling would spread it over what no photo saw. Only a
    /// backdrop that clearly is not skin and is no darker than it is tested for (a red curtain,
    /// a white wall; not hair, the neck's shadow or a dark room, which at the edge look like the
    /// face's own shading). Off without a fade.
    bool backdrop_test = true;

    /// Throws Error(usage) for a value out of range.
    void validate() const;
};

/// A texture taken from one photo.
struct ExtractedTexture {
    Image color;  ///< size x size RGB; black where not seen
    std::vector<float>
        confidence;  ///< size * size in [0, 1]: cos(view angle) x silhouette fade; 0 = not seen
};

/// Samples `photo` (RGB) into the UV map of `fitted` (the fitted mesh in model space: #V x 3
/// vertices, the raster's triangles) seen through `camera`. The mesh is rasterised into the
/// photo's pixel grid (its bounding box only) with a depth buffer; a face texel is seen when its
/// surface point is front-most at its pixel and faces the camera; its colour is sampled
/// bilinearly, its confidence is the cosine of the view angle (interpolated vertex normals) faded
/// near the silhouette. Uses all cores.
/// Throws Error(usage) for bad options or a raster of another size or topology; Error(input) when
/// the photo is empty or not RGB, the projection is not finite, the projected face box is smaller
/// than 8 pixels, or less than half of it is inside the photo (a fit that does not belong to this
/// photo, or a photo smaller than the face). A tight crop that cuts off part of the mesh is fine:
/// the texels outside the photo are unseen.
ExtractedTexture extract_texture(const Image& photo, const Mesh& fitted, const PhotoCamera& camera,
                                 const UvRaster& raster, const ExtractOptions& options = {});

/// For each detected landmark, the uv (in [0, 1], image convention) of the fitted surface point
/// under it: the front-most triangle of `fitted` (triangles, uvs) projected by `camera` that
/// contains the landmark's pixel; a landmark outside the projected mesh (a contour point on the
/// silhouette) takes the closest point of the nearest front-facing triangle. Any misfit of the
/// landmarks is thus carried into the texture morph.
/// Throws Error(model) when the mesh has no uvs or no front-facing triangle.
std::vector<Eigen::Vector2f> landmarks_in_uv(const FaceLandmarks& landmarks, const Mesh& fitted,
                                             const PhotoCamera& camera);

}  // namespace facetween::texture
