// Tests of model::subdivide: the SFM's 3448-vertex model refined to exactly the SFM's other
// resolutions (16759 and 29587 vertices) stays a valid, well-shaped, consistently oriented mesh
// with the same boundary loops, keeps every old vertex as it was, and every shape instance of it
// is the subdivision of the same instance of the original.

#include <algorithm>
#include <cmath>
#include <map>
#include <numbers>
#include <random>
#include <set>

#include <gtest/gtest.h>
#include <Eigen/Geometry>

#include "facetween/core/error.hpp"
#include "facetween/model/face_model.hpp"
#include "facetween/model/subdivide.hpp"
#include "test_support.hpp"

namespace facetween::model {
namespace {
using test::model_dir;

const FaceModel& sfm() {
    static const FaceModel model = load_face_model(model_dir());
    return model;
}

/// The subdivided SFM at `vertices`, made once per test program.
const FaceModel& refined(Eigen::Index vertices) {
    static std::map<Eigen::Index, FaceModel> cache;
    auto it = cache.find(vertices);
    if (it == cache.end())
        it = cache.emplace(vertices, subdivide(sfm(), vertices)).first;
    return it->second;
}

MatrixX3f mean_vertices(const MorphableModel& m) {
    return Eigen::Map<const MatrixX3f>(m.mean.data(), m.vertex_count(), 3);
}

/// Smallest interior angle (radians) of any triangle.
double smallest_angle(const MatrixX3f& v, const MatrixX3i& triangles) {
    double smallest = std::numbers::pi;
    for (Eigen::Index f = 0; f < triangles.rows(); ++f) {
        for (int k = 0; k < 3; ++k) {
            const Eigen::Vector3d p = v.row(triangles(f, k)).cast<double>();
            const Eigen::Vector3d e1 =
                v.row(triangles(f, (k + 1) % 3)).cast<double>().transpose() - p;
            const Eigen::Vector3d e2 =
                v.row(triangles(f, (k + 2) % 3)).cast<double>().transpose() - p;
            smallest = std::min(smallest, std::atan2(e1.cross(e2).norm(), e1.dot(e2)));
        }
    }
    return smallest;
}

/// Number of closed loops formed by the boundary edges (edges with one triangle).
int boundary_loops(const EdgeTopology& topology) {
    std::map<int, std::vector<int>> next;
    for (std::size_t e = 0; e < topology.adjacent_faces.size(); ++e) {
        if (topology.adjacent_faces[e][1] >= 0)
            continue;
        const auto [a, b] = topology.adjacent_vertices[e];
        next[a].push_back(b);
        next[b].push_back(a);
    }
    std::set<int> seen;
    int loops = 0;
    for (const auto& [start, unused] : next) {
        if (seen.count(start))
            continue;
        ++loops;
        std::vector<int> stack{start};
        while (!stack.empty()) {
            const int v = stack.back();
            stack.pop_back();
            if (!seen.insert(v).second)
                continue;
            for (int w : next[v])
                stack.push_back(w);
        }
    }
    return loops;
}

TEST(Subdivide, ReachesExactlyTheSfmResolutions) {
    FACETWEEN_REQUIRE_DATA(model_dir() / "sfm_shape_3448.bin");
    for (const Eigen::Index n : {16759, 29587}) {
        const MorphableModel& m = refined(n).model;
        EXPECT_EQ(m.vertex_count(), n);
        EXPECT_EQ(m.mean.size(), 3 * n);
        EXPECT_EQ(m.basis.rows(), 3 * n);
        EXPECT_EQ(m.basis.cols(), 63);
        EXPECT_EQ(m.blendshapes.rows(), 3 * n);
        EXPECT_EQ(m.blendshapes.cols(), 6);
        EXPECT_EQ(m.uvs.rows(), n);
        EXPECT_EQ(m.blendshape_names, sfm().model.blendshape_names);
        EXPECT_EQ(m.eigenvalues, sfm().model.eigenvalues);
        EXPECT_EQ(refined(n).edges.adjacent_faces.size(),
                  refined(n).edges.adjacent_vertices.size());
    }
    // One more vertex than the model: one split.
    const MorphableModel one = subdivide(sfm().model, 3449);
    EXPECT_EQ(one.vertex_count(), 3449);
    EXPECT_GE(one.triangles.rows(), sfm().model.triangles.rows() + 1);
    EXPECT_LE(one.triangles.rows(), sfm().model.triangles.rows() + 2);
}

TEST(Subdivide, IsAValidWellShapedMeshWithTheSameBoundaries) {
    FACETWEEN_REQUIRE_DATA(model_dir() / "sfm_shape_3448.bin");
    const MorphableModel& base = sfm().model;
    const EdgeTopology base_edges = edge_topology(base.triangles);
    const double base_angle = smallest_angle(mean_vertices(base), base.triangles);
    const auto euler = [](const MorphableModel& m, const EdgeTopology& e) {
        return m.vertex_count() - Eigen::Index(e.adjacent_faces.size()) + m.triangles.rows();
    };
    for (const Eigen::Index n : {16759, 29587}) {
        const FaceModel& face = refined(n);
        const MorphableModel& m = face.model;
        ASSERT_GE(m.triangles.minCoeff(), 0);
        ASSERT_LT(m.triangles.maxCoeff(), n);
        // Every vertex is used, no triangle repeats a vertex.
        std::vector<int> used(std::size_t(n), 0);
        for (Eigen::Index f = 0; f < m.triangles.rows(); ++f) {
            const auto t = m.triangles.row(f);
            EXPECT_TRUE(t(0) != t(1) && t(1) != t(2) && t(2) != t(0)) << "triangle " << f;
            for (int k = 0; k < 3; ++k)
                used[std::size_t(t(k))] = 1;
        }
        EXPECT_EQ(std::count(used.begin(), used.end(), 1), n);
        // Each edge in at most two triangles (edge_topology throws otherwise), traversed in
        // opposite directions by its two triangles (orientation kept).
        const EdgeTopology edges = edge_topology(m.triangles);
        std::map<std::pair<int, int>, int> directed;
        for (Eigen::Index f = 0; f < m.triangles.rows(); ++f)
            for (int k = 0; k < 3; ++k)
                ++directed[{m.triangles(f, k), m.triangles(f, (k + 1) % 3)}];
        for (const auto& [edge, count] : directed)
            ASSERT_EQ(count, 1) << "directed edge " << edge.first << "-" << edge.second;
        // The stored topology is the rebuilt one.
        EXPECT_EQ(face.edges.adjacent_vertices, edges.adjacent_vertices);
        EXPECT_EQ(face.edges.adjacent_faces, edges.adjacent_faces);
        // Same boundary loops (outline, mouth slit, ...) and the same Euler characteristic.
        EXPECT_EQ(boundary_loops(edges), boundary_loops(base_edges));
        EXPECT_EQ(euler(m, edges), euler(base, base_edges));
        // No degenerate triangle: longest-edge bisection keeps every angle above half the
        // smallest angle of the original mesh (Rivara).
        const double angle = smallest_angle(mean_vertices(m), m.triangles);
        EXPECT_GT(angle, 0.0);
        EXPECT_GE(angle, 0.5 * base_angle - 1e-6)
            << "smallest angle of the original " << base_angle;
        // The UVs stay inside the map.
        EXPECT_GE(m.uvs.minCoeff(), 0.0f);
        EXPECT_LE(m.uvs.maxCoeff(), 1.0f);
    }
}

TEST(Subdivide, OldVerticesKeepTheirIndicesAndData) {
    FACETWEEN_REQUIRE_DATA(model_dir() / "sfm_shape_3448.bin");
    const FaceModel& base = sfm();
    const FaceModel& face = refined(29587);
    const Eigen::Index v = base.model.vertex_count();
    EXPECT_EQ(face.model.mean.head(3 * v), base.model.mean);
    EXPECT_EQ(face.model.basis.topRows(3 * v), base.model.basis);
    EXPECT_EQ(face.model.blendshapes.topRows(3 * v), base.model.blendshapes);
    EXPECT_EQ(face.model.uvs.topRows(v), base.model.uvs);
    EXPECT_EQ(face.landmarks.landmark, base.landmarks.landmark);
    EXPECT_EQ(face.landmarks.vertex, base.landmarks.vertex);
    EXPECT_EQ(face.contour.right, base.contour.right);
    EXPECT_EQ(face.contour.left, base.contour.left);
    EXPECT_EQ(face.dir, base.dir);
}

TEST(Subdivide, EveryInstanceIsTheSubdivisionOfTheOriginalInstance) {
    FACETWEEN_REQUIRE_DATA(model_dir() / "sfm_shape_3448.bin");
    const MorphableModel& base = sfm().model;
    const Eigen::Index n = 16759;
    const EdgeSplits splits = split_longest_edges(mean_vertices(base), base.triangles, n);
    ASSERT_EQ(Eigen::Index(splits.parents.size()), n - base.vertex_count());
    const MorphableModel& m = refined(n).model;
    EXPECT_EQ(m.triangles, splits.triangles);
    std::mt19937 rng(7);
    std::normal_distribution<float> normal(0.0f, 1.0f);
    for (int trial = 0; trial < 3; ++trial) {
        Eigen::VectorXf alpha(base.identity_count()), psi(base.expression_count());
        for (auto& a : alpha)
            a = normal(rng);
        for (auto& p : psi)
            p = std::abs(normal(rng)) * 0.5f;
        const Mesh original = base.instance(alpha, psi);
        // The original instance subdivided with the same splits...
        MatrixX3f expected(n, 3);
        expected.topRows(base.vertex_count()) = original.vertices;
        for (std::size_t i = 0; i < splits.parents.size(); ++i) {
            const Eigen::Index k = base.vertex_count() + Eigen::Index(i);
            expected.row(k) =
                0.5f * (expected.row(splits.parents[i][0]) + expected.row(splits.parents[i][1]));
            // The end vertices are joined by an edge that no longer exists: it was split at k.
            EXPECT_LT(splits.parents[i][0], k);
            EXPECT_LT(splits.parents[i][1], k);
        }
        // ...is the instance of the subdivided model.
        const Mesh instance = m.instance(alpha, psi);
        const float scale = original.vertices.cwiseAbs().maxCoeff();
        EXPECT_LT((instance.vertices - expected).cwiseAbs().maxCoeff(), 1e-4f * scale)
            << "trial " << trial;
        EXPECT_EQ(instance.uvs.rows(), n);
    }
}

TEST(Subdivide, SplitsTheLongestEdgeFirst) {
    // A unit square of two triangles: the diagonal is longest, so one split puts the new vertex
    // in the centre and makes four triangles; the next split takes the smallest-index edge of
    // the four equal sides.
    MatrixX3f v(4, 3);
    v << 0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0;
    MatrixX3i t(2, 3);
    t << 0, 1, 2, 0, 2, 3;
    const EdgeSplits one = split_longest_edges(v, t, 5);
    ASSERT_EQ(one.parents.size(), 1u);
    EXPECT_EQ(one.parents[0], (std::array<int, 2>{0, 2}));
    EXPECT_EQ(one.triangles.rows(), 4);
    const EdgeSplits two = split_longest_edges(v, t, 6);
    ASSERT_EQ(two.parents.size(), 2u);
    EXPECT_EQ(two.parents[1], (std::array<int, 2>{0, 1}));
    EXPECT_EQ(two.triangles.rows(), 5);  // a boundary edge: one triangle split
    EXPECT_EQ(edge_topology(two.triangles).adjacent_faces.size(), 10u);
    // The same count is the same mesh.
    const EdgeSplits none = split_longest_edges(v, t, 4);
    EXPECT_TRUE(none.parents.empty());
    EXPECT_EQ(none.triangles, t);
}

TEST(Subdivide, EdgeTopologyMatchesTheModelFile) {
    FACETWEEN_REQUIRE_DATA(model_dir() / "sfm_3448_edge_topology.json");
    const FaceModel& base = sfm();
    const EdgeTopology rebuilt = edge_topology(base.model.triangles);
    ASSERT_EQ(rebuilt.adjacent_vertices.size(), base.edges.adjacent_vertices.size());
    std::set<std::pair<int, int>> from_file, ours;
    for (const auto& [a, b] : base.edges.adjacent_vertices)
        from_file.insert({std::min(a, b), std::max(a, b)});
    for (const auto& [a, b] : rebuilt.adjacent_vertices)
        ours.insert({a, b});
    EXPECT_EQ(ours, from_file);
}

TEST(Subdivide, RejectsFewerVerticesAndNonManifoldMeshes) {
    MatrixX3f v(5, 3);
    v << 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, -1, 0, 0, 0, 1;
    MatrixX3i fan(3, 3);  // edge 0-1 shared by three triangles
    fan << 0, 1, 2, 1, 0, 3, 0, 1, 4;
    try {
        split_longest_edges(v, fan, 6);
        ADD_FAILURE() << "no error for a non-manifold edge";
    } catch (const Error& e) {
        EXPECT_EQ(e.kind(), ErrorKind::model);
        EXPECT_NE(std::string(e.what()).find("more than two"), std::string::npos) << e.what();
    }
    EXPECT_THROW(edge_topology(fan), Error);
    MatrixX3i repeated(1, 3);
    repeated << 0, 1, 1;
    EXPECT_THROW(split_longest_edges(v, repeated, 6), Error);
    MatrixX3i outside(1, 3);
    outside << 0, 1, 9;
    EXPECT_THROW(split_longest_edges(v, outside, 6), Error);
    MatrixX3i one(1, 3);
    one << 0, 1, 2;
    try {
        split_longest_edges(v, one, 4);
        ADD_FAILURE() << "no error for fewer vertices";
    } catch (const Error& e) {
        EXPECT_EQ(e.kind(), ErrorKind::usage);
    }
}

}  // namespace
}  // namespace facetween::model
