#include "facetween/core/mesh.hpp"

#include <fmt/format.h>

namespace facetween {

std::string mesh_parts_problem(const Mesh& mesh) {
    if (mesh.parts.empty())
        return {};
    Eigen::Index vertex_end = mesh.parts.front().first_vertex;
    Eigen::Index triangle_end = mesh.parts.front().first_triangle;
    const Eigen::Index main_vertices = vertex_end;
    for (Eigen::Index f = 0; f < triangle_end && f < mesh.triangle_count(); ++f) {
        if (mesh.triangles.row(f).maxCoeff() >= main_vertices)
            return fmt::format("triangle {} of the main surface uses a part's vertex", f);
    }
    for (const MeshPart& p : mesh.parts) {
        if (p.first_vertex < vertex_end || p.first_triangle < triangle_end || p.vertex_count < 0 ||
            p.triangle_count < 0)
            return fmt::format("part '{}' is out of order", p.name);
        vertex_end = p.first_vertex + p.vertex_count;
        triangle_end = p.first_triangle + p.triangle_count;
        if (vertex_end > mesh.vertex_count() || triangle_end > mesh.triangle_count())
            return fmt::format("part '{}' has rows outside the mesh", p.name);
        for (Eigen::Index f = p.first_triangle; f < triangle_end; ++f) {
            if (mesh.triangles.row(f).minCoeff() < p.first_vertex ||
                mesh.triangles.row(f).maxCoeff() >= vertex_end)
                return fmt::format("triangle {} of part '{}' uses a vertex outside the part", f,
                                   p.name);
        }
    }
    return {};
}

}  // namespace facetween
