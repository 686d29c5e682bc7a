#include "facetween/texture/extract.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif
#include <limits>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "facetween/core/error.hpp"
#include "facetween/core/rgbx.hpp"
#include "raster_util.hpp"

namespace facetween::texture {
namespace {

/// 3t^2 - 2t^3: 0 at 0, 1 at 1, flat at both (t in [0, 1]).
inline float smoothstep01(float t) {
    return t * t * (3 - 2 * t);
}

/// Projected vertices: pixel x, pixel y, depth (larger = closer), as three flat arrays.
struct Projected {
    std::vector<float> x, y, z;
};

Projected project(const Mesh& mesh, const PhotoCamera& camera) {
    const Eigen::Index n = mesh.vertices.rows();
    Projected p;
    p.x.resize(static_cast<std::size_t>(n));
    p.y.resize(static_cast<std::size_t>(n));
    p.z.resize(static_cast<std::size_t>(n));
    for (Eigen::Index i = 0; i < n; ++i) {
        const Eigen::Vector3f v = mesh.vertices.row(i).transpose();
        const Eigen::Vector3f q = camera.project(v);
        p.x[static_cast<std::size_t>(i)] = q.x();
        p.y[static_cast<std::size_t>(i)] = q.y();
        p.z[static_cast<std::size_t>(i)] = q.z();
    }
    return p;
}

/// Per vertex, the cosine of the angle between the (area-weighted) surface normal and the
/// direction towards the camera (+depth).
std::vector<float> facing_cosines(const Mesh& mesh, const PhotoCamera& camera) {
    MatrixX3f normals = MatrixX3f::Zero(mesh.vertices.rows(), 3);
    for (Eigen::Index f = 0; f < mesh.triangles.rows(); ++f) {
        const Eigen::Vector3f v0 = mesh.vertices.row(mesh.triangles(f, 0)).transpose();
        const Eigen::Vector3f v1 = mesh.vertices.row(mesh.triangles(f, 1)).transpose();
        const Eigen::Vector3f v2 = mesh.vertices.row(mesh.triangles(f, 2)).transpose();
        const Eigen::Vector3f n = (v1 - v0).cross(v2 - v0);  // length = twice the area
        for (int k = 0; k < 3; ++k)
            normals.row(mesh.triangles(f, k)) += n.transpose();
    }
    std::vector<float> cosines(static_cast<std::size_t>(mesh.vertices.rows()), 0.0f);
    for (Eigen::Index i = 0; i < normals.rows(); ++i) {
        const Eigen::Vector3f towards =
            camera.towards_camera(mesh.vertices.row(i).transpose()).normalized();
        const float length = normals.row(i).norm();
        if (length > 0)
            cosines[static_cast<std::size_t>(i)] = normals.row(i).dot(towards) / length;
    }
    return cosines;
}

/// Bilinear sample of RGBX texels: p[0], p[1] (top), p[stride], p[stride + 1] (bottom), with
/// weights fx, fy in [0, 256] towards the right and the bottom.
inline std::uint32_t bilinear_rgbx(const std::uint32_t* p, std::size_t stride, std::uint32_t fx,
                                   std::uint32_t fy) {
#if defined(__SSE2__)
    const __m128i zero = _mm_setzero_si128();
    const __m128i top =
        _mm_unpacklo_epi8(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(p)), zero);
    const __m128i bottom =
        _mm_unpacklo_epi8(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(p + stride)), zero);
    const __m128i wy = _mm_set1_epi16(static_cast<short>(fy));
    const __m128i iwy = _mm_set1_epi16(static_cast<short>(256 - fy));
    const __m128i half = _mm_set1_epi16(128);
    // [left, right] 16-bit after the vertical blend (at most 255 * 256 + 128: no overflow).
    const __m128i v = _mm_srli_epi16(
        _mm_add_epi16(_mm_add_epi16(_mm_mullo_epi16(top, iwy), _mm_mullo_epi16(bottom, wy)), half),
        8);
    const __m128i wx = _mm_unpacklo_epi64(_mm_set1_epi16(static_cast<short>(256 - fx)),
                                          _mm_set1_epi16(static_cast<short>(fx)));
    const __m128i h = _mm_mullo_epi16(v, wx);
    const __m128i sum =
        _mm_srli_epi16(_mm_add_epi16(_mm_add_epi16(h, _mm_srli_si128(h, 8)), half), 8);
    return static_cast<std::uint32_t>(_mm_cvtsi128_si32(_mm_packus_epi16(sum, sum)));
#else
    return lerp_rgbx(lerp_rgbx(p[0], p[1], fx), lerp_rgbx(p[stride], p[stride + 1], fx), fy);
#endif
}

