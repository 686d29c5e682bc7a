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
    // Barycentric weights are affine in (x, y): step them along each row, over the part of the
    // row where all three can be inside (solved per row, widened by a pixel against rounding;
    // the test per pixel stays exact).
    const float d0x = (p1.y() - p2.y()) * inv, d1x = (p2.y() - p0.y()) * inv;
    const float d2x = -d0x - d1x;
    constexpr float eps = -1e-5f;
    const float fx0 = static_cast<float>(x0), fx1 = static_cast<float>(x1);
    for (int y = y0; y <= y1; ++y) {
        const float fy = static_cast<float>(y);
        const float s0 = ((p1.x() - fx0) * (p2.y() - fy) - (p1.y() - fy) * (p2.x() - fx0)) * inv;
        const float s1 = ((p2.x() - fx0) * (p0.y() - fy) - (p2.y() - fy) * (p0.x() - fx0)) * inv;
        const float s[3] = {s0, s1, 1.0f - s0 - s1}, d[3] = {d0x, d1x, d2x};
        float lo = fx0, hi = fx1;
        for (int k = 0; k < 3; ++k) {
            if (d[k] != 0) {
                // b_k(x) = s_k + d_k (x - x0) >= eps from this x on (d_k > 0) or up to it.
                const float at = std::clamp(fx0 + (eps - s[k]) / d[k], fx0 - 1, fx1 + 1);
                if (d[k] > 0)
                    lo = std::max(lo, at - 1);
                else
                    hi = std::min(hi, at + 1);
            } else if (s[k] < eps) {
                hi = lo - 1;
            }
        }
        if (lo > hi)
            continue;
        const int xs = static_cast<int>(std::ceil(lo)), xe = static_cast<int>(std::floor(hi));
        float b0 = s0 + d0x * static_cast<float>(xs - x0);
        float b1 = s1 + d1x * static_cast<float>(xs - x0);
        for (int x = xs; x <= xe; ++x) {
            const float b2 = 1.0f - b0 - b1;
            if (b0 >= eps && b1 >= eps && b2 >= eps)
                visit(x, y, b0, b1, b2);
            b0 += d0x;
            b1 += d1x;
        }
    }
}

}  // namespace facetween::texture::detail
