#pragma once
// Pictures of detected landmarks, for checking a detection by eye.

#include <vector>

#include "facetween/core/image.hpp"
#include "facetween/core/landmarks.hpp"

namespace facetween::landmarks {

/// A copy of `photo` (RGB) with each face's box and its 68 points drawn on it (points joined along
/// the ibug contours: jaw, brows, nose, eyes, lips). Line widths scale with the face size.
Image draw_landmarks(const Image& photo, const std::vector<FaceLandmarks>& faces);

}  // namespace facetween::landmarks