/// Per triangle, the plane equations value = a x + b y + c over texel coordinates (x, y) of the
/// projected x, y, depth and the facing cosine: #F x 12 floats. Built from the mesh's uvs; empty
/// when the mesh has none or they are not the ones the raster was built from (checked on a
/// sample of texels against the raster's barycentrics), in which case the caller interpolates
/// with the barycentrics.
std::vector<float> texel_planes(const Mesh& mesh, const UvRaster& raster, const Projected& p,
                                const std::vector<float>& cosines) {
    if (mesh.uvs.rows() != mesh.vertices.rows() || !mesh.uvs.allFinite())
        return {};
    const MatrixX3i& tris = mesh.triangles;
    const std::size_t count = static_cast<std::size_t>(tris.rows());
    const float size = static_cast<float>(raster.size);
    std::vector<float> planes(count * 12, 0.0f);
    for (std::size_t f = 0; f < count; ++f) {
        const int v[3] = {tris(f, 0), tris(f, 1), tris(f, 2)};
        Eigen::Vector2f q[3];
        for (int k = 0; k < 3; ++k)
            q[k] = mesh.uvs.row(v[k]).transpose() * size - Eigen::Vector2f::Constant(0.5f);
        const float area = (q[1].x() - q[0].x()) * (q[2].y() - q[0].y()) -
                           (q[1].y() - q[0].y()) * (q[2].x() - q[0].x());
        if (!(std::abs(area) > 1e-12f))
            continue;  // covers no texel of the raster
        const float inv = 1.0f / area;
        // Barycentric weight k = ax_k x + ay_k y + c_k (the raster's scan conversion).
        float ax[3], ay[3], c[3];
        for (int k = 0; k < 3; ++k) {
            const Eigen::Vector2f& s = q[(k + 1) % 3];
            const Eigen::Vector2f& e = q[(k + 2) % 3];
            ax[k] = (s.y() - e.y()) * inv;
            ay[k] = (e.x() - s.x()) * inv;
            c[k] = (s.x() * e.y() - s.y() * e.x()) * inv;
        }
        const std::vector<float>* values[4] = {&p.x, &p.y, &p.z, &cosines};
        float* out = planes.data() + 12 * f;
        for (int j = 0; j < 4; ++j) {
            const std::vector<float>& val = *values[j];
            for (int k = 0; k < 3; ++k) {
                const float w = val[static_cast<std::size_t>(v[k])];
                out[3 * j] += ax[k] * w;
                out[3 * j + 1] += ay[k] * w;
                out[3 * j + 2] += c[k] * w;
            }
        }
    }
    // The uvs must be the raster's: compare with its barycentrics on a sample of face texels.
    const std::size_t texels = raster.triangle.size();
    const std::size_t stride = std::max<std::size_t>(1, texels / 257);
    for (std::size_t i = stride / 2; i < texels; i += stride) {
        const std::int32_t f = raster.triangle[i];
        if (f < 0)
            continue;
        const float x = static_cast<float>(i % raster.size),
                    y = static_cast<float>(i / raster.size);
        const float* e = planes.data() + 12 * static_cast<std::size_t>(f);
        float from_bary = 0;
        for (int k = 0; k < 3; ++k)
            from_bary += raster.bary[3 * i + k] * p.x[static_cast<std::size_t>(tris(f, k))];
        if (!(std::abs(e[0] * x + e[1] * y + e[2] - from_bary) < 0.05f))
            return {};
    }
    return planes;
}

void check_mesh(const Mesh& mesh, const char* what) {
    const Eigen::Index n = mesh.vertices.rows();
    if (n == 0 || mesh.triangles.rows() == 0)
        fail(ErrorKind::model, "{}: the mesh is empty", what);
    if (mesh.triangles.minCoeff() < 0 || mesh.triangles.maxCoeff() >= n)
        fail(ErrorKind::model, "{}: a triangle refers to a vertex outside 0..{}", what, n - 1);
}

/// Where a cell next to the face's outline may show the photo's backdrop: its sample `c` is
/// judged by how far it lies from the local skin colour towards the local backdrop colour,
/// along = (c - skin) . toward (grey levels); it loses strength x smoothstep((along - start) x
/// inv_width) of its confidence (0 < strength <= 1).
struct BackdropCell {
    float skin[3] = {0, 0, 0};
    float toward[3] = {0, 0, 0};  // features^T x the unit vector from skin to backdrop in features
    float start = 0, inv_width = 0;
    float strength = 0;
};

/// The tested cells of a distance grid: index[cell] into cells, -1 for a cell with no test.
struct BackdropTest {
    std::vector<std::int32_t> index;
    std::vector<BackdropCell> cells;
};

