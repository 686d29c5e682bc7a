#include "facetween/morph/warp.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>

#include <Eigen/LU>
#include <opencv2/core.hpp>

#include "facetween/core/error.hpp"

namespace facetween::morph {
namespace {

constexpr int band_rows = 32;

/// Linear blend of two RGBX texels with weight w in [0, 256] (two channels per multiply).
inline std::uint32_t lerp_rgbx(std::uint32_t p, std::uint32_t q, std::uint32_t w) {
    const std::uint32_t iw = 256 - w;
    const std::uint32_t rb =
        (((p & 0x00FF00FFu) * iw + (q & 0x00FF00FFu) * w + 0x00800080u) >> 8) & 0x00FF00FFu;
    const std::uint32_t gx =
        ((((p >> 8) & 0x00FF00FFu) * iw + ((q >> 8) & 0x00FF00FFu) * w + 0x00800080u) >> 8) &
        0x00FF00FFu;
    return rb | (gx << 8);
}

/// Bilinear sample at 16.16 fixed-point (x, y) in the framed buffer (see padded_rgbx), x and y
/// in [0, (width + 1) << 16) x [0, (height + 1) << 16).
inline std::uint32_t sample(const std::uint32_t* texels, int stride, int x, int y) {
    const std::uint32_t* p = texels + static_cast<std::ptrdiff_t>(y >> 16) * stride + (x >> 16);
    const std::uint32_t fx = static_cast<std::uint32_t>((x >> 8) & 0xFF);
    const std::uint32_t fy = static_cast<std::uint32_t>((y >> 8) & 0xFF);
    const std::uint32_t top = lerp_rgbx(p[0], p[1], fx);
    const std::uint32_t bottom = lerp_rgbx(p[stride], p[stride + 1], fx);
    return lerp_rgbx(top, bottom, fy);
}

/// RGBX copy with a one-texel replicated frame on every side: texel (x, y) is at
/// (y + 1) * (width + 2) + x + 1, so bilinear samples anywhere in [-1, width] x [-1, height] are
/// valid without clamping.
inline bool in_range(int v, int max) {
    return v >= 0 && v <= max;
}

inline void store(std::uint8_t* dst, std::uint32_t c) {
    dst[0] = static_cast<std::uint8_t>(c);
    dst[1] = static_cast<std::uint8_t>(c >> 8);
    dst[2] = static_cast<std::uint8_t>(c >> 16);
}

std::vector<std::uint32_t> padded_rgbx(const Image& image) {
    const int stride = image.width + 2;
    std::vector<std::uint32_t> texels(static_cast<std::size_t>(stride) * (image.height + 2));
    for (int y = -1; y <= image.height; ++y) {
        const std::uint8_t* row = image.at(0, std::clamp(y, 0, image.height - 1));
        std::uint32_t* dst = texels.data() + static_cast<std::size_t>(y + 1) * stride;
        for (int x = 0; x < image.width; ++x)
            dst[x + 1] = std::uint32_t(row[3 * x]) | (std::uint32_t(row[3 * x + 1]) << 8) |
                         (std::uint32_t(row[3 * x + 2]) << 16);
        dst[0] = dst[1];
        dst[image.width + 1] = dst[image.width];
    }
    return texels;
}

/// x where the edge from `top` to `bottom` (top.y < bottom.y) crosses the line at height y.
/// Both triangles sharing an edge see its end points in the same order, so they compute the same
/// x: the scan conversion below is watertight.
inline float edge_x(const Eigen::Vector2f& top, const Eigen::Vector2f& bottom, float y) {
    return top.x() + (y - top.y()) * (bottom.x() - top.x()) / (bottom.y() - top.y());
}

inline bool before(const Eigen::Vector2f& p, const Eigen::Vector2f& q) {
    return p.y() < q.y() || (p.y() == q.y() && p.x() < q.x());
}

/// The affine map M (2 x 3) with M [q_k; 1] = p_k for the three corners; false if degenerate.
/// Solved on edge vectors relative to the first corner, so that identical triangles give the
/// identity to float precision (the morph then returns its input at t = 0 and t = 1).
bool affine_from(const Eigen::Vector2f q[3], const Eigen::Vector2f p[3],
                 Eigen::Matrix<float, 2, 3>& m) {
    Eigen::Matrix2f from, to;
    from << q[1] - q[0], q[2] - q[0];
    to << p[1] - p[0], p[2] - p[0];
    const float det = from.determinant();
    const float scale = from.cwiseAbs().maxCoeff();
    if (!(std::abs(det) > 1e-6f * scale * scale))
        return false;
    const Eigen::Matrix2f linear = to * from.inverse();
    m.leftCols<2>() = linear;
    m.col(2) = p[0] - linear * q[0];
    return true;
}

}  // namespace

PiecewiseAffineMorph::PiecewiseAffineMorph(const Image& a, const Image& b,
                                           std::vector<Eigen::Vector2f> points_a,
                                           std::vector<Eigen::Vector2f> points_b,
                                           MatrixX3i triangles)
    : points_a_(std::move(points_a)),
      points_b_(std::move(points_b)),
      triangles_(std::move(triangles)) {
    if (a.empty() || b.empty())
        fail(ErrorKind::usage, "morph: an input image is empty");
    if (a.channels != 3 || b.channels != 3)
        fail(ErrorKind::usage, "morph: images must be RGB (3 channels), got {} and {}", a.channels,
             b.channels);
    if (a.width != b.width || a.height != b.height)
        fail(ErrorKind::usage, "morph: images differ in size ({} x {} and {} x {})", a.width,
             a.height, b.width, b.height);
    if (a.pixels.size() != a.row_stride() * a.height ||
        b.pixels.size() != b.row_stride() * b.height)
        fail(ErrorKind::usage, "morph: image pixel buffer does not match its size");
    if (points_a_.size() != points_b_.size())
        fail(ErrorKind::usage, "morph: {} points in a but {} in b", points_a_.size(),
             points_b_.size());
    for (std::size_t i = 0; i < points_a_.size(); ++i)
        if (!points_a_[i].allFinite() || !points_b_[i].allFinite())
            fail(ErrorKind::usage, "morph: point {} is not finite", i);
    const int n = static_cast<int>(points_a_.size());
    for (Eigen::Index f = 0; f < triangles_.rows(); ++f)
        for (int k = 0; k < 3; ++k)
            if (triangles_(f, k) < 0 || triangles_(f, k) >= n)
                fail(ErrorKind::usage, "morph: triangle {} refers to point {} of {}", f,
                     triangles_(f, k), n);
    width_ = a.width;
    height_ = a.height;
    stride_ = width_ + 2;
    a_ = padded_rgbx(a);
    b_ = padded_rgbx(b);
}

void PiecewiseAffineMorph::frame(float t, Image& out) const {
    if (out.width != width_ || out.height != height_ || out.channels != 3 ||
        out.pixels.size() != static_cast<std::size_t>(width_) * height_ * 3)
        fail(ErrorKind::usage, "morph: output buffer is {} x {} x {}, expected {} x {} x 3",
             out.width, out.height, out.channels, width_, height_);
    t = std::isfinite(t) ? std::clamp(t, 0.0f, 1.0f) : 0.0f;
    const int bands = (height_ + band_rows - 1) / band_rows;
    cv::parallel_for_(cv::Range(0, bands), [&](const cv::Range& range) {
        for (int band = range.start; band < range.end; ++band)
            render_band(t, band * band_rows, std::min(height_, (band + 1) * band_rows), out);
    });
}

void PiecewiseAffineMorph::render_band(float t, int y_begin, int y_end, Image& out) const {
    const std::uint32_t blend = static_cast<std::uint32_t>(std::lround(t * 256.0f));
    // Pixels no triangle covers at this t (where landmarks cross and a triangle folds over) get
    // the plain cross-fade of the two images instead of black.
    for (int y = y_begin; y < y_end; ++y) {
        const std::uint32_t* row_a = a_.data() + static_cast<std::size_t>(y + 1) * stride_ + 1;
        const std::uint32_t* row_b = b_.data() + static_cast<std::size_t>(y + 1) * stride_ + 1;
        std::uint8_t* dst = out.at(0, y);
        for (int x = 0; x < width_; ++x, dst += 3)
            store(dst, lerp_rgbx(row_a[x], row_b[x], blend));
    }
    // Sample coordinates are shifted by the one-texel frame; any value in [0, max] is
    // safe.
    const int max_x = ((width_ + 1) << 16) - 1, max_y = ((height_ + 1) << 16) - 1;
    constexpr float fixed = 65536.0f;

    for (Eigen::Index f = 0; f < triangles_.rows(); ++f) {
        Eigen::Vector2f q[3], pa[3], pb[3];
        for (int k = 0; k < 3; ++k) {
            const int i = triangles_(f, k);
            pa[k] = points_a_[i];
            pb[k] = points_b_[i];
            q[k] = (1.0f - t) * pa[k] + t * pb[k];
        }
        const float y_min = std::min({q[0].y(), q[1].y(), q[2].y()});
        const float y_max = std::max({q[0].y(), q[1].y(), q[2].y()});
        // Rows whose pixel centre y satisfies y_min <= y < y_max.
        const int row_first = std::max(y_begin, static_cast<int>(std::ceil(y_min)));
        const int row_last = std::min(y_end, static_cast<int>(std::ceil(y_max)));
        if (row_first >= row_last)
            continue;
        Eigen::Matrix<float, 2, 3> to_a, to_b;
        if (!affine_from(q, pa, to_a) || !affine_from(q, pb, to_b))
            continue;

        // Sort corners top to bottom (ties by x) so shared edges are evaluated
        // identically.
        int order[3] = {0, 1, 2};
        std::sort(order, order + 3, [&](int i, int j) { return before(q[i], q[j]); });
        const Eigen::Vector2f& v0 = q[order[0]];
        const Eigen::Vector2f& v1 = q[order[1]];
        const Eigen::Vector2f& v2 = q[order[2]];

        const int step_ax = static_cast<int>(std::lround(to_a(0, 0) * fixed));
        const int step_ay = static_cast<int>(std::lround(to_a(1, 0) * fixed));
        const int step_bx = static_cast<int>(std::lround(to_b(0, 0) * fixed));
        const int step_by = static_cast<int>(std::lround(to_b(1, 0) * fixed));

        for (int y = row_first; y < row_last; ++y) {
            const float yf = static_cast<float>(y);
            const float x_long = edge_x(v0, v2, yf);
            const float x_short = yf < v1.y() ? edge_x(v0, v1, yf) : edge_x(v1, v2, yf);
            const int x_first = std::max(0, static_cast<int>(std::ceil(std::min(x_long, x_short))));
            const int x_last =
                std::min(width_, static_cast<int>(std::ceil(std::max(x_long, x_short))));
            if (x_first >= x_last)
                continue;
            const float xf = static_cast<float>(x_first);
            int ax = static_cast<int>(
                std::lround((to_a(0, 0) * xf + to_a(0, 1) * yf + to_a(0, 2) + 1.0f) * fixed));
            int ay = static_cast<int>(
                std::lround((to_a(1, 0) * xf + to_a(1, 1) * yf + to_a(1, 2) + 1.0f) * fixed));
            int bx = static_cast<int>(
                std::lround((to_b(0, 0) * xf + to_b(0, 1) * yf + to_b(0, 2) + 1.0f) * fixed));
            int by = static_cast<int>(
                std::lround((to_b(1, 0) * xf + to_b(1, 1) * yf + to_b(1, 2) + 1.0f) * fixed));
            std::uint8_t* dst = out.at(x_first, y);
            const int n = x_last - x_first - 1;
            const bool inside = in_range(ax, max_x) && in_range(ay, max_y) && in_range(bx, max_x) &&
                                in_range(by, max_y) && in_range(ax + n * step_ax, max_x) &&
                                in_range(ay + n * step_ay, max_y) &&
                                in_range(bx + n * step_bx, max_x) &&
                                in_range(by + n * step_by, max_y);
            if (inside) {  // coordinates are linear along the span: both ends inside =
                           // all inside
                for (int x = x_first; x < x_last; ++x) {
                    store(dst, lerp_rgbx(sample(a_.data(), stride_, ax, ay),
                                         sample(b_.data(), stride_, bx, by), blend));
                    dst += 3;
                    ax += step_ax;
                    ay += step_ay;
                    bx += step_bx;
                    by += step_by;
                }
            } else {
                for (int x = x_first; x < x_last; ++x) {
                    const std::uint32_t ca = sample(a_.data(), stride_, std::clamp(ax, 0, max_x),
                                                    std::clamp(ay, 0, max_y));
                    const std::uint32_t cb = sample(b_.data(), stride_, std::clamp(bx, 0, max_x),
                                                    std::clamp(by, 0, max_y));
                    store(dst, lerp_rgbx(ca, cb, blend));
                    dst += 3;
                    ax += step_ax;
                    ay += step_ay;
                    bx += step_bx;
                    by += step_by;
                }
            }
        }
    }
}

}  // namespace facetween::morph
