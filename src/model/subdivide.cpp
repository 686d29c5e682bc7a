#include "facetween/model/subdivide.hpp"

#include <algorithm>
#include <array>
#include <cstdint>
#include <queue>
#include <tuple>
#include <unordered_map>
#include <utility>
#include <vector>

#include "facetween/core/error.hpp"

namespace facetween::model {

namespace {

using Triangle = std::array<int, 3>;

std::uint64_t edge_key(int a, int b) {
    const auto lo = static_cast<std::uint32_t>(std::min(a, b));
    const auto hi = static_cast<std::uint32_t>(std::max(a, b));
    return (std::uint64_t{lo} << 32) | hi;
}

/// An edge waiting to be split: its squared length in the mean shape and its end vertices
/// (a < b). The queue's top is the longest, then the one with the smallest (a, b).
struct QueuedEdge {
    double length2;
    int a, b;
    bool operator<(const QueuedEdge& other) const {
        if (length2 != other.length2)
            return length2 < other.length2;
        return std::tie(a, b) > std::tie(other.a, other.b);
    }
};

/// The mesh being refined: triangles, the faces of each edge, and the mean-shape positions
/// (double, for the lengths only; the model arrays are filled in at the end).
class Refiner {
public:
    Refiner(const MatrixX3f& vertices, const MatrixX3i& triangles) {
        const Eigen::Index v = vertices.rows();
        positions_.reserve(static_cast<std::size_t>(v));
        for (Eigen::Index i = 0; i < v; ++i)
            positions_.push_back(vertices.row(i).transpose().cast<double>());
        triangles_.reserve(static_cast<std::size_t>(triangles.rows()));
        for (Eigen::Index f = 0; f < triangles.rows(); ++f) {
            const Triangle t{triangles(f, 0), triangles(f, 1), triangles(f, 2)};
            for (int k = 0; k < 3; ++k) {
                if (t[k] < 0 || t[k] >= v)
                    fail(ErrorKind::model, "subdivide: triangle {} has vertex {} outside [0, {})",
                         f, t[k], v);
            }
            if (t[0] == t[1] || t[1] == t[2] || t[2] == t[0])
                fail(ErrorKind::model, "subdivide: triangle {} repeats a vertex ({} {} {})", f,
                     t[0], t[1], t[2]);
            triangles_.push_back(t);
            origin_.push_back(static_cast<int>(f));
            for (int k = 0; k < 3; ++k)
                add_face(t[k], t[(k + 1) % 3], static_cast<int>(f), true);
        }
        for (const auto& [key, faces] : edges_)
            push(static_cast<int>(key >> 32), static_cast<int>(key & 0xffffffffu));
    }

    /// Splits the longest edge; returns false when there is none.
    bool split_longest() {
        while (!queue_.empty()) {
            const QueuedEdge e = queue_.top();
            queue_.pop();
            const auto it = edges_.find(edge_key(e.a, e.b));
            if (it == edges_.end())
                continue;  // split already (an edge is queued once, but be safe)
            split(e.a, e.b, it->second);
            return true;
        }
        return false;
    }

    const std::vector<std::array<int, 2>>& parents() const { return parents_; }
    const std::vector<Triangle>& triangles() const { return triangles_; }
    /// The input triangle each triangle came from.
    const std::vector<int>& origin() const { return origin_; }

private:
    void push(int a, int b) {
        queue_.push({(positions_[std::size_t(a)] - positions_[std::size_t(b)]).squaredNorm(),
                     std::min(a, b), std::max(a, b)});
    }

    /// Records face f on edge (a, b); returns true when the edge is new.
    bool add_face(int a, int b, int f, bool from_input) {
        auto [it, inserted] = edges_.try_emplace(edge_key(a, b), std::array<int, 2>{f, -1});
        if (inserted)
            return true;
        if (it->second[1] >= 0) {
            fail(from_input ? ErrorKind::model : ErrorKind::internal,
                 "subdivide: edge ({}, {}) is shared by more than two triangles", std::min(a, b),
                 std::max(a, b));
        }
        it->second[1] = f;
        return false;
    }

    void replace_face(int a, int b, int from, int to) {
        auto& faces = edges_.at(edge_key(a, b));
        (faces[0] == from ? faces[0] : faces[1]) = to;
    }

    void split(int a, int b, std::array<int, 2> faces) {
        const int m = static_cast<int>(positions_.size());
        positions_.push_back(0.5 * (positions_[std::size_t(a)] + positions_[std::size_t(b)]));
        parents_.push_back({a, b});
        edges_.erase(edge_key(a, b));
        for (const int f : faces) {
            if (f < 0)
                continue;
            // The triangle as (p, q, r) with p -> q the split edge in its own (CCW) order.
            Triangle t = triangles_[std::size_t(f)];
            while (!((t[0] == a && t[1] == b) || (t[0] == b && t[1] == a)))
                std::rotate(t.begin(), t.begin() + 1, t.end());
            const int p = t[0], q = t[1], r = t[2];
            const int g = static_cast<int>(triangles_.size());
            triangles_[std::size_t(f)] = {p, m, r};
            triangles_.push_back({m, q, r});
            origin_.push_back(origin_[std::size_t(f)]);
            replace_face(q, r, f, g);
            if (add_face(p, m, f, false))
                push(p, m);
            if (add_face(m, q, g, false))
                push(m, q);
            add_face(m, r, f, false);
            add_face(m, r, g, false);
            push(m, r);
        }
    }