/// Everything the per-texel pass reads, as plain values and pointers: sample_rows takes it by
/// value, so the compiler keeps it in registers instead of reloading it after every byte store.
struct TexelPass {
    int size = 0;
    const std::int32_t* triangle = nullptr;  // the raster's
    const float* bary = nullptr;
    const float* planes = nullptr;  // texel_planes(), or nullptr: use bary
    const int* tris = nullptr;      // #F x 3
    const float *px = nullptr, *py = nullptr, *pz = nullptr, *cosines = nullptr;
    const float* depth = nullptr;     // box, bw x bh
    const float* distance = nullptr;  // box in cells of 2^distance_shift pixels, in cells
    std::size_t box_stride = 0, distance_stride = 0;
    int distance_shift = 0;
    float distance_max_x = 0, distance_max_y = 0;  // the last cell's column and row
    int bx0 = 0, by0 = 0, bw = 0, bh = 0;
    float tolerance = 0;
    // The fade, in cells: 0 up to fade_start, 1 from fade_start + 1 / inv_fade; read bilinearly
    // below bilinear_below (a cell more, for the nearest cell's error).
    float inv_fade = 0, fade_start = 0, bilinear_below = 0;
    const std::int32_t* backdrop_index = nullptr;  // BackdropTest::index, or nullptr: no test
    const BackdropCell* backdrop = nullptr;        // BackdropTest::cells
    float backdrop_below = 0;                      // cells at this distance and beyond: no test
    const std::uint32_t* box_rgbx = nullptr;       // the photo over the box, bw x bh, RGBX
    float max_x = 0, max_y = 0;                    // photo width - 1, height - 1
    std::uint8_t* color = nullptr;                 // size x size RGB
    float* confidence = nullptr;                   // size x size
};

/// The distance to the silhouette (in cells) at box pixel coordinates (x, y), bilinearly
/// between the centres of the cells (cell k's centre is at pixel (k + 0.5) * step - 0.5).
float bilinear_distance(const TexelPass& c, float x, float y) {
    const float to_cell = 1.0f / static_cast<float>(1 << c.distance_shift);
    const float offset = 0.5f * (1.0f - to_cell);
    const float dx = std::clamp(x * to_cell - offset, 0.0f, c.distance_max_x);
    const float dy = std::clamp(y * to_cell - offset, 0.0f, c.distance_max_y);
    const int x0 = std::min(static_cast<int>(dx), static_cast<int>(c.distance_max_x) - 1);
    const int y0 = std::min(static_cast<int>(dy), static_cast<int>(c.distance_max_y) - 1);
    const float wx = dx - static_cast<float>(x0), wy = dy - static_cast<float>(y0);
    const float* d0 = c.distance + static_cast<std::size_t>(y0) * c.distance_stride + x0;
    const float* d1 = d0 + c.distance_stride;
    return (1 - wy) * ((1 - wx) * d0[0] + wx * d0[1]) + wy * ((1 - wx) * d1[0] + wx * d1[1]);
}

