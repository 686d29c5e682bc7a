#include "mesh_checks.hpp"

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
    if (const std::string problem = mesh_parts_problem(mesh); !problem.empty())
        fail(ErrorKind::internal, "{}: {}", what, problem);
}

}  // namespace facetween::exporter::detail
