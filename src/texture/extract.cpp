#include "facetween/texture/extract.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "facetween/core/error.hpp"
#include "raster_util.hpp"

namespace facetween::texture {
namespace {

/// Projected vertices: pixel x, pixel y, depth (larger = closer), as three flat arrays.
struct Projected {
    std::vector<float> x, y, z;
};

Projected project(const Mesh& mesh, const ScaledOrthoCamera& camera) {
    const Eigen::Matrix<float, 3, 4> m = camera.image_from_model();
    const Eigen::Index n = mesh.vertices.rows();
    Projected p;
    p.x.resize(static_cast<std::size_t>(n));
    p.y.resize(static_cast<std::size_t>(n));
    p.z.resize(static_cast<std::size_t>(n));
    for (Eigen::Index i = 0; i < n; ++i) {
        const Eigen::Vector3f v = mesh.vertices.row(i).transpose();
        const Eigen::Vector3f q = m.leftCols<3>() * v + m.col(3);
        p.x[static_cast<std::size_t>(i)] = q.x();
        p.y[static_cast<std::size_t>(i)] = q.y();
        p.z[static_cast<std::size_t>(i)] = q.z();
    }
    return p;
}

/// Per vertex, the cosine of the angle between the (area-weighted) surface normal and the
/// direction towards the camera (+depth).
std::vector<float> facing_cosines(const Mesh& mesh, const ScaledOrthoCamera& camera) {
    MatrixX3f normals = MatrixX3f::Zero(mesh.vertices.rows(), 3);
    for (Eigen::Index f = 0; f < mesh.triangles.rows(); ++f) {
        const Eigen::Vector3f v0 = mesh.vertices.row(mesh.triangles(f, 0)).transpose();
        const Eigen::Vector3f v1 = mesh.vertices.row(mesh.triangles(f, 1)).transpose();
        const Eigen::Vector3f v2 = mesh.vertices.row(mesh.triangles(f, 2)).transpose();
        const Eigen::Vector3f n = (v1 - v0).cross(v2 - v0);  // length = twice the area
        for (int k = 0; k < 3; ++k)
            normals.row(mesh.triangles(f, k)) += n.transpose();
    }
    const Eigen::Vector3f towards_camera = camera.rotation.row(2).transpose();
    std::vector<float> cosines(static_cast<std::size_t>(mesh.vertices.rows()), 0.0f);
    for (Eigen::Index i = 0; i < normals.rows(); ++i) {
        const float length = normals.row(i).norm();
        if (length > 0)
            cosines[static_cast<std::size_t>(i)] = normals.row(i).dot(towards_camera) / length;
    }
    return cosines;
}

void check_mesh(const Mesh& mesh, const char* what) {
    const Eigen::Index n = mesh.vertices.rows();
    if (n == 0 || mesh.triangles.rows() == 0)
        fail(ErrorKind::model, "{}: the mesh is empty", what);
    if (mesh.triangles.minCoeff() < 0 || mesh.triangles.maxCoeff() >= n)
        fail(ErrorKind::model, "{}: a triangle refers to a vertex outside 0..{}", what, n - 1);
}

}  // namespace

void ExtractOptions::validate() const {
    if (size < 256 || size > 4096)
        fail(ErrorKind::usage, "texture size {} is outside 256..4096 (try 1024)", size);
    if (!(depth_tolerance >= 0 && depth_tolerance <= 0.5f))
        fail(ErrorKind::usage, "texture depth tolerance {} is outside 0..0.5", depth_tolerance);
    if (!(silhouette_fade >= 0 && silhouette_fade <= 0.5f))
        fail(ErrorKind::usage, "texture silhouette fade {} is outside 0..0.5", silhouette_fade);
}

ExtractedTexture extract_texture(const Image& photo, const Mesh& fitted,
                                 const ScaledOrthoCamera& camera, const UvRaster& raster,
                                 const ExtractOptions& options) {
    options.validate();
    if (raster.size != options.size)
        fail(ErrorKind::usage,
             "texture extraction: the UV raster is {0} x {0} but {1} x {1} was requested",
             raster.size, options.size);
    check_mesh(fitted, "texture extraction");
    if (raster.triangle_count != fitted.triangles.rows() ||
        raster.vertex_count != fitted.vertices.rows())
        fail(ErrorKind::usage,
             "texture extraction: the UV raster was built for {} vertices / {} triangles, the mesh "
             "has {} / {}",
             raster.vertex_count, raster.triangle_count, fitted.vertices.rows(),
             fitted.triangles.rows());
    if (photo.empty() || photo.channels != 3 ||
        photo.pixels.size() != photo.row_stride() * photo.height)
        fail(ErrorKind::input, "texture extraction: the photo is empty or not RGB");

    const Projected p = project(fitted, camera);
    float x_min = std::numeric_limits<float>::infinity(), y_min = x_min, x_max = -x_min,
          y_max = -x_min;
    for (std::size_t i = 0; i < p.x.size(); ++i) {
        if (!std::isfinite(p.x[i]) || !std::isfinite(p.y[i]) || !std::isfinite(p.z[i]))
            fail(ErrorKind::input,
                 "texture extraction: the fitted mesh projects to non-finite pixels");
        x_min = std::min(x_min, p.x[i]);
        x_max = std::max(x_max, p.x[i]);
        y_min = std::min(y_min, p.y[i]);
        y_max = std::max(y_max, p.y[i]);
    }
    const float box_w = x_max - x_min, box_h = y_max - y_min;
    if (box_w < 8 || box_h < 8)
        fail(ErrorKind::input,
             "texture extraction: the fitted face is only {:.1f} x {:.1f} pixels in the photo",
             box_w, box_h);
    if (box_w > photo.width || box_h > photo.height)
        fail(ErrorKind::input,
             "texture extraction: the photo ({} x {}) is smaller than the fitted face box ({:.0f} "
             "x {:.0f} pixels)",
             photo.width, photo.height, box_w, box_h);
    const float inside_w = std::min<float>(x_max, photo.width - 1.0f) - std::max(x_min, 0.0f);
    const float inside_h = std::min<float>(y_max, photo.height - 1.0f) - std::max(y_min, 0.0f);
    if (inside_w <= 0 || inside_h <= 0 || inside_w * inside_h < 0.5f * box_w * box_h)
        fail(ErrorKind::input,
             "texture extraction: the fitted face box ({:.0f}, {:.0f}) - ({:.0f}, {:.0f}) lies "
             "mostly outside the {} x {} "
             "photo (a fit of another photo?)",
             x_min, y_min, x_max, y_max, photo.width, photo.height);

    // Depth buffer over the face box (inside the photo), with a 1-pixel empty frame so the
    // distance to the silhouette is measured to the photo border too.
    const int bx0 = std::max(0, static_cast<int>(std::floor(x_min))) - 1;
    const int by0 = std::max(0, static_cast<int>(std::floor(y_min))) - 1;
    const int bx1 = std::min(photo.width - 1, static_cast<int>(std::ceil(x_max))) + 1;
    const int by1 = std::min(photo.height - 1, static_cast<int>(std::ceil(y_max))) + 1;
    const int bw = bx1 - bx0 + 1, bh = by1 - by0 + 1;
    cv::Mat depth(bh, bw, CV_32F, cv::Scalar(-std::numeric_limits<float>::infinity()));
    cv::Mat covered(bh, bw, CV_8U, cv::Scalar(0));
    for (Eigen::Index f = 0; f < fitted.triangles.rows(); ++f) {
        const int i0 = fitted.triangles(f, 0), i1 = fitted.triangles(f, 1),
                  i2 = fitted.triangles(f, 2);
        const float z0 = p.z[i0], z1 = p.z[i1], z2 = p.z[i2];
        detail::scan_triangle({p.x[i0] - bx0, p.y[i0] - by0}, {p.x[i1] - bx0, p.y[i1] - by0},
                              {p.x[i2] - bx0, p.y[i2] - by0}, 1, 1, bw - 2, bh - 2,
                              [&](int x, int y, float b0, float b1, float b2) {
                                  const float z = b0 * z0 + b1 * z1 + b2 * z2;
                                  float& d = depth.at<float>(y, x);
                                  if (z > d)
                                      d = z;
                                  covered.at<std::uint8_t>(y, x) = 255;
                              });
    }
    cv::Mat silhouette_distance;
    cv::distanceTransform(covered, silhouette_distance, cv::DIST_L2, cv::DIST_MASK_3);

    const std::vector<float> cosines = facing_cosines(fitted, camera);
    const float tolerance = options.depth_tolerance * std::hypot(box_w, box_h);
    const float inv_fade =
        options.silhouette_fade > 0 ? 1.0f / (options.silhouette_fade * box_w) : 1e30f;

    const int size = raster.size;
    ExtractedTexture result;
    result.color = Image(size, size, 3, 0);
    result.confidence.assign(static_cast<std::size_t>(size) * size, 0.0f);
    const float max_x = photo.width - 1.0f, max_y = photo.height - 1.0f;
    const MatrixX3i& tris = fitted.triangles;

    cv::parallel_for_(cv::Range(0, size), [&](const cv::Range& rows) {
        for (int ty = rows.start; ty < rows.end; ++ty) {
            for (int tx = 0; tx < size; ++tx) {
                const std::size_t i = static_cast<std::size_t>(ty) * size + tx;
                const std::int32_t f = raster.triangle[i];
                if (f < 0)
                    continue;
                const float b0 = raster.bary[3 * i], b1 = raster.bary[3 * i + 1],
                            b2 = raster.bary[3 * i + 2];
                const int i0 = tris(f, 0), i1 = tris(f, 1), i2 = tris(f, 2);
                const float facing = b0 * cosines[i0] + b1 * cosines[i1] + b2 * cosines[i2];
                if (facing <= 0)
                    continue;
                const float px = b0 * p.x[i0] + b1 * p.x[i1] + b2 * p.x[i2];
                const float py = b0 * p.y[i0] + b1 * p.y[i1] + b2 * p.y[i2];
                const float pz = b0 * p.z[i0] + b1 * p.z[i1] + b2 * p.z[i2];
                const int ix = static_cast<int>(std::lround(px)) - bx0,
                          iy = static_cast<int>(std::lround(py)) - by0;
                if (ix < 1 || iy < 1 || ix > bw - 2 || iy > bh - 2)
                    continue;
                if (pz < depth.at<float>(iy, ix) - tolerance)
                    continue;  // hidden behind other surface
                const float fade = std::min(1.0f, silhouette_distance.at<float>(iy, ix) * inv_fade);
                const float confidence =
                    facing * fade * fade * (3.0f - 2.0f * fade);  // smoothstep fade
                if (confidence <= 0)
                    continue;
                // Bilinear sample of the photo.
                const float sx = std::clamp(px, 0.0f, max_x), sy = std::clamp(py, 0.0f, max_y);
                const int x0 =
                    std::min(static_cast<int>(sx), photo.width - 2 < 0 ? 0 : photo.width - 2);
                const int y0 =
                    std::min(static_cast<int>(sy), photo.height - 2 < 0 ? 0 : photo.height - 2);
                const int x1 = std::min(x0 + 1, photo.width - 1),
                          y1 = std::min(y0 + 1, photo.height - 1);
                const float fx = sx - x0, fy = sy - y0;
                const std::uint8_t* c00 = photo.at(x0, y0);
                const std::uint8_t* c01 = photo.at(x1, y0);
                const std::uint8_t* c10 = photo.at(x0, y1);
                const std::uint8_t* c11 = photo.at(x1, y1);
                std::uint8_t* out = result.color.at(tx, ty);
                for (int c = 0; c < 3; ++c) {
                    const float top = c00[c] + fx * (c01[c] - c00[c]);
                    const float bottom = c10[c] + fx * (c11[c] - c10[c]);
                    out[c] = static_cast<std::uint8_t>(top + fy * (bottom - top) + 0.5f);
                }
                result.confidence[i] = confidence;
            }
        }
    });
    return result;
}

std::vector<Eigen::Vector2f> landmarks_in_uv(const FaceLandmarks& landmarks, const Mesh& fitted,
                                             const ScaledOrthoCamera& camera) {
    check_mesh(fitted, "landmarks in UV");
    if (fitted.uvs.rows() != fitted.vertices.rows())
        fail(ErrorKind::model, "landmarks in UV: the mesh has {} uvs for {} vertices",
             fitted.uvs.rows(), fitted.vertices.rows());
    const Projected p = project(fitted, camera);
    struct Tri {
        Eigen::Vector2f a, b, c;
        float za, zb, zc;
        int f;
    };
    std::vector<Tri> front;
    for (Eigen::Index f = 0; f < fitted.triangles.rows(); ++f) {
        const int i0 = fitted.triangles(f, 0), i1 = fitted.triangles(f, 1),
                  i2 = fitted.triangles(f, 2);
        const Eigen::Vector2f a(p.x[i0], p.y[i0]), b(p.x[i1], p.y[i1]), c(p.x[i2], p.y[i2]);
        // Counter-clockwise from outside in model space (y up) is clockwise in the y-down photo.
        const float cross = (b - a).x() * (c - a).y() - (b - a).y() * (c - a).x();
        if (cross < 0)
            front.push_back({a, b, c, p.z[i0], p.z[i1], p.z[i2], static_cast<int>(f)});
    }
    if (front.empty())
        fail(ErrorKind::model, "landmarks in UV: no triangle of the fitted mesh faces the camera");

    auto uv_at = [&](int f, float b0, float b1, float b2) {
        const Eigen::Vector2f uv = b0 * fitted.uvs.row(fitted.triangles(f, 0)).transpose() +
                                   b1 * fitted.uvs.row(fitted.triangles(f, 1)).transpose() +
                                   b2 * fitted.uvs.row(fitted.triangles(f, 2)).transpose();
        return Eigen::Vector2f(uv.cwiseMax(0.0f).cwiseMin(1.0f));
    };
    std::vector<Eigen::Vector2f> result;
    result.reserve(landmark_count);
    for (const Eigen::Vector2f& q : landmarks.points) {
        if (!q.allFinite())
            fail(ErrorKind::input, "landmarks in UV: a landmark is not finite");
        int best = -1;
        float best_z = -std::numeric_limits<float>::infinity();
        Eigen::Vector3f best_bary = Eigen::Vector3f::Zero();
        float nearest = std::numeric_limits<float>::infinity();
        for (const Tri& t : front) {
            const Eigen::Vector2f e1 = t.b - t.a, e2 = t.c - t.a, d = q - t.a;
            const float det = e1.x() * e2.y() - e1.y() * e2.x();
            if (det == 0)
                continue;
            const float b1 = (d.x() * e2.y() - d.y() * e2.x()) / det;
            const float b2 = (e1.x() * d.y() - e1.y() * d.x()) / det;
            const float b0 = 1 - b1 - b2;
            if (b0 >= 0 && b1 >= 0 && b2 >= 0) {
                const float z = b0 * t.za + b1 * t.zb + b2 * t.zc;
                if (nearest > 0 || z > best_z) {
                    nearest = 0;
                    best_z = z;
                    best = t.f;
                    best_bary = {b0, b1, b2};
                }
            } else if (nearest > 0) {
                // Closest point on the triangle's edges.
                const Eigen::Vector2f corners[3] = {t.a, t.b, t.c};
                for (int k = 0; k < 3; ++k) {
                    const Eigen::Vector2f s = corners[k], e = corners[(k + 1) % 3] - s;
                    const float len2 = e.squaredNorm();
                    const float u = len2 > 0 ? std::clamp((q - s).dot(e) / len2, 0.0f, 1.0f) : 0.0f;
                    const float dist = (s + u * e - q).norm();
                    if (dist < nearest) {
                        nearest = dist;
                        best = t.f;
                        best_bary = Eigen::Vector3f::Zero();
                        best_bary[k] = 1 - u;
                        best_bary[(k + 1) % 3] = u;
                    }
                }
            }
        }
        result.push_back(uv_at(best, best_bary[0], best_bary[1], best_bary[2]));
    }
    return result;
}

}  // namespace facetween::texture