void sample_rows(const TexelPass c, int row_begin, int row_end) {
    for (int ty = row_begin; ty < row_end; ++ty) {
        const std::size_t row = static_cast<std::size_t>(ty) * c.size;
        std::int32_t current = -1;
        float px = 0, py = 0, pz = 0, facing = 0;
        float d[4] = {0, 0, 0, 0};  // per-texel steps of px, py, pz, facing along the run
        for (int tx = 0; tx < c.size; ++tx) {
            const std::size_t i = row + tx;
            const std::int32_t f = c.triangle[i];
            if (f < 0) {
                current = -1;
                continue;
            }
            if (f != current) {
                // First texel of a run of one triangle. Position, depth and facing are affine
                // in the texel coordinates inside a triangle: from its plane equations where
                // the mesh's uvs are the raster's, else from the raster's barycentrics; then
                // stepped along the run instead of being gathered per texel.
                if (c.planes != nullptr) {
                    const float* e = c.planes + 12 * static_cast<std::size_t>(f);
                    const float x = static_cast<float>(tx), y = static_cast<float>(ty);
                    px = e[0] * x + e[1] * y + e[2];
                    py = e[3] * x + e[4] * y + e[5];
                    pz = e[6] * x + e[7] * y + e[8];
                    facing = e[9] * x + e[10] * y + e[11];
                    d[0] = e[0];
                    d[1] = e[3];
                    d[2] = e[6];
                    d[3] = e[9];
                } else {
                    const float* w = c.bary + 3 * i;
                    const int i0 = c.tris[3 * f], i1 = c.tris[3 * f + 1], i2 = c.tris[3 * f + 2];
                    px = w[0] * c.px[i0] + w[1] * c.px[i1] + w[2] * c.px[i2];
                    py = w[0] * c.py[i0] + w[1] * c.py[i1] + w[2] * c.py[i2];
                    pz = w[0] * c.pz[i0] + w[1] * c.pz[i1] + w[2] * c.pz[i2];
                    facing = w[0] * c.cosines[i0] + w[1] * c.cosines[i1] + w[2] * c.cosines[i2];
                    if (tx + 1 < c.size && c.triangle[i + 1] == f) {
                        const float e0 = w[3] - w[0], e1 = w[4] - w[1], e2 = w[5] - w[2];
                        d[0] = e0 * c.px[i0] + e1 * c.px[i1] + e2 * c.px[i2];
                        d[1] = e0 * c.py[i0] + e1 * c.py[i1] + e2 * c.py[i2];
                        d[2] = e0 * c.pz[i0] + e1 * c.pz[i1] + e2 * c.pz[i2];
                        d[3] = e0 * c.cosines[i0] + e1 * c.cosines[i1] + e2 * c.cosines[i2];
                    }
                }
                current = f;
            } else {
                px += d[0];
                py += d[1];
                pz += d[2];
                facing += d[3];
            }
            // Nearest box pixel, clamped so that the lookups below are always valid; the
            // tests are folded into one branch (visibility changes rarely along a run).
            const float rx = px - c.bx0 + 0.5f, ry = py - c.by0 + 0.5f;
            const bool inside = rx >= 1 && ry >= 1 && rx < c.bw - 1 && ry < c.bh - 1;
            // (Converted through int: float to 64-bit unsigned is a branchy sequence on x86.)
            const std::size_t ix = static_cast<std::size_t>(
                static_cast<int>(std::clamp(rx, 1.0f, static_cast<float>(c.bw - 2))));
            const std::size_t iy = static_cast<std::size_t>(
                static_cast<int>(std::clamp(ry, 1.0f, static_cast<float>(c.bh - 2))));
            // The depth is read at the nearest pixel centre, up to 0.71 pixels away: on a steep
            // surface it differs from the texel's own by up to 0.71 x the depth slope (tan of
            // the view angle), so there the tolerance grows by the slope (capped at 8 per
            // pixel; the cosine clamped to 1, as interpolated ones can pass it), or steep texels
            // would fail the test in patches.
            const float front_depth = c.depth[iy * c.box_stride + ix] - c.tolerance;
            bool front = pz >= front_depth;
            if (!front && facing > 0) {
                const float cosine = std::clamp(facing, 0.125f, 1.0f);
                front = pz >= front_depth - std::sqrt(1.0f - cosine * cosine) / cosine;
            }
            // The distance to the silhouette at the nearest cell, and where the fade is under
            // way, bilinearly: one pixel of a small photo spans many texels of a grazing surface,
            // and a stepped distance would cut the fade into teeth along its triangles.
            const std::size_t cx = ix >> c.distance_shift, cy = iy >> c.distance_shift;
            float distance = c.distance[cy * c.distance_stride + cx];
            if (distance < c.bilinear_below)
                distance = bilinear_distance(c, rx - 0.5f, ry - 0.5f);
            // The fade starts 1.5 pixels in: a bilinear photo sample closer to an uncovered
            // pixel may reach into the background.
            const float fade = std::clamp((distance - c.fade_start) * c.inv_fade, 0.0f, 1.0f);
            float confidence = facing * smoothstep01(fade);
            if (!(inside & front & (facing > 0) & (confidence > 0)))
                continue;  // outside the photo, hidden behind other surface, or turned away
            // Bilinear sample of the photo (its RGBX copy over the box), 8-bit weights.
            const float sx = std::clamp(px, 0.0f, c.max_x) - c.bx0;
            const float sy = std::clamp(py, 0.0f, c.max_y) - c.by0;
            const int x0 = static_cast<int>(sx), y0 = static_cast<int>(sy);  // both >= 0
            const std::uint32_t fx =
                static_cast<std::uint32_t>(std::min(static_cast<int>((sx - x0) * 256.0f), 256));
            const std::uint32_t fy =
                static_cast<std::uint32_t>(std::min(static_cast<int>((sy - y0) * 256.0f), 256));
            const std::uint32_t rgb =
                bilinear_rgbx(c.box_rgbx + static_cast<std::size_t>(y0) * c.box_stride + x0,
                              c.box_stride, fx, fy);
            if (distance < c.backdrop_below) {
                const std::int32_t k = c.backdrop_index[cy * c.distance_stride + cx];
                if (k >= 0) {
                    const BackdropCell& b = c.backdrop[k];
                    const float along =
                        (static_cast<float>(rgb & 0xff) - b.skin[0]) * b.toward[0] +
                        (static_cast<float>((rgb >> 8) & 0xff) - b.skin[1]) * b.toward[1] +
                        (static_cast<float>((rgb >> 16) & 0xff) - b.skin[2]) * b.toward[2];
                    const float t = std::clamp((along - b.start) * b.inv_width, 0.0f, 1.0f);
                    confidence *= 1.0f - b.strength * smoothstep01(t);
                    if (!(confidence > 0))
                        continue;
                }
            }
            std::uint8_t* out = c.color + 3 * i;
            out[0] = static_cast<std::uint8_t>(rgb);
            out[1] = static_cast<std::uint8_t>(rgb >> 8);
            out[2] = static_cast<std::uint8_t>(rgb >> 16);
            c.confidence[i] = confidence;
        }
    }
}

/// The checks of extract_texture's arguments that come before the projection.
void check_inputs(const Image& photo, const Mesh& fitted, const UvRaster& raster,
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
}