    std::vector<Eigen::Vector3d> positions_;
    std::vector<Triangle> triangles_;
    std::vector<int> origin_;
    std::unordered_map<std::uint64_t, std::array<int, 2>> edges_;
    std::priority_queue<QueuedEdge> queue_;
    std::vector<std::array<int, 2>> parents_;  ///< end vertices of new vertex V + i
};

}  // namespace

EdgeSplits split_longest_edges(const MatrixX3f& vertices, const MatrixX3i& triangles,
                               Eigen::Index vertex_count) {
    const Eigen::Index v = vertices.rows();
    if (vertex_count < v)
        fail(ErrorKind::usage, "subdivide: {} vertices requested, fewer than the mesh's {}",
             vertex_count, v);
    Refiner refiner(vertices, triangles);
    while (static_cast<Eigen::Index>(v + refiner.parents().size()) < vertex_count) {
        if (!refiner.split_longest())
            fail(ErrorKind::model, "subdivide: the mesh has no edge to split");
    }
    EdgeSplits splits;
    splits.parents = refiner.parents();
    // The pieces of each input triangle next to each other, in the input's order: the mesh
    // keeps the input's locality (renderers process triangles in order).
    const auto& refined = refiner.triangles();
    const auto& origin = refiner.origin();
    std::vector<std::size_t> order(refined.size());
    for (std::size_t f = 0; f < order.size(); ++f)
        order[f] = f;
    std::stable_sort(order.begin(), order.end(),
                     [&](std::size_t x, std::size_t y) { return origin[x] < origin[y]; });
    splits.triangles.resize(Eigen::Index(refined.size()), 3);
    for (std::size_t f = 0; f < order.size(); ++f) {
        const Triangle& t = refined[order[f]];
        splits.triangles.row(Eigen::Index(f)) << t[0], t[1], t[2];
    }
    return splits;
}

MorphableModel subdivide(const MorphableModel& model, Eigen::Index vertex_count) {
    const Eigen::Index v = model.vertex_count();
    if (model.mean.size() != 3 * v || model.basis.rows() != 3 * v ||
        model.blendshapes.rows() != 3 * v || model.uvs.rows() != v) {
        fail(ErrorKind::model,
             "subdivide: inconsistent model (mean {}, basis {} rows, blendshapes {} rows, {} uvs)",
             model.mean.size(), model.basis.rows(), model.blendshapes.rows(), model.uvs.rows());
    }
    const EdgeSplits splits = split_longest_edges(
        Eigen::Map<const MatrixX3f>(model.mean.data(), v, 3), model.triangles, vertex_count);

    MorphableModel out;
    const Eigen::Index n = vertex_count;
    const auto& parents = splits.parents;
    out.mean.resize(3 * n);
    out.mean.head(3 * v) = model.mean;
    out.uvs.resize(n, 2);
    out.uvs.topRows(v) = model.uvs;
    for (std::size_t i = 0; i < parents.size(); ++i) {
        const Eigen::Index k = v + Eigen::Index(i), a = parents[i][0], b = parents[i][1];
        out.mean.segment<3>(3 * k) =
            0.5f * (out.mean.segment<3>(3 * a) + out.mean.segment<3>(3 * b));
        out.uvs.row(k) = 0.5f * (out.uvs.row(a) + out.uvs.row(b));
    }
    // Column by column: each column is contiguous, and a new vertex's end vertices come before
    // it, so one pass in creation order interpolates everything.
    const auto refine_columns = [&](const Eigen::MatrixXf& in, Eigen::MatrixXf& result) {
        result.resize(3 * n, in.cols());
        result.topRows(3 * v) = in;
        for (Eigen::Index c = 0; c < in.cols(); ++c) {
            float* column = result.col(c).data();
            for (std::size_t i = 0; i < parents.size(); ++i) {
                const Eigen::Index k = v + Eigen::Index(i);
                const Eigen::Index a = parents[i][0], b = parents[i][1];
                for (int j = 0; j < 3; ++j)
                    column[3 * k + j] = 0.5f * (column[3 * a + j] + column[3 * b + j]);
            }
        }
    };
    refine_columns(model.basis, out.basis);
    refine_columns(model.blendshapes, out.blendshapes);
    out.eigenvalues = model.eigenvalues;
    out.blendshape_names = model.blendshape_names;

    out.triangles = splits.triangles;
    return out;
}

FaceModel subdivide(const FaceModel& model, Eigen::Index vertex_count) {
    FaceModel out;
    out.model = subdivide(model.model, vertex_count);
    out.landmarks = model.landmarks;
    out.contour = model.contour;
    out.edges = edge_topology(out.model.triangles);
    out.dir = model.dir;
    return out;
}

EdgeTopology edge_topology(const MatrixX3i& triangles) {
    std::vector<std::tuple<int, int, int>> sides;  // (low vertex, high vertex, face)
    sides.reserve(std::size_t(3 * triangles.rows()));
    for (Eigen::Index f = 0; f < triangles.rows(); ++f) {
        for (int k = 0; k < 3; ++k) {
            const int a = triangles(f, k), b = triangles(f, (k + 1) % 3);
            sides.emplace_back(std::min(a, b), std::max(a, b), int(f));
        }
    }
    std::sort(sides.begin(), sides.end());
    EdgeTopology topology;
    for (std::size_t i = 0; i < sides.size();) {
        const auto [a, b, f] = sides[i];
        std::size_t j = i + 1;
        while (j < sides.size() && std::get<0>(sides[j]) == a && std::get<1>(sides[j]) == b)
            ++j;
        if (j - i > 2)
            fail(ErrorKind::model, "edge ({}, {}) is shared by {} triangles", a, b, j - i);
        topology.adjacent_vertices.push_back({a, b});
        topology.adjacent_faces.push_back({f, j - i == 2 ? std::get<2>(sides[i + 1]) : -1});
        i = j;
    }
    return topology;
}

}  // namespace facetween::model
