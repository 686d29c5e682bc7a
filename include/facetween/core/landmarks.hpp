#pragma once
// The 68 ibug facial landmarks of one face.

#include <array>
#include <cstddef>

#include <Eigen/Core>

#include "facetween/core/geometry.hpp"

namespace facetween {

/// Number of points in the ibug 68-point scheme (dlib's shape_predictor_68_face_landmarks).
inline constexpr std::size_t landmark_count = 68;

/// One detected face: its detector box and its 68 landmarks, in 0-based pixel coordinates of the
/// upright photo (x right, y down; the centre of the top-left pixel is (0, 0)). points[i] is ibug
/// point i + 1 (ibug numbers are 1-based: the outer eye corners are points 37 and 46, which are
/// points[36] and points[45]).
struct FaceLandmarks {
    Rect box;
    std::array<Eigen::Vector2f, landmark_count> points;
};

/// Index (0-based) into FaceLandmarks::points of ibug point `ibug_number` (1-based).
constexpr std::size_t ibug(int ibug_number) noexcept {
    return static_cast<std::size_t>(ibug_number - 1);
}

}  // namespace facetween
