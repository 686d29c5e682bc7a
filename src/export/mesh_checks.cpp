#include "mesh_checks.hpp"

#include <cmath>

#include <Eigen/Geometry>

namespace facetween::exporter::detail {

void check_mesh(const Mesh& mesh, const std::string& what) {
    const Eigen::Index n = mesh.vertex_count();
    if (n == 0)
        fail(ErrorKind::internal, "{}: the mesh has no vertices", what);
    if (mesh.uvs.rows() != 0 && mesh.uvs.rows() != n)
        fail(ErrorKind::internal, "{}: {} vertices but {} uvs", what, n, mesh.uvs.rows());
    if (mesh.normals.rows() != 0 && mesh.normals.rows() != n)
        fail(ErrorKind::internal, "{}: {} vertices but {} normals", what, n, mesh.normals.rows());
    if (mesh.triangle_count() > 0 &&
        (mesh.triangles.minCoeff() < 0 || mesh.triangles.maxCoeff() >= n))
        fail(ErrorKind::internal, "{}: a triangle uses a vertex outside 0 .. {}", what, n - 1);
    check_finite(mesh.vertices, what + " vertices");
    check_finite(mesh.uvs, what + " uvs");
    check_finite(mesh.normals, what + " normals");
}

void vertex_normals(const MatrixX3f& vertices, const MatrixX3i& triangles, MatrixX3f& normals) {
    normals.setZero(vertices.rows(), 3);
    for (Eigen::Index f = 0; f < triangles.rows(); ++f) {
        const int i = triangles(f, 0), j = triangles(f, 1), k = triangles(f, 2);
        const Eigen::Vector3f a = vertices.row(i), b = vertices.row(j), c = vertices.row(k);
        const Eigen::Vector3f n = (b - a).cross(c - a);  // length = twice the area
        normals.row(i) += n;
        normals.row(j) += n;
        normals.row(k) += n;
    }
    for (Eigen::Index v = 0; v < normals.rows(); ++v) {
        const float length = normals.row(v).norm();
        if (length > 0 && std::isfinite(length)) {
            normals.row(v) /= length;
        } else {
            normals.row(v) << 0.0f, 0.0f, 1.0f;
        }
    }
}

}  // namespace facetween::exporter::detail
