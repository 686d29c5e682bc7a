#pragma once
// Internal: scan conversion of one 2D triangle over integer pixel centres, with barycentrics.

#include <algorithm>
#include <cmath>

#include <Eigen/Core>

namespace facetween::texture::detail {

/// Calls visit(x, y, b0, b1, b2) for every integer point (x, y) inside the triangle (p0, p1, p2)
/// (inclusive of its edges, so neighbouring triangles leave no gaps) and inside
/// [x_lo, x_hi] x [y_lo, y_hi]. Degenerate triangles visit nothing.
template <typename Visit>
inline void scan_triangle(const Eigen::Vector2f& p0, const Eigen::Vector2f& p1,
                          const Eigen::Vector2f& p2, int x_lo, int y_lo, int x_hi, int y_hi,
                          Visit&& visit) {
    const float area =
        (p1.x() - p0.x()) * (p2.y() - p0.y()) - (p1.y() - p0.y()) * (p2.x() - p0.x());
    if (!(std::abs(area) > 1e-12f))
        return;
    const int x0 = std::max(x_lo, static_cast<int>(std::ceil(std::min({p0.x(), p1.x(), p2.x()}))));
    const int x1 = std::min(x_hi, static_cast<int>(std::floor(std::max({p0.x(), p1.x(), p2.x()}))));
    const int y0 = std::max(y_lo, static_cast<int>(std::ceil(std::min({p0.y(), p1.y(), p2.y()}))));
    const int y1 = std::min(y_hi, static_cast<int>(std::floor(std::max({p0.y(), p1.y(), p2.y()}))));
    if (x0 > x1 || y0 > y1)
        return;
    const float inv = 1.0f / area;
    // Barycentric weights are affine in (x, y): step them along each row.
    const float d0x = (p1.y() - p2.y()) * inv, d1x = (p2.y() - p0.y()) * inv;
    constexpr float eps = -1e-5f;
    for (int y = y0; y <= y1; ++y) {
        const float fy = static_cast<float>(y), fx = static_cast<float>(x0);
        float b0 = ((p1.x() - fx) * (p2.y() - fy) - (p1.y() - fy) * (p2.x() - fx)) * inv;
        float b1 = ((p2.x() - fx) * (p0.y() - fy) - (p2.y() - fy) * (p0.x() - fx)) * inv;
        for (int x = x0; x <= x1; ++x) {
            const float b2 = 1.0f - b0 - b1;
            if (b0 >= eps && b1 >= eps && b2 >= eps)
                visit(x, y, b0, b1, b2);
            b0 += d0x;
            b1 += d1x;
        }
    }
}

}  // namespace facetween::texture::detail
