#pragma once
// The 2D photo morph of the paper's Fig. 7: two photos, their 68 landmarks plus the image corners
// and edge midpoints, Delaunay-triangulated, warped piecewise-affinely and blended.

#include "facetween/core/image.hpp"
#include "facetween/core/landmarks.hpp"
#include "facetween/morph/warp.hpp"

namespace facetween::morph {

/// Builds the 2D morph of photo `a` into photo `b` (RGB). When the photos differ in size, `b` and
/// its landmarks are scaled to the size of `a` first (frames have the size of `a`).
/// Points: the 68 landmarks of each photo plus the 4 corners and 4 edge midpoints (fixed); the
/// triangulation is the Delaunay triangulation of the midway positions.
/// Throws Error(usage) for an empty or non-RGB photo or non-finite landmarks.
PiecewiseAffineMorph make_photo_morph(const Image& a, const FaceLandmarks& landmarks_a,
                                      const Image& b, const FaceLandmarks& landmarks_b);

}  // namespace facetween::morph
