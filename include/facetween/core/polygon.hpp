#pragma once
// A point against a simple polygon in the plane (a landmark contour, a projected outline).

#include <algorithm>
#include <vector>

#include <Eigen/Core>

namespace facetween {

/// Whether `p` lies inside `polygon` (its corners in order, either orientation; crossings of a
/// ray along +x).
inline bool inside_polygon(const Eigen::Vector2f& p, const std::vector<Eigen::Vector2f>& polygon) {
    bool in = false;
    for (std::size_t i = 0, j = polygon.size() - 1; i < polygon.size(); j = i++) {
        const Eigen::Vector2f& a = polygon[i];
        const Eigen::Vector2f& b = polygon[j];
        if ((a.y() > p.y()) != (b.y() > p.y()) &&
            p.x() < (b.x() - a.x()) * (p.y() - a.y()) / (b.y() - a.y()) + a.x())
            in = !in;
    }
    return in;
}

/// The distance from `p` to the edges of `polygon`, positive inside and negative outside.
inline float polygon_signed_distance(const Eigen::Vector2f& p,
                                     const std::vector<Eigen::Vector2f>& polygon) {
    float nearest = 1e30f;
    for (std::size_t i = 0, j = polygon.size() - 1; i < polygon.size(); j = i++) {
        const Eigen::Vector2f ab = polygon[j] - polygon[i];
        const float t =
            std::clamp((p - polygon[i]).dot(ab) / std::max(ab.squaredNorm(), 1e-12f), 0.0f, 1.0f);
        nearest = std::min(nearest, (p - (polygon[i] + t * ab)).norm());
    }
    return inside_polygon(p, polygon) ? nearest : -nearest;
}

}  // namespace facetween
