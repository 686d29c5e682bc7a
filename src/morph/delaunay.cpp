#include "facetween/morph/delaunay.hpp"

#include <algorithm>
#include <cmath>
#include <map>
#include <utility>

#include <opencv2/imgproc.hpp>

#include "facetween/core/error.hpp"

namespace facetween::morph {

MatrixX3i delaunay_triangulation(const std::vector<Eigen::Vector2f>& points) {
    if (points.size() < 3)
        fail(ErrorKind::usage, "Delaunay triangulation needs at least 3 points, got {}",
             points.size());
    Eigen::Vector2f low(INFINITY, INFINITY), high(-INFINITY, -INFINITY);
    for (std::size_t i = 0; i < points.size(); ++i) {
        if (!points[i].allFinite())
            fail(ErrorKind::usage, "Delaunay triangulation: point {} is not finite", i);
        low = low.cwiseMin(points[i]);
        high = high.cwiseMax(points[i]);
    }
    // Subdiv2D works in float inside an integer rectangle: normalise into [margin, margin + span]
    // so that the result does not depend on the unit of the points.
    constexpr float span = 16384.0f;
    constexpr int margin = 16;
    const float extent = std::max(high.x() - low.x(), high.y() - low.y());
    if (!(extent > 0))
        fail(ErrorKind::usage, "Delaunay triangulation: all {} points coincide", points.size());
    const float scale = span / extent;

    cv::Subdiv2D subdiv(
        cv::Rect(0, 0, static_cast<int>(span) + 2 * margin, static_cast<int>(span) + 2 * margin));
    std::map<int, int> point_of_vertex;  // Subdiv2D vertex id -> first index into points
    for (std::size_t i = 0; i < points.size(); ++i) {
        const cv::Point2f p(margin + (points[i].x() - low.x()) * scale,
                            margin + (points[i].y() - low.y()) * scale);
        const int vertex = subdiv.insert(p);
        point_of_vertex.emplace(vertex, static_cast<int>(i));
    }

    // Map triangle corners back through the exact vertex coordinates Subdiv2D stores.
    std::map<std::pair<float, float>, int> point_at;
    for (const auto& [vertex, index] : point_of_vertex) {
        const cv::Point2f p = subdiv.getVertex(vertex);
        point_at.emplace(std::make_pair(p.x, p.y), index);
    }
    std::vector<cv::Vec6f> list;
    subdiv.getTriangleList(list);
    std::vector<Eigen::Vector3i> triangles;
    triangles.reserve(list.size());
    for (const cv::Vec6f& t : list) {
        Eigen::Vector3i tri;
        bool known = true;
        for (int k = 0; k < 3; ++k) {
            const auto it = point_at.find(std::make_pair(t[2 * k], t[2 * k + 1]));
            if (it == point_at.end()) {
                known = false;
                break;
            }
            tri[k] = it->second;
        }
        if (!known)
            continue;
        // Positive signed area in the points' own frame (see the header).
        const Eigen::Vector2f e1 = points[tri[1]] - points[tri[0]],
                              e2 = points[tri[2]] - points[tri[0]];
        const float cross = e1.x() * e2.y() - e1.y() * e2.x();
        if (cross == 0)
            continue;
        if (cross < 0)
            std::swap(tri[1], tri[2]);
        triangles.push_back(tri);
    }
    if (triangles.empty())
        fail(ErrorKind::usage, "Delaunay triangulation: the {} points are collinear",
             points.size());
    MatrixX3i result(static_cast<Eigen::Index>(triangles.size()), 3);
    for (std::size_t i = 0; i < triangles.size(); ++i)
        result.row(static_cast<Eigen::Index>(i)) = triangles[i].transpose();
    return result;
}

}  // namespace facetween::morph
