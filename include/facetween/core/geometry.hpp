#pragma once
// Small geometric value types shared by all modules.

#include <Eigen/Core>

namespace facetween {

/// #V x 3 float, row-major: one vertex (x, y, z) per row.
using MatrixX3f = Eigen::Matrix<float, Eigen::Dynamic, 3, Eigen::RowMajor>;
/// #F x 3 int, row-major: three 0-based vertex indices per triangle, counter-clockwise seen
/// from outside the surface.
using MatrixX3i = Eigen::Matrix<int, Eigen::Dynamic, 3, Eigen::RowMajor>;
/// #V x 2 float, row-major: one (u, v) or (x, y) pair per row.
using MatrixX2f = Eigen::Matrix<float, Eigen::Dynamic, 2, Eigen::RowMajor>;

/// An axis-aligned rectangle in pixels: [left, left + width) x [top, top + height).
struct Rect {
    float left = 0;
    float top = 0;
    float width = 0;
    float height = 0;

    float area() const noexcept { return width * height; }
    float right() const noexcept { return left + width; }
    float bottom() const noexcept { return top + height; }
};

/// One camera framing for all frames of an animation, so the face does not jump between frames.
/// center: model units, the point the camera looks at. radius: model units, half the extent of
/// the shorter side of the picture (so a sphere of this radius around center just fits, in any
/// view); also bounds the depth range. render::frame_meshes() computes it.
struct Framing {
    Eigen::Vector3f center = Eigen::Vector3f::Zero();
    float radius = 1.0f;
};

}  // namespace facetween