/// The bounding box of the projected mesh, in photo pixels.
struct FaceBox {
    float x_min = 0, y_min = 0, x_max = 0, y_max = 0;
    float width = 0, height = 0;
};

/// The bounding box of the projected vertices `p`. Throws Error(input) when a projection is not
/// finite, the box is smaller than 8 pixels, or less than half of it lies inside `photo`.
FaceBox face_box(const Projected& p, const Image& photo) {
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
    // A tight crop may cut off the forehead or the chin of the mesh (those texels are then
    // unseen); a photo that shows less than half of the fitted face box is not this fit's photo.
    const float inside_w = std::min<float>(x_max, photo.width - 1.0f) - std::max(x_min, 0.0f);
    const float inside_h = std::min<float>(y_max, photo.height - 1.0f) - std::max(y_min, 0.0f);
    if (inside_w <= 0 || inside_h <= 0 || inside_w * inside_h < 0.5f * box_w * box_h) {
        if (box_w > photo.width || box_h > photo.height)
            fail(ErrorKind::input,
                 "texture extraction: the photo ({} x {}) is smaller than the fitted face box "
                 "({:.0f} x {:.0f} pixels) and shows less than half of it",
                 photo.width, photo.height, box_w, box_h);
        fail(ErrorKind::input,
             "texture extraction: the fitted face box ({:.0f}, {:.0f}) - ({:.0f}, {:.0f}) lies "
             "mostly outside the {} x {} photo (a fit of another photo?)",
             x_min, y_min, x_max, y_max, photo.width, photo.height);
    }
    return {x_min, y_min, x_max, y_max, box_w, box_h};
}

/// The face box inside the photo, with a 1-pixel empty frame so that the distance to the
/// silhouette is measured to the photo border too: the mesh's depth buffer over it and the photo
/// over it as RGBX.
struct DepthBox {
    int x0 = 0, y0 = 0;               // its top-left pixel in the photo (may be -1)
    int width = 0, height = 0;        // in pixels
    cv::Mat depth;                    // height x width CV_32F, continuous; -inf where no surface
    std::vector<std::uint32_t> rgbx;  // height x width, edge pixels repeated outside the photo
};

/// Rasterises the projected mesh `p` (triangles of `fitted`) over the face box and `margin`
/// (>= 1) pixels around it, clamped to one pixel outside the photo: the front-most depth per
/// pixel; and copies the photo over the box as RGBX (texels sample it bilinearly with
/// aligned 32-bit loads and no clamping). In bands of rows in parallel: each band scans every
/// triangle clipped to its rows.
DepthBox rasterise_depth(const Image& photo, const Mesh& fitted, const Projected& p,
                         const FaceBox& face, int margin) {
    DepthBox box;
    box.x0 = std::max(-1, static_cast<int>(std::floor(face.x_min)) - margin);
    box.y0 = std::max(-1, static_cast<int>(std::floor(face.y_min)) - margin);
    const int bx1 = std::min(photo.width, static_cast<int>(std::ceil(face.x_max)) + margin);
    const int by1 = std::min(photo.height, static_cast<int>(std::ceil(face.y_max)) + margin);
    const int bx0 = box.x0, by0 = box.y0;
    const int bw = bx1 - bx0 + 1, bh = by1 - by0 + 1;
    box.width = bw;
    box.height = bh;
    box.depth = cv::Mat(bh, bw, CV_32F, cv::Scalar(-std::numeric_limits<float>::infinity()));
    float* const depth_rows = box.depth.ptr<float>();  // continuous, bw floats per row
    box.rgbx.resize(static_cast<std::size_t>(bw) * bh);
    std::uint32_t* const box_rgbx = box.rgbx.data();
    const int bands = std::clamp(bh / 64, 1, 4 * std::max(1, cv::getNumThreads()));
    cv::parallel_for_(cv::Range(0, bands), [&](const cv::Range& range) {
        const int row_begin = range.start * bh / bands, row_end = range.end * bh / bands;
        const int y_lo = std::max(1, row_begin), y_hi = std::min(bh - 2, row_end - 1);
        for (Eigen::Index f = 0; f < fitted.triangles.rows(); ++f) {
            const int i0 = fitted.triangles(f, 0), i1 = fitted.triangles(f, 1),
                      i2 = fitted.triangles(f, 2);
            detail::max_depth_triangle({p.x[i0] - bx0, p.y[i0] - by0},
                                       {p.x[i1] - bx0, p.y[i1] - by0},
                                       {p.x[i2] - bx0, p.y[i2] - by0}, p.z[i0], p.z[i1], p.z[i2], 1,
                                       y_lo, bw - 2, y_hi, depth_rows, bw);
        }
        for (int y = row_begin; y < row_end; ++y) {
            const std::uint8_t* src = photo.at(0, std::clamp(by0 + y, 0, photo.height - 1));
            std::uint32_t* dst = box_rgbx + static_cast<std::size_t>(y) * bw;
            for (int x = 0; x < bw; ++x) {
                const std::uint8_t* q = src + 3 * std::clamp(bx0 + x, 0, photo.width - 1);
                dst[x] =
                    std::uint32_t(q[0]) | (std::uint32_t(q[1]) << 8) | (std::uint32_t(q[2]) << 16);
            }
        }
    });
    return box;
}

