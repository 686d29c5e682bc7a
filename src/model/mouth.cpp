#include "facetween/model/mouth.hpp"

#include <algorithm>
#include <map>
#include <utility>
#include <vector>

namespace facetween::model {

std::vector<std::vector<int>> boundary_loops(const MatrixX3i& triangles) {
    std::map<std::pair<int, int>, int> count;  // undirected edge -> triangles
    for (Eigen::Index f = 0; f < triangles.rows(); ++f) {
        for (int k = 0; k < 3; ++k) {
            const int a = triangles(f, k), b = triangles(f, (k + 1) % 3);
            ++count[{std::min(a, b), std::max(a, b)}];
        }
    }
    std::map<int, int> next;  // directed boundary edge a -> b
    for (Eigen::Index f = 0; f < triangles.rows(); ++f) {
        for (int k = 0; k < 3; ++k) {
            const int a = triangles(f, k), b = triangles(f, (k + 1) % 3);
            if (count[{std::min(a, b), std::max(a, b)}] == 1)
                next[a] = b;
        }
    }
    std::vector<std::vector<int>> loops;
    while (!next.empty()) {
        std::vector<int> loop{next.begin()->first};
        while (true) {
            const auto it = next.find(loop.back());
            if (it == next.end())
                break;
            const int b = it->second;
            next.erase(it);
            if (b == loop.front())
                break;
            loop.push_back(b);
        }
        if (loop.size() >= 3)
            loops.push_back(std::move(loop));
    }
    return loops;
}

namespace {

double cross(const Eigen::Vector2d& o, const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
    return (a.x() - o.x()) * (b.y() - o.y()) - (a.y() - o.y()) * (b.x() - o.x());
}

bool inside(const Eigen::Vector2d& p, const Eigen::Vector2d& a, const Eigen::Vector2d& b,
            const Eigen::Vector2d& c) {
    return cross(a, b, p) > 0 && cross(b, c, p) > 0 && cross(c, a, p) > 0;
}

}  // namespace

std::vector<int> hole_loop(const MatrixX3f& vertices, const MatrixX3i& triangles,
                           const Eigen::Vector3f& point) {
    std::vector<std::vector<int>> loops = boundary_loops(triangles);
    if (loops.size() < 2)
        return {};  // only the outer border (or nothing)
    // The outer border is the longest loop; of the others, the one whose centre is nearest.
    std::sort(loops.begin(), loops.end(),
              [](const auto& a, const auto& b) { return a.size() > b.size(); });
    const std::vector<int>* best = nullptr;
    float best_distance = 0;
    for (std::size_t i = 1; i < loops.size(); ++i) {
        Eigen::Vector3f centre = Eigen::Vector3f::Zero();
        for (int v : loops[i])
            centre += vertices.row(v).transpose();
        centre /= float(loops[i].size());
        const float d = (centre - point).norm();
        if (!best || d < best_distance)
            best = &loops[i], best_distance = d;
    }
    std::vector<int> polygon = *best;
    double area = 0;
    for (std::size_t i = 0; i < polygon.size(); ++i) {
        const int a = polygon[i], b = polygon[(i + 1) % polygon.size()];
        area += double(vertices(a, 0)) * vertices(b, 1) - double(vertices(b, 0)) * vertices(a, 1);
    }
    if (area < 0)
        std::reverse(polygon.begin(), polygon.end());
    return polygon;
}

MatrixX3i hole_cap(const MatrixX3f& vertices, const MatrixX3i& triangles,
                   const Eigen::Vector3f& point) {
    // Ear clipping in the x-y plane, counter-clockwise.
    std::vector<int> polygon = hole_loop(vertices, triangles, point);
    if (polygon.empty())
        return MatrixX3i(0, 3);
    const auto at = [&](int v) { return Eigen::Vector2d(vertices(v, 0), vertices(v, 1)); };
    std::vector<Eigen::Vector3i> cap;
    while (polygon.size() > 3) {
        const std::size_t n = polygon.size();
        std::size_t ear = n;
        double best_quality = -1;
        for (std::size_t i = 0; i < n; ++i) {
            const int ia = polygon[(i + n - 1) % n], ib = polygon[i], ic = polygon[(i + 1) % n];
            const Eigen::Vector2d a = at(ia), b = at(ib), c = at(ic);
            if (cross(a, b, c) <= 0)
                continue;  // reflex (or flat) corner
            bool empty = true;
            for (int v : polygon) {
                if (v != ia && v != ib && v != ic && inside(at(v), a, b, c)) {
                    empty = false;
                    break;
                }
            }
            if (!empty)
                continue;
            // Prefer well-shaped ears: the smallest angle opposite the longest side.
            const double quality = cross(a, b, c) / std::max(1e-12, (c - a).squaredNorm());
            if (quality > best_quality)
                best_quality = quality, ear = i;
        }
        if (ear == n)
            ear = 0;  // degenerate polygon (collinear slit): clip anyway
        cap.emplace_back(polygon[(ear + n - 1) % n], polygon[ear], polygon[(ear + 1) % n]);
        polygon.erase(polygon.begin() + static_cast<std::ptrdiff_t>(ear));
    }
    cap.emplace_back(polygon[0], polygon[1], polygon[2]);
    MatrixX3i out(static_cast<Eigen::Index>(cap.size()), 3);
    for (std::size_t i = 0; i < cap.size(); ++i)
        out.row(static_cast<Eigen::Index>(i)) = cap[i].transpose();
    return out;
}

std::optional<Eigen::Vector3f> inner_lip_centre(const FaceModel& face) {
    const MorphableModel& m = face.model;
    Eigen::Vector3f sum = Eigen::Vector3f::Zero();
    int count = 0;
    for (std::size_t k = 0; k < face.landmarks.landmark.size(); ++k) {
        // Landmark numbers are 0-based here: ibug 61-68 are 60-67.
        if (face.landmarks.landmark[k] >= 60 && face.landmarks.landmark[k] < 68) {
            const Eigen::Index v = face.landmarks.vertex[k];
            sum += Eigen::Vector3f(m.mean(3 * v), m.mean(3 * v + 1), m.mean(3 * v + 2));
            ++count;
        }
    }
    if (count == 0)
        return std::nullopt;
    return sum / float(count);
}

MatrixX3i mouth_cap(const FaceModel& face) {
    const std::optional<Eigen::Vector3f> centre = inner_lip_centre(face);
    if (!centre)
        return MatrixX3i(0, 3);
    const MorphableModel& m = face.model;
    const MatrixX3f mean = Eigen::Map<const MatrixX3f>(m.mean.data(), m.vertex_count(), 3);
    return hole_cap(mean, m.triangles, *centre);
}

}  // namespace facetween::model
