#pragma once
// The texture morph [paper: Morphed Texture Images]: the two photo textures are warped
// piecewise-affinely to in-between landmark positions in UV space and blended.

#include <vector>

#include <Eigen/Core>

#include "facetween/core/image.hpp"
#include "facetween/morph/warp.hpp"

namespace facetween::morph {

struct TextureMorphOptions {
    /// Fixed points on the texture border besides the 4 corners: this many evenly spaced on each
    /// edge (0..64). They keep the border still and let the triangulation cover every texel.
    int border_points_per_edge = 3;

    /// Throws Error(usage) for a value out of range.
    void validate() const;
};

/// Morph between texture `a` (with landmarks `uv_a`) and texture `b` (landmarks `uv_b`).
/// uv_a / uv_b: one entry per landmark, the same landmarks in the same order, uv in [0, 1] in the
/// image convention (u right, v down; texel column u * width). The Delaunay triangulation
/// (OpenCV Subdiv2D) of the midway positions plus the border points is built once here.
/// `fixed_uv`: more points held still in both textures (uv in [0, 1]), e.g. the corners of
/// squares whose texels must not move (a square pinned at its corners with no other point in
/// its circumcircle is warped by the identity).
class TextureMorph {
public:
    /// Throws Error(usage) when the textures are empty, not RGB or differ in size, the landmark
    /// lists differ in length or are shorter than 3, or a uv is not finite or outside [0, 1].
    TextureMorph(const Image& a, const Image& b, const std::vector<Eigen::Vector2f>& uv_a,
                 const std::vector<Eigen::Vector2f>& uv_b, const TextureMorphOptions& options = {},
                 const std::vector<Eigen::Vector2f>& fixed_uv = {});

    /// The morphed texture at t (clamped to [0, 1]; t = 0 gives a, t = 1 gives b) written into
    /// `out`, preallocated by the caller with the size of `a` and 3 channels (Error(usage)
    /// otherwise). No allocation inside.
    void frame(float t, Image& out) const { warp_.frame(t, out); }

    /// The underlying warp (its points are in texel units, border points last).
    const PiecewiseAffineMorph& warp() const noexcept { return warp_; }

private:
    PiecewiseAffineMorph warp_;
};

/// Fixed points on the border of a width x height image, in pixels (0-based, on the outermost
/// pixel centres' bounding lines extended by half a pixel so the whole image is covered): the 4
/// corners, then `per_edge` evenly spaced points on each edge.
std::vector<Eigen::Vector2f> border_points(int width, int height, int per_edge);

}  // namespace facetween::morph