/// The distance of every covered cell of the depth box to the nearest cell outside the face (or
/// the photo's border, through the empty frame).
struct SilhouetteDistance {
    cv::Mat cells;  // rows x columns CV_32F, in cells
    int shift = 0;  // a cell is 2^shift x 2^shift pixels
    int columns = 0, rows = 0;
};

/// Cells are pixels for a small face, 2 x 2 pixels (covered when all four are) once the fade of
/// `options` spans 16 pixels or more of the face box `face`, a quarter of the work for a pixel of
/// error.
SilhouetteDistance silhouette_distance(const DepthBox& box, const FaceBox& face,
                                       const ExtractOptions& options) {
    SilhouetteDistance out;
    const int shift = options.silhouette_fade * face.width >= 16 ? 1 : 0;
    const int step = 1 << shift;
    const int bw = box.width, bh = box.height;
    const int cw = (bw + step - 1) / step, ch = (bh + step - 1) / step;
    cv::Mat covered(ch, cw, CV_8U, cv::Scalar(0));
    for (int y = 0; y + step <= bh; y += step) {
        std::uint8_t* row = covered.ptr<std::uint8_t>(y >> shift);
        for (int x = 0; x + step <= bw; x += step) {
            bool all = true;
            for (int k = 0; k < step * step; ++k)
                all = all && box.depth.at<float>(y + k / step, x + k % step) >
                                 -std::numeric_limits<float>::infinity();
            row[x >> shift] = all ? 255 : 0;
        }
    }
    // Holes inside the face (an open mouth, whose teeth the lips' texels may rightly show) are
    // no silhouette: only what is connected to the empty frame counts as outside.
    cv::floodFill(covered, cv::Point(0, 0), cv::Scalar(128));
    for (int y = 0; y < ch; ++y) {
        std::uint8_t* row = covered.ptr<std::uint8_t>(y);
        for (int x = 0; x < cw; ++x)
            row[x] = row[x] == 128 ? 0 : 255;
    }
    cv::distanceTransform(covered, out.cells, cv::DIST_L2, cv::DIST_MASK_3);
    out.shift = shift;
    out.columns = cw;
    out.rows = ch;
    return out;
}

/// The mean colour of cell (cx, cy) of a grid of 2^shift-pixel cells over the box's photo copy.
cv::Vec3f cell_colour(const DepthBox& box, int shift, int cx, int cy) {
    const int step = 1 << shift;
    cv::Vec3f sum(0, 0, 0);
    int n = 0;
    for (int y = cy * step; y < std::min(box.height, (cy + 1) * step); ++y)
        for (int x = cx * step; x < std::min(box.width, (cx + 1) * step); ++x, ++n) {
            const std::uint32_t q = box.rgbx[static_cast<std::size_t>(y) * box.width + x];
            sum += cv::Vec3f(static_cast<float>(q & 0xff), static_cast<float>((q >> 8) & 0xff),
                             static_cast<float>((q >> 16) & 0xff));
        }
    return sum / static_cast<float>(std::max(n, 1));
}

/// Sums over a cell grid kept in blocks of `block` x `block` cells: colour sums in the first
/// three channels, the count in the fourth; after spread() each block holds the sums over the
/// (2 radius + 1)-block square around it.
struct BlockSums {
    cv::Mat sums;  // CV_32FC4
    int block = 1;

    BlockSums(int rows, int columns, int block_cells)
        : sums((rows + block_cells - 1) / block_cells, (columns + block_cells - 1) / block_cells,
               CV_32FC4, cv::Scalar::all(0)),
          block(block_cells) {}
    void add(int x, int y, const cv::Vec3f& c) {
        sums.at<cv::Vec4f>(y / block, x / block) += cv::Vec4f(c[0], c[1], c[2], 1.0f);
    }
    void spread(int radius) {
        cv::boxFilter(sums, sums, -1, cv::Size(2 * radius + 1, 2 * radius + 1), cv::Point(-1, -1),
                      false, cv::BORDER_CONSTANT);
    }
    /// The sums at cell (x, y), bilinearly between the blocks' centres.
    cv::Vec4f at(int x, int y) const {
        const float bx = std::clamp((x + 0.5f) / block - 0.5f, 0.0f, sums.cols - 1.0f);
        const float by = std::clamp((y + 0.5f) / block - 0.5f, 0.0f, sums.rows - 1.0f);
        const int x0 = static_cast<int>(bx), y0 = static_cast<int>(by);
        const int x1 = std::min(x0 + 1, sums.cols - 1), y1 = std::min(y0 + 1, sums.rows - 1);
        const float fx = bx - x0, fy = by - y0;
        return (1 - fy) *
                   ((1 - fx) * sums.at<cv::Vec4f>(y0, x0) + fx * sums.at<cv::Vec4f>(y0, x1)) +
               fy * ((1 - fx) * sums.at<cv::Vec4f>(y1, x0) + fx * sums.at<cv::Vec4f>(y1, x1));
    }
};

