#include "facetween/texture/uv_raster.hpp"

#include "facetween/core/error.hpp"
#include "raster_util.hpp"

namespace facetween::texture {

UvRaster build_uv_raster(const Mesh& mesh, int size) {
    if (size < 16 || size > 8192)
        fail(ErrorKind::usage, "UV raster size {} is outside 16..8192", size);
    if (mesh.uvs.rows() == 0)
        fail(ErrorKind::model, "UV raster: the mesh has no texture coordinates");
    if (mesh.uvs.rows() != mesh.vertices.rows())
        fail(ErrorKind::model, "UV raster: the mesh has {} uvs but {} vertices", mesh.uvs.rows(),
             mesh.vertices.rows());
    if (!mesh.uvs.allFinite())
        fail(ErrorKind::model, "UV raster: a texture coordinate is not finite");
    const Eigen::Index vertices = mesh.uvs.rows();
    if (mesh.triangles.size() > 0 &&
        (mesh.triangles.minCoeff() < 0 || mesh.triangles.maxCoeff() >= vertices))
        fail(ErrorKind::model, "UV raster: a triangle refers to a vertex outside 0..{}",
             vertices - 1);

    UvRaster raster;
    raster.size = size;
    raster.triangle_count = mesh.triangles.rows();
    raster.vertex_count = vertices;
    const std::size_t texels = static_cast<std::size_t>(size) * size;
    raster.triangle.assign(texels, -1);
    raster.bary.assign(texels * 3, 0.0f);
    for (Eigen::Index f = 0; f < mesh.triangles.rows(); ++f) {
        Eigen::Vector2f p[3];
        for (int k = 0; k < 3; ++k) {
            const Eigen::Vector2f uv = mesh.uvs.row(mesh.triangles(f, k)).transpose();
            p[k] = uv * static_cast<float>(size) -
                   Eigen::Vector2f::Constant(0.5f);  // texel-centre units
        }
        detail::scan_triangle(p[0], p[1], p[2], 0, 0, size - 1, size - 1,
                              [&](int x, int y, float b0, float b1, float b2) {
                                  const std::size_t i = static_cast<std::size_t>(y) * size + x;
                                  raster.triangle[i] = static_cast<std::int32_t>(f);
                                  raster.bary[3 * i] = b0;
                                  raster.bary[3 * i + 1] = b1;
                                  raster.bary[3 * i + 2] = b2;
                              });
    }
    for (std::int32_t t : raster.triangle)
        raster.face_texels += t >= 0;
    return raster;
}

}  // namespace facetween::texture
