#pragma once
// Pictures over a photo, for checking a stage by eye: the detected landmarks (facetween landmarks,
// landmarks_a/b.png) and a fit (facetween fit, fit_a/b.png).

#include <vector>

#include "facetween/core/image.hpp"
#include "facetween/core/landmarks.hpp"
#include "facetween/fit/fit.hpp"

namespace facetween::exporter {

/// A copy of `photo` (RGB) with each face's box and its 68 points drawn on it (points joined along
/// the ibug contours: jaw, brows, nose, eyes, lips). Line widths scale with the face size.
Image draw_landmarks(const Image& photo, const std::vector<FaceLandmarks>& faces);

/// A copy of `photo` (RGB) with the wireframe of `fit.mesh` (the triangles facing the camera)
/// projected through `fit.camera`, the detected `landmarks` (green) and the projections of the
/// vertices they are matched to (red, joined to their landmark). Line widths scale with the
/// face. Throws Error(input) when the photo is empty or not 3-channel.
Image draw_fit_overlay(const Image& photo, const fit::PhotoFit& fit,
                       const FaceLandmarks& landmarks);

}  // namespace facetween::exporter