/// The space in which the backdrop test compares colours: luminance at a quarter of its weight
/// (the face's shading changes it at the outline as much as a backdrop does), and two opponent
/// chroma axes, red-green and yellow-blue, in full (a backdrop bleeding into the face's edge
/// pixels, through the photo's chroma subsampling and resampling, shows in its chroma first).
Eigen::Matrix3f backdrop_features() {
    return (Eigen::Matrix3f() << 0.25f / 3, 0.25f / 3, 0.25f / 3,  // luminance
            1.0f, -1.0f, 0.0f,                                     // red - green
            0.5f, 0.5f, -1.0f)                                     // yellow - blue
        .finished();
}

/// How far outside the outline the backdrop test looks, in pixels, for a fade of `fade_px`.
float backdrop_reach(float fade_px) {
    return 2.0f + std::max(3.0f, fade_px);
}

/// The width of the band inside the outline that the backdrop test covers, in pixels: the fade,
/// its 1.5-pixel margin and 2 pixels more.
float backdrop_band(float fade_px) {
    return 1.5f + fade_px + 2.0f;
}

/// The depth box's margin around the face box for the backdrop test: its reach and a pixel.
int backdrop_margin(float fade_px) {
    return static_cast<int>(std::ceil(backdrop_reach(fade_px))) + 1;
}

