#pragma once
// A picture of a fit over its photo, for checking it by eye (facetween fit, fit_a.png / fit_b.png).

#include "facetween/core/image.hpp"
#include "facetween/core/landmarks.hpp"
#include "facetween/fit/fit.hpp"

namespace facetween::fit {

/// A copy of `photo` (RGB) with the wireframe of `fit.mesh` (the triangles facing the camera)
/// projected through `fit.camera`, the detected `landmarks` (green) and the projections of the
/// vertices they are matched to (red, joined to their landmark). Line widths scale with the
/// face. Throws Error(input) when the photo is empty or not 3-channel.
Image draw_fit_overlay(const Image& photo, const PhotoFit& fit, const FaceLandmarks& landmarks);

}  // namespace facetween::fit
