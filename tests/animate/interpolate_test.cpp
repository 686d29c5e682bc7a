#include "facetween/animate/interpolate.hpp"

#include <random>

#include <gtest/gtest.h>

#include "facetween/animate/mesh_morph.hpp"
#include "facetween/core/error.hpp"
#include "test_meshes.hpp"

namespace facetween::animate {
namespace {

MatrixX3f random_vertices(Eigen::Index rows, unsigned seed) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> d(-150.0f, 150.0f);
    MatrixX3f m(rows, 3);
    for (Eigen::Index i = 0; i < m.size(); ++i)
        m.data()[i] = d(rng);
    return m;
}

TEST(InterpolateVertices, EndsAreExactAndMidpointIsTheMean) {
    const MatrixX3f a = random_vertices(3448, 1), b = random_vertices(3448, 2);
    MatrixX3f out(a.rows(), 3);
    interpolate_vertices(a, b, 0.0f, out);
    EXPECT_TRUE((out.array() == a.array()).all());
    interpolate_vertices(a, b, 1.0f, out);
    EXPECT_TRUE((out.array() == b.array()).all());
    interpolate_vertices(a, b, 0.5f, out);
    EXPECT_LT((out - 0.5f * (a + b)).cwiseAbs().maxCoeff(), 1e-4f);
    interpolate_vertices(a, b, 0.3f, out);
    EXPECT_LT((out - (0.7f * a + 0.3f * b)).cwiseAbs().maxCoeff(), 1e-4f);
}

TEST(InterpolateVertices, MovesEveryVertexAlongItsSegment) {
    const MatrixX3f a = random_vertices(500, 3), b = random_vertices(500, 4);
    MatrixX3f out(a.rows(), 3);
    for (const float t : {0.1f, 0.25f, 0.9f}) {
        interpolate_vertices(a, b, t, out);
        for (Eigen::Index i = 0; i < a.rows(); ++i) {
            const float along = (out.row(i) - a.row(i)).norm();
            const float whole = (b.row(i) - a.row(i)).norm();
            EXPECT_NEAR(along, t * whole, 1e-3f);
            EXPECT_NEAR((b.row(i) - out.row(i)).norm(), (1.0f - t) * whole, 1e-3f);
        }
    }
}

TEST(InterpolateVertices, OutputMayAliasAnInput) {
    const MatrixX3f a = random_vertices(100, 5), b = random_vertices(100, 6);
    MatrixX3f in_place = a;
    interpolate_vertices(in_place, b, 0.25f, in_place);
    MatrixX3f expected(100, 3);
    interpolate_vertices(a, b, 0.25f, expected);
    EXPECT_TRUE((in_place.array() == expected.array()).all());
}

TEST(InterpolateVertices, RefusesMismatchedBuffers) {
    const MatrixX3f a = random_vertices(10, 7), b = random_vertices(11, 8);
    MatrixX3f out(10, 3);
    EXPECT_THROW(interpolate_vertices(a, b, 0.5f, out), Error);
    MatrixX3f small(9, 3);
    EXPECT_THROW(interpolate_vertices(a, a, 0.5f, small), Error);
}

TEST(MeshMorph, EvaluatesVerticesAndNormalsOfTheInBetweenMesh) {
    // A sphere morphing into an ellipsoid twice as tall: every in-between is an ellipsoid.
    const Mesh sphere = test::uv_sphere(1.0f, 16, 32);
    MatrixX3f tall = sphere.vertices;
    tall.col(1) *= 2.0f;
    const MeshMorph morph(sphere.vertices, tall, sphere.triangles);
    MatrixX3f vertices(morph.vertex_count(), 3), normals(morph.vertex_count(), 3);
    morph.evaluate(0.5f, vertices, normals);
    for (Eigen::Index i = 0; i < vertices.rows(); ++i) {
        EXPECT_NEAR(vertices(i, 1), 1.5f * sphere.vertices(i, 1), 1e-5f);
        if (test::sphere_pole(i, 16, 32))
            continue;
        // Outward: the normal of an ellipsoid points along (x, y / 1.5^2, z).
        const Eigen::Vector3f p = vertices.row(i);
        const Eigen::Vector3f expected = Eigen::Vector3f(p.x(), p.y() / 2.25f, p.z()).normalized();
        EXPECT_GT(normals.row(i).dot(expected), 0.97f) << "vertex " << i;
    }
    MatrixX3f wrong(3, 3);
    EXPECT_THROW(morph.evaluate(0.5f, wrong, normals), Error);
    EXPECT_THROW(MeshMorph(sphere.vertices, MatrixX3f(3, 3), sphere.triangles), Error);
}

}  // namespace
}  // namespace facetween::animate