/// The backdrop test of the cells within the fade of the outline (and 2 pixels beyond): the
/// skin is the mean colour of the covered cells just inside that band, the backdrop that of the
/// uncovered cells 2 to 2 + max(3, fade) pixels outside the outline (the first 2 pixels mix both
/// in a photo's resampling and compression), both within 1.5 fades + 6 pixels of the cell. A
/// cell gets no test where either is missing, where they are less than 40 apart in
/// backdrop_features() (full strength from 64: a backdrop that clearly is not skin), or where
/// the backdrop is darker than the skin (full strength from 10 levels brighter); the test tapers
/// off over the band's last 2 pixels.
BackdropTest backdrop_test(const DepthBox& box, const SilhouetteDistance& s, float fade_px) {
    const float step = static_cast<float>(1 << s.shift);
    const float band = backdrop_band(fade_px) / step, taper = 2.0f / step;
    const float depth_cells = std::max(3.0f, fade_px) / step;
    const float ring_near = 2.0f / step, ring_far = backdrop_reach(fade_px) / step;
    // The local means are smooth: summed in blocks of about a quarter of their reach.
    const float reach = (1.5f * fade_px + 6.0f) / step;
    const int block = std::max(1, static_cast<int>(reach / 4));
    const int radius = std::max(1, static_cast<int>(std::ceil(reach / block)));
    cv::Mat outside;
    cv::distanceTransform(s.cells == 0, outside, cv::DIST_L2, cv::DIST_MASK_3);
    BlockSums backdrop(s.rows, s.columns, block), skin(s.rows, s.columns, block);
    for (int y = 0; y < s.rows; ++y) {
        const float* d = s.cells.ptr<float>(y);
        const float* o = outside.ptr<float>(y);
        for (int x = 0; x < s.columns; ++x) {
            if (d[x] == 0 && o[x] >= ring_near && o[x] <= ring_far)
                backdrop.add(x, y, cell_colour(box, s.shift, x, y));
            else if (d[x] >= band && d[x] <= band + depth_cells)
                skin.add(x, y, cell_colour(box, s.shift, x, y));
        }
    }
    backdrop.spread(radius);
    skin.spread(radius);
    const Eigen::Matrix3f features = backdrop_features();
    BackdropTest test;
    test.index.assign(static_cast<std::size_t>(s.rows) * s.columns, -1);
    for (int y = 0; y < s.rows; ++y)
        for (int x = 0; x < s.columns; ++x) {
            const float d = s.cells.at<float>(y, x);
            if (!(d > 0 && d < band))
                continue;
            const cv::Vec4f b = backdrop.at(x, y), k = skin.at(x, y);
            if (b[3] < 2 || k[3] < 2)
                continue;
            BackdropCell cell;
            Eigen::Vector3f skin_rgb, backdrop_rgb;
            for (int c = 0; c < 3; ++c) {
                skin_rgb[c] = k[c] / k[3];
                backdrop_rgb[c] = b[c] / b[3];
            }
            const Eigen::Vector3f toward = features * (backdrop_rgb - skin_rgb);
            const float distance = toward.norm();
            const float contrast = std::clamp((distance - 40.0f) / 24.0f, 0.0f, 1.0f);
            // Only a backdrop no darker than the skin: a darker one (hair, the shadow under the
            // jaw, a dark room) is what the face's own shading at the outline looks like too, and
            // mixed into the edge it only darkens it a little, as that shading would.
            const float lift =
                std::clamp(((backdrop_rgb - skin_rgb).mean() + 10.0f) / 20.0f, 0.0f, 1.0f);
            const float end = std::clamp((band - d) / taper, 0.0f, 1.0f);
            cell.strength = smoothstep01(contrast) * smoothstep01(lift) * smoothstep01(end);
            if (cell.strength <= 0)
                continue;
            // along = (features (c - skin)) . unit = (c - skin) . (features^T unit)
            const Eigen::Vector3f along = features.transpose() * (toward / distance);
            for (int c = 0; c < 3; ++c) {
                cell.skin[c] = skin_rgb[c];
                cell.toward[c] = along[c];
            }
            // 8 % of the way to the backdrop (at least 6 levels, above the skin's own variation)
            // loses nothing, 23 % (at least 8 levels more) all: a pixel that mixes in even a
            // little backdrop, as the photo's edge pixels do, is not skin.
            cell.start = std::max(0.08f * distance, 6.0f);
            cell.inv_width = 1.0f / std::max(0.15f * distance, 8.0f);
            test.index[static_cast<std::size_t>(y) * s.columns + x] =
                static_cast<std::int32_t>(test.cells.size());
            test.cells.push_back(cell);
        }
    return test;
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

ExtractedTexture extract_texture(const Image& photo, const Mesh& fitted, const PhotoCamera& camera,
                                 const UvRaster& raster, const ExtractOptions& options) {
    check_inputs(photo, fitted, raster, options);
    const Projected p = project(fitted, camera);
    const FaceBox face = face_box(p, photo);
    const float fade_px = options.silhouette_fade * face.width;
    const DepthBox box =
        rasterise_depth(photo, fitted, p, face,
                        fade_px > 0 && options.backdrop_test ? backdrop_margin(fade_px) : 1);
    const SilhouetteDistance silhouette = silhouette_distance(box, face, options);
    const BackdropTest backdrop = options.silhouette_fade > 0 && options.backdrop_test
                                      ? backdrop_test(box, silhouette, fade_px)
                                      : BackdropTest{};
    const std::vector<float> cosines = facing_cosines(fitted, camera);
    const std::vector<float> planes = texel_planes(fitted, raster, p, cosines);

    const int size = raster.size;
    ExtractedTexture result;
    result.color = Image(size, size, 3, 0);
    result.confidence.assign(static_cast<std::size_t>(size) * size, 0.0f);

    const int step = 1 << silhouette.shift;
    TexelPass pass;
    pass.size = size;
    pass.triangle = raster.triangle.data();
    pass.bary = raster.bary.data();
    pass.planes = planes.empty() ? nullptr : planes.data();
    pass.tris = fitted.triangles.data();
    pass.px = p.x.data();
    pass.py = p.y.data();
    pass.pz = p.z.data();
    pass.cosines = cosines.data();
    pass.depth = box.depth.ptr<float>();
    pass.distance = silhouette.cells.ptr<float>();
    pass.distance_stride = static_cast<std::size_t>(silhouette.columns);
    pass.distance_shift = silhouette.shift;
    pass.distance_max_x = static_cast<float>(silhouette.columns - 1);
    pass.distance_max_y = static_cast<float>(silhouette.rows - 1);
    pass.box_stride = static_cast<std::size_t>(box.width);
    pass.bx0 = box.x0;
    pass.by0 = box.y0;
    pass.bw = box.width;
    pass.bh = box.height;
    pass.tolerance = options.depth_tolerance * std::hypot(face.width, face.height);
    pass.inv_fade =  // per cell of distance
        options.silhouette_fade > 0
            ? static_cast<float>(step) / (options.silhouette_fade * face.width)
            : 1e30f;
    pass.fade_start = options.silhouette_fade > 0 ? 1.5f / static_cast<float>(step) : 0.0f;
    pass.bilinear_below = pass.fade_start + 1.0f / pass.inv_fade + 1.0f;
    pass.backdrop_index = backdrop.index.data();
    pass.backdrop = backdrop.cells.data();
    // The nearest cell's distance may be a cell more than the bilinear one (and 0 without a test).
    pass.backdrop_below = backdrop.cells.empty() ? 0.0f : backdrop_band(fade_px) / step + 1.0f;
    pass.box_rgbx = box.rgbx.data();
    pass.max_x = photo.width - 1.0f;
    pass.max_y = photo.height - 1.0f;
    pass.color = result.color.pixels.data();
    pass.confidence = result.confidence.data();
    cv::parallel_for_(cv::Range(0, size),
                      [&](const cv::Range& rows) { sample_rows(pass, rows.start, rows.end); });
    return result;
}

std::vector<Eigen::Vector2f> landmarks_in_uv(const FaceLandmarks& landmarks, const Mesh& fitted,
                                             const PhotoCamera& camera) {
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
