#include "facetween/morph/texture_morph.hpp"

#include <algorithm>
#include <cmath>

#include "facetween/core/error.hpp"
#include "facetween/morph/delaunay.hpp"

namespace facetween::morph {
namespace {

void check_uvs(const std::vector<Eigen::Vector2f>& uvs, const char* which) {
    for (std::size_t i = 0; i < uvs.size(); ++i) {
        const Eigen::Vector2f& uv = uvs[i];
        if (!uv.allFinite() || uv.x() < 0 || uv.x() > 1 || uv.y() < 0 || uv.y() > 1)
            fail(ErrorKind::usage,
                 "texture morph: landmark {} of {} has uv ({}, {}), expected finite values in [0, "
                 "1]",
                 i, which, uv.x(), uv.y());
    }
}

/// uv (texel column u * width) to 0-based pixel-centre coordinates.
std::vector<Eigen::Vector2f> to_pixels(const std::vector<Eigen::Vector2f>& uvs, int width,
                                       int height) {
    std::vector<Eigen::Vector2f> pixels;
    pixels.reserve(uvs.size());
    for (const Eigen::Vector2f& uv : uvs)
        pixels.emplace_back(uv.x() * width - 0.5f, uv.y() * height - 0.5f);
    return pixels;
}

PiecewiseAffineMorph build(const Image& a, const Image& b, const std::vector<Eigen::Vector2f>& uv_a,
                           const std::vector<Eigen::Vector2f>& uv_b,
                           const TextureMorphOptions& options,
                           const std::vector<Eigen::Vector2f>& fixed_uv) {
    options.validate();
    if (a.empty() || b.empty())
        fail(ErrorKind::usage, "texture morph: a texture is empty");
    if (uv_a.size() != uv_b.size())
        fail(ErrorKind::usage, "texture morph: {} landmarks in a but {} in b", uv_a.size(),
             uv_b.size());
    if (uv_a.size() < 3)
        fail(ErrorKind::usage, "texture morph: needs at least 3 landmarks, got {}", uv_a.size());
    check_uvs(uv_a, "a");
    check_uvs(uv_b, "b");
    check_uvs(fixed_uv, "the fixed points");
    std::vector<Eigen::Vector2f> points_a = to_pixels(uv_a, a.width, a.height);
    std::vector<Eigen::Vector2f> points_b = to_pixels(uv_b, a.width, a.height);
    for (const Eigen::Vector2f& p :
         border_points(a.width, a.height, options.border_points_per_edge)) {
        points_a.push_back(p);
        points_b.push_back(p);
    }
    // Fixed points that a border point already is (a patch in a corner) are left out: Delaunay
    // needs distinct points.
    const std::size_t moving = uv_a.size();
    for (const Eigen::Vector2f& p : to_pixels(fixed_uv, a.width, a.height)) {
        const bool known = std::any_of(points_a.begin() + std::ptrdiff_t(moving), points_a.end(),
                                       [&](const auto& q) { return (q - p).norm() < 0.5f; });
        if (!known) {
            points_a.push_back(p);
            points_b.push_back(p);
        }
    }
    std::vector<Eigen::Vector2f> midway(points_a.size());
    for (std::size_t i = 0; i < midway.size(); ++i)
        midway[i] = 0.5f * (points_a[i] + points_b[i]);
    MatrixX3i triangles = delaunay_triangulation(midway);
    return PiecewiseAffineMorph(a, b, std::move(points_a), std::move(points_b),
                                std::move(triangles));
}

}  // namespace

void TextureMorphOptions::validate() const {
    if (border_points_per_edge < 0 || border_points_per_edge > 64)
        fail(ErrorKind::usage, "texture morph: border_points_per_edge is {}, expected 0..64",
             border_points_per_edge);
}

std::vector<Eigen::Vector2f> border_points(int width, int height, int per_edge) {
    const float left = -0.5f, top = -0.5f, right = width - 0.5f, bottom = height - 0.5f;
    std::vector<Eigen::Vector2f> points = {
        {left, top}, {right, top}, {right, bottom}, {left, bottom}};
    for (int k = 1; k <= per_edge; ++k) {
        const float s = static_cast<float>(k) / static_cast<float>(per_edge + 1);
        const float x = left + s * (right - left), y = top + s * (bottom - top);
        points.emplace_back(x, top);
        points.emplace_back(x, bottom);
        points.emplace_back(left, y);
        points.emplace_back(right, y);
    }
    return points;
}

TextureMorph::TextureMorph(const Image& a, const Image& b, const std::vector<Eigen::Vector2f>& uv_a,
                           const std::vector<Eigen::Vector2f>& uv_b,
                           const TextureMorphOptions& options,
                           const std::vector<Eigen::Vector2f>& fixed_uv)
    : warp_(build(a, b, uv_a, uv_b, options, fixed_uv)) {}

}  // namespace facetween::morph
