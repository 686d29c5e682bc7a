#include "facetween/core/normals.hpp"

#include <vector>

#include <gtest/gtest.h>
#include <Eigen/Geometry>

#include "facetween/core/error.hpp"
#include "test_meshes.hpp"

namespace facetween {
namespace {

MatrixX3f normals_of(const Mesh& mesh) {
    const NormalComputer computer(mesh.triangles, mesh.vertex_count());
    MatrixX3f normals(mesh.vertex_count(), 3);
    computer.compute(mesh.vertices, normals);
    return normals;
}

/// Straightforward reference: per vertex, the sum of the area-weighted face normals around it.
MatrixX3f reference_normals(const Mesh& mesh) {
    MatrixX3f sum = MatrixX3f::Zero(mesh.vertex_count(), 3);
    for (Eigen::Index f = 0; f < mesh.triangle_count(); ++f) {
        const Eigen::Vector3f a = mesh.vertices.row(mesh.triangles(f, 0));
        const Eigen::Vector3f b = mesh.vertices.row(mesh.triangles(f, 1));
        const Eigen::Vector3f c = mesh.vertices.row(mesh.triangles(f, 2));
        const Eigen::Vector3f weighted = (b - a).cross(c - a);  // |.| = 2 area
        for (int k = 0; k < 3; ++k)
            sum.row(mesh.triangles(f, k)) += weighted.transpose();
    }
    for (Eigen::Index v = 0; v < sum.rows(); ++v)
        sum.row(v).normalize();
    return sum;
}

TEST(NormalComputer, SphereNormalsPointOutwardsAlongTheRadius) {
    const Mesh sphere = test::uv_sphere(50.0f, 32, 64);
    const MatrixX3f normals = normals_of(sphere);
    for (Eigen::Index i = 0; i < sphere.vertex_count(); ++i) {
        if (test::sphere_pole(i, 32, 64))
            continue;
        const Eigen::Vector3f radial = sphere.vertices.row(i).normalized();
        EXPECT_NEAR(normals.row(i).norm(), 1.0f, 1e-5f);
        EXPECT_GT(normals.row(i).dot(radial), 0.995f) << "vertex " << i;
    }
}

TEST(NormalComputer, PlanarMeshNormalsArePerpendicularToEveryEdge) {
    // A jittered grid, tilted: every vertex normal must be the plane's normal.
    for (const unsigned seed : {1u, 2u, 3u}) {
        Mesh grid = test::jittered_grid(12, 9, seed);
        const Eigen::Matrix3f rotation =
            (Eigen::AngleAxisf(0.7f * seed, Eigen::Vector3f(1, 2, 3).normalized()))
                .toRotationMatrix();
        grid.vertices = (grid.vertices * rotation.transpose()).eval();
        const MatrixX3f normals = normals_of(grid);
        const Eigen::Vector3f plane_normal = rotation.col(2);
        for (Eigen::Index f = 0; f < grid.triangle_count(); ++f) {
            for (int k = 0; k < 3; ++k) {
                const Eigen::Vector3f edge = grid.vertices.row(grid.triangles(f, (k + 1) % 3)) -
                                             grid.vertices.row(grid.triangles(f, k));
                const Eigen::Vector3f n = normals.row(grid.triangles(f, k));
                EXPECT_NEAR(n.dot(edge.normalized()), 0.0f, 1e-5f);
                EXPECT_GT(n.dot(plane_normal), 0.9999f);  // and on the CCW side
            }
        }
    }
}

TEST(NormalComputer, CubeCornerNormalsLieInsideTheCornerAndPointOut) {
    const Mesh box = test::cube(2.0f);
    const MatrixX3f normals = normals_of(box);
    for (Eigen::Index i = 0; i < 8; ++i) {
        const Eigen::Vector3f corner = box.vertices.row(i);
        for (int axis = 0; axis < 3; ++axis) {
            // Each component has the corner's sign: the normal leans into all three faces.
            EXPECT_GT(normals(i, axis) * corner[axis], 0.1f) << "corner " << i << " axis " << axis;
        }
    }
}

TEST(NormalComputer, MatchesAReferenceOnRandomMeshes) {
    for (const unsigned seed : {11u, 12u, 13u}) {
        const Mesh mesh = test::random_mesh(300, 900, seed);
        const MatrixX3f normals = normals_of(mesh);
        const MatrixX3f expected = reference_normals(mesh);
        for (Eigen::Index v = 0; v < mesh.vertex_count(); ++v) {
            EXPECT_GT(normals.row(v).dot(expected.row(v)), 0.99999f) << "vertex " << v;
        }
    }
}

TEST(NormalComputer, IsInvariantToTranslationAndScaleAndFollowsRotation) {
    const Mesh mesh = test::random_mesh(200, 500, 21);
    const MatrixX3f normals = normals_of(mesh);
    Mesh moved = mesh;
    const Eigen::Matrix3f rotation =
        Eigen::AngleAxisf(1.1f, Eigen::Vector3f(0.3f, -1, 0.5f).normalized()).toRotationMatrix();
    moved.vertices =
        ((3.5f * mesh.vertices * rotation.transpose()).rowwise() + Eigen::RowVector3f(10, -20, 30))
            .eval();
    const MatrixX3f moved_normals = normals_of(moved);
    const MatrixX3f expected = normals * rotation.transpose();
    EXPECT_LT((moved_normals - expected).cwiseAbs().maxCoeff(), 1e-4f);
}

TEST(NormalComputer, IsolatedAndDegenerateVerticesGetAFiniteDefault) {
    Mesh mesh;
    mesh.vertices.resize(5, 3);
    mesh.vertices << 0, 0, 0, 1, 0, 0, 0, 1, 0, 2, 2, 2, 2, 2, 2;
    mesh.triangles.resize(2, 3);
    mesh.triangles << 0, 1, 2, 3, 4, 3;  // vertex 3/4 only in a degenerate triangle
    const MatrixX3f normals = normals_of(mesh);
    EXPECT_TRUE(normals.allFinite());
    EXPECT_TRUE(normals.row(0).isApprox(Eigen::RowVector3f(0, 0, 1)));
    EXPECT_TRUE(normals.row(3).isApprox(Eigen::RowVector3f(0, 0, 1)));
}

TEST(ComputeVertexNormals, EqualsTheStraightforwardSumBitForBit) {
    // The written meshes (OBJ, glTF) depend on the bits: a sum in triangle order and a division
    // by the Eigen norm, as the reference does.
    for (const unsigned seed : {31u, 32u}) {
        const Mesh mesh = test::random_mesh(300, 900, seed);
        const MatrixX3f expected = reference_normals(mesh);
        MatrixX3f normals;
        compute_vertex_normals(mesh.vertices, mesh.triangles, normals);
        ASSERT_EQ(normals.rows(), mesh.vertex_count());
        for (Eigen::Index v = 0; v < mesh.vertex_count(); ++v) {
            if (expected.row(v).isZero(0.0f))
                continue;  // in no triangle: the reference leaves it zero
            for (int k = 0; k < 3; ++k)
                EXPECT_EQ(normals(v, k), expected(v, k)) << "vertex " << v;
        }
    }
}

TEST(ComputeVertexNormals, IsNormalComputerForOneMeshAndChecksTheTriangles) {
    const Mesh sphere = test::uv_sphere(10.0f, 12, 24);
    MatrixX3f normals(1, 3);  // resized
    compute_vertex_normals(sphere.vertices, sphere.triangles, normals);
    EXPECT_EQ(normals, normals_of(sphere));
    MatrixX3i triangles(1, 3);
    triangles << 0, 1, 3;
    MatrixX3f out;
    EXPECT_THROW(compute_vertex_normals(MatrixX3f::Zero(3, 3), triangles, out), Error);
}

TEST(NormalComputer, RefusesBadTopologyAndBuffers) {
    MatrixX3i triangles(1, 3);
    triangles << 0, 1, 3;
    EXPECT_THROW(NormalComputer(triangles, 3), Error);
    triangles << 0, -1, 2;
    EXPECT_THROW(NormalComputer(triangles, 3), Error);
    triangles << 0, 1, 2;
    const NormalComputer computer(triangles, 3);
    MatrixX3f vertices = MatrixX3f::Zero(3, 3), normals(2, 3);
    EXPECT_THROW(computer.compute(vertices, normals), Error);
    MatrixX3f too_few = MatrixX3f::Zero(2, 3), ok(3, 3);
    EXPECT_THROW(computer.compute(too_few, ok), Error);
}

}  // namespace
}  // namespace facetween
