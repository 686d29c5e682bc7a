#pragma once
// Piecewise-affine (barycentric) warp and blend of two images over one triangulation, the engine
// of the texture morph and the 2D photo morph [paper: Morphed Texture Images; Fig. 7].

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "facetween/core/geometry.hpp"
#include "facetween/core/image.hpp"

namespace facetween::morph {

/// Morphs image `a` into image `b` (same size, RGB): for t in [0, 1], each triangle of the shared
/// triangulation is placed at the in-between position q(t) = (1 - t) points_a + t points_b; every
/// output pixel inside it is mapped barycentrically (one affine map per triangle) to its place in
/// `a` and in `b`, both are sampled bilinearly and blended (1 - t, t).
/// Points are in pixels, 0-based (the centre of the top-left pixel is (0, 0)); for full coverage
/// the triangulation must cover the whole image at every t (put points on the image border, see
/// TextureMorph / PhotoMorph). Pixels no triangle covers at some t (a fold-over) get the plain
/// cross-fade; that pass over the whole image is skipped when the triangles provably tile it
/// (their outline runs along the image frame through fixed points and every triangle keeps its
/// orientation at t).
/// The constructor precomputes everything that does not depend on t (padded 32-bit copies of
/// both images); frame() allocates nothing.
class PiecewiseAffineMorph {
public:
    /// Throws Error(usage) when the images are empty, differ in size, are not 3-channel, the point
    /// lists differ in length or hold a non-finite value, or a triangle index is out of range.
    PiecewiseAffineMorph(const Image& a, const Image& b, std::vector<Eigen::Vector2f> points_a,
                         std::vector<Eigen::Vector2f> points_b, MatrixX3i triangles);

    /// Writes the frame at `t` (clamped to [0, 1]) into `out`, which the caller allocates with
    /// the size of `a` and 3 channels (Error(usage) otherwise). Uses all cores (cv::parallel_for_
    /// over bands of rows); the per-pixel sampling and blending is AVX2 where the CPU has it
    /// (6-bit sample fractions; environment variable FACETWEEN_NO_AVX2=1 turns it off), else SSE2
    /// on x86-64 (8-bit fractions), else scalar. Safe to call from several threads with
    /// different `out`.
    void frame(float t, Image& out) const;

    int width() const noexcept { return width_; }
    int height() const noexcept { return height_; }
    const std::vector<Eigen::Vector2f>& points_a() const noexcept { return points_a_; }
    const std::vector<Eigen::Vector2f>& points_b() const noexcept { return points_b_; }
    const MatrixX3i& triangles() const noexcept { return triangles_; }

private:
    /// One triangle placed at t, ready to draw rows of (see render_band).
    struct TriangleSetup {
        Eigen::Vector2f v[3];  // corners at t, top to bottom
        Eigen::Matrix<float, 2, 3> to_a, to_b;
        int step_ax = 0, step_ay = 0, step_bx = 0, step_by = 0;  // 16.16 per pixel in x
        int row_first = 0, row_last = 0;
        float x_min = 0;
    };
    struct SpanContext {
        int max_x = 0, max_y = 0;
        bool simd = false, avx2 = false;
    };
    bool has_fixed_border() const;
    bool tiles_at(float t) const;
    void render_band(float t, bool tiles, int y_begin, int y_end, Image& out) const;
    SpanContext span_context() const;
    bool set_up(int f, float t, int y_begin, int y_end, TriangleSetup& setup) const;
    void draw_span(const TriangleSetup& setup, int y, std::uint32_t blend, const SpanContext& c,
                   Image& out) const;

    int width_ = 0;
    int height_ = 0;
    int stride_ = 0;                // width + 2: a replicated one-texel frame for bilinear sampling
    std::vector<std::uint32_t> a_;  // (height + 2) x stride, RGBX per texel
    std::vector<std::uint32_t> b_;
    std::vector<Eigen::Vector2f> points_a_;
    std::vector<Eigen::Vector2f> points_b_;
    MatrixX3i triangles_;
    bool fixed_border_ = false;  // see has_fixed_border(): lets frame() skip the cross-fade pass
};

}  // namespace facetween::morph
