#pragma once
// Internal: scan conversion of one 2D triangle over integer pixel centres, with barycentrics,
// and the front-most depth of triangles over a grid (a z-buffer).

#include <algorithm>
#include <cmath>
#include <cstddef>

#include <Eigen/Core>

namespace facetween::texture::detail {

/// One triangle set up for scanning: its pixel box clipped to the bounds, and its barycentric
/// weights b0, b1 (b2 = 1 - b0 - b1) affine in (x, y).
struct TriangleScan {
    int x0 = 0, x1 = -1, y0 = 0, y1 = -1;  ///< the box; empty when x0 > x1 or y0 > y1
    float inv = 0;                         ///< 1 / twice the signed area
    float d0x = 0, d1x = 0;                ///< b0, b1 per pixel along a row
    Eigen::Vector2f p0, p1, p2;

    /// The weights b0, b1 at the box's first pixel of row y.
    Eigen::Vector2f row_start(float fy) const {
        const float fx0 = static_cast<float>(x0);
        return {((p1.x() - fx0) * (p2.y() - fy) - (p1.y() - fy) * (p2.x() - fx0)) * inv,
                ((p2.x() - fx0) * (p0.y() - fy) - (p2.y() - fy) * (p0.x() - fx0)) * inv};
    }
};

/// The tolerance of the inside test: points on an edge (and within rounding of it) are inside,
/// so neighbouring triangles leave no gaps.
inline constexpr float inside_eps = -1e-5f;

/// Sets up (p0, p1, p2) within [x_lo, x_hi] x [y_lo, y_hi]; degenerate triangles get an empty
/// box.
inline TriangleScan setup_triangle(const Eigen::Vector2f& p0, const Eigen::Vector2f& p1,
                                   const Eigen::Vector2f& p2, int x_lo, int y_lo, int x_hi,
                                   int y_hi) {
    TriangleScan t;
    const float area =
        (p1.x() - p0.x()) * (p2.y() - p0.y()) - (p1.y() - p0.y()) * (p2.x() - p0.x());
    if (!(std::abs(area) > 1e-12f))
        return t;
    t.x0 = std::max(x_lo, static_cast<int>(std::ceil(std::min({p0.x(), p1.x(), p2.x()}))));
    t.x1 = std::min(x_hi, static_cast<int>(std::floor(std::max({p0.x(), p1.x(), p2.x()}))));
    t.y0 = std::max(y_lo, static_cast<int>(std::ceil(std::min({p0.y(), p1.y(), p2.y()}))));
    t.y1 = std::min(y_hi, static_cast<int>(std::floor(std::max({p0.y(), p1.y(), p2.y()}))));
    t.inv = 1.0f / area;
    t.d0x = (p1.y() - p2.y()) * t.inv;
    t.d1x = (p2.y() - p0.y()) * t.inv;
    t.p0 = p0;
    t.p1 = p1;
    t.p2 = p2;
    return t;
}

/// The part [lo, hi] of a row of the box where all three weights can be inside, from the
/// weights `s` at the box's first pixel (solved per row, widened by a pixel against rounding:
/// the test per pixel stays exact); lo > hi when none can.
inline Eigen::Vector2f row_span(const TriangleScan& t, const Eigen::Vector2f& s) {
    const float fx0 = static_cast<float>(t.x0), fx1 = static_cast<float>(t.x1);
    const float w[3] = {s.x(), s.y(), 1.0f - s.x() - s.y()};
    const float d[3] = {t.d0x, t.d1x, -t.d0x - t.d1x};
    float lo = fx0, hi = fx1;
    for (int k = 0; k < 3; ++k) {
        if (d[k] != 0) {
            // b_k(x) = s_k + d_k (x - x0) >= eps from this x on (d_k > 0) or up to it.
            const float at = std::clamp(fx0 + (inside_eps - w[k]) / d[k], fx0 - 1, fx1 + 1);
            if (d[k] > 0)
                lo = std::max(lo, at - 1);
            else
                hi = std::min(hi, at + 1);
        } else if (w[k] < inside_eps) {
            hi = lo - 1;
        }
    }
    return {lo, hi};
}

/// Calls visit(x, y, b0, b1, b2) for every integer point (x, y) inside the triangle (p0, p1, p2)
/// (inclusive of its edges, so neighbouring triangles leave no gaps) and inside
/// [x_lo, x_hi] x [y_lo, y_hi]. Degenerate triangles visit nothing.
template <typename Visit>
inline void scan_triangle(const Eigen::Vector2f& p0, const Eigen::Vector2f& p1,
                          const Eigen::Vector2f& p2, int x_lo, int y_lo, int x_hi, int y_hi,
                          Visit&& visit) {
    const TriangleScan t = setup_triangle(p0, p1, p2, x_lo, y_lo, x_hi, y_hi);
    // The weights stepped along each row, over the part of it where all three can be inside.
    for (int y = t.y0; y <= t.y1; ++y) {
        const Eigen::Vector2f s = t.row_start(static_cast<float>(y));
        const Eigen::Vector2f span = row_span(t, s);
        if (span.x() > span.y())
            continue;
        const int xs = static_cast<int>(std::ceil(span.x())),
                  xe = static_cast<int>(std::floor(span.y()));
        float b0 = s.x() + t.d0x * static_cast<float>(xs - t.x0);
        float b1 = s.y() + t.d1x * static_cast<float>(xs - t.x0);
        for (int x = xs; x <= xe; ++x) {
            const float b2 = 1.0f - b0 - b1;
            if (b0 >= inside_eps && b1 >= inside_eps && b2 >= inside_eps)
                visit(x, y, b0, b1, b2);
            b0 += t.d0x;
            b1 += t.d1x;
        }
    }
}

/// Boxes at most this many pixels wide are scanned whole, row by row, without row_span.
inline constexpr int narrow_box = 16;

/// The z-buffer step of one triangle: at every integer point of the triangle (p0, p1, p2) within
/// [x_lo, x_hi] x [y_lo, y_hi] (the points scan_triangle visits, but for those within rounding
/// of an edge), depth(x, y) becomes the larger of itself and the triangle's depth there (z0, z1,
/// z2 at the corners, interpolated); `depth` is row-major with `stride` floats per row. The
/// weights are evaluated at each pixel and the inside test is a select, not a branch, so that a
/// row compiles to vector code: 3 x faster than scan_triangle with a visit for the few-pixel
/// triangles of a face mesh (BM_LightVisibility in bench/texture_bench.cpp). Rows of boxes
/// wider than narrow_box are first narrowed with row_span.
inline void max_depth_triangle(const Eigen::Vector2f& p0, const Eigen::Vector2f& p1,
                               const Eigen::Vector2f& p2, float z0, float z1, float z2, int x_lo,
                               int y_lo, int x_hi, int y_hi, float* depth, std::ptrdiff_t stride) {
    const TriangleScan t = setup_triangle(p0, p1, p2, x_lo, y_lo, x_hi, y_hi);
    const bool narrow = t.x1 - t.x0 < narrow_box;
    for (int y = t.y0; y <= t.y1; ++y) {
        const Eigen::Vector2f s = t.row_start(static_cast<float>(y));
        int xs = t.x0, xe = t.x1;
        if (!narrow) {
            const Eigen::Vector2f span = row_span(t, s);
            if (span.x() > span.y())
                continue;
            xs = static_cast<int>(std::ceil(span.x()));
            xe = static_cast<int>(std::floor(span.y()));
        }
        float* row = depth + static_cast<std::ptrdiff_t>(y) * stride;
        const float s0 = s.x(), s1 = s.y(), d0 = t.d0x, d1 = t.d1x;
        for (int x = xs; x <= xe; ++x) {
            const float k = static_cast<float>(x - t.x0);
            const float b0 = s0 + d0 * k, b1 = s1 + d1 * k, b2 = 1.0f - b0 - b1;
            const bool inside = (b0 >= inside_eps) & (b1 >= inside_eps) & (b2 >= inside_eps);
            const float z = std::max(row[x], b0 * z0 + b1 * z1 + b2 * z2);
            row[x] = inside ? z : row[x];
        }
    }
}

}  // namespace facetween::texture::detail
