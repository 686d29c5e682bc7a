// The z-buffer step of the depth maps (max_depth_triangle, src/texture/raster_util.hpp) against
// scan_triangle's visits, which the UV raster and the texture extraction use.

#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include <gtest/gtest.h>
#include <Eigen/Core>

#include "raster_util.hpp"

namespace {
using facetween::texture::detail::max_depth_triangle;
using facetween::texture::detail::scan_triangle;

constexpr int grid = 96;
constexpr float none = -std::numeric_limits<float>::infinity();

struct Triangle {
    Eigen::Vector2f p[3];
    float z[3];
};

/// The smallest barycentric weight of (x, y) in t, in double precision.
double min_weight(const Triangle& t, int x, int y) {
    const Eigen::Vector2d a = t.p[0].cast<double>(), b = t.p[1].cast<double>(),
                          c = t.p[2].cast<double>(), q(x, y);
    const auto cross = [](const Eigen::Vector2d& u, const Eigen::Vector2d& v) {
        return u.x() * v.y() - u.y() * v.x();
    };
    const double area = cross(b - a, c - a);
    return std::min(
        {cross(b - q, c - q) / area, cross(c - q, a - q) / area, cross(a - q, b - q) / area});
}

/// Triangles of every shape the meshes give: a few pixels, tens of pixels (rows narrowed),
/// slivers, some reaching past the bounds, some degenerate.
std::vector<Triangle> random_triangles() {
    std::mt19937 rng(7);
    std::uniform_real_distribution<float> at(-10.0f, grid + 10.0f), depth(-5.0f, 5.0f);
    std::vector<Triangle> out;
    for (const float size : {2.0f, 6.0f, 30.0f, 80.0f}) {
        std::uniform_real_distribution<float> offset(-size, size);
        for (int i = 0; i < 300; ++i) {
            Triangle t;
            t.p[0] = {at(rng), at(rng)};
            t.p[1] = t.p[0] + Eigen::Vector2f(offset(rng), offset(rng));
            if (i % 10 == 0)
                t.p[2] = t.p[0] + 0.5f * (t.p[1] - t.p[0]);  // degenerate
            else if (i % 10 == 1)
                t.p[2] = t.p[1] + Eigen::Vector2f(0.3f, -0.2f);  // a sliver
            else
                t.p[2] = t.p[0] + Eigen::Vector2f(offset(rng), offset(rng));
            for (float& z : t.z)
                z = depth(rng);
            out.push_back(t);
        }
    }
    return out;
}

TEST(Raster, MaxDepthCoversWhatScanTriangleVisitsAtItsDepth) {
    const int lo = 3, hi = grid - 4;
    long covered = 0, disagreeing = 0;
    for (const Triangle& t : random_triangles()) {
        std::vector<float> scanned(grid * grid, none), buffered(grid * grid, none);
        scan_triangle(t.p[0], t.p[1], t.p[2], lo, lo, hi, hi,
                      [&](int x, int y, float b0, float b1, float b2) {
                          float& z = scanned[std::size_t(y) * grid + x];
                          z = std::max(z, b0 * t.z[0] + b1 * t.z[1] + b2 * t.z[2]);
                      });
        max_depth_triangle(t.p[0], t.p[1], t.p[2], t.z[0], t.z[1], t.z[2], lo, lo, hi, hi,
                           buffered.data(), grid);
        for (int y = 0; y < grid; ++y)
            for (int x = 0; x < grid; ++x) {
                const float a = scanned[std::size_t(y) * grid + x],
                            b = buffered[std::size_t(y) * grid + x];
                if (x < lo || x > hi || y < lo || y > hi) {
                    ASSERT_EQ(b, none) << "written outside the bounds at " << x << ", " << y;
                    continue;
                }
                covered += a != none;
                if ((a == none) != (b == none)) {
                    // Only within rounding of an edge may the two tests disagree.
                    ++disagreeing;
                    ASSERT_LT(std::abs(min_weight(t, x, y)), 1e-3) << x << ", " << y;
                } else if (a != none) {
                    ASSERT_NEAR(a, b, 1e-4f) << x << ", " << y;
                }
            }
    }
    EXPECT_GT(covered, 100000);
    EXPECT_LE(disagreeing, covered / 1000);
}

TEST(Raster, MaxDepthKeepsTheNearestSurfaceInEitherOrder) {
    const Triangle far{{{10, 10}, {50, 12}, {20, 60}}, {-1, -1, -1}};
    const Triangle near{{{5, 5}, {60, 30}, {30, 50}}, {2, 3, 4}};
    for (const bool near_first : {false, true}) {
        std::vector<float> depth(grid * grid, none);
        for (const Triangle* t : near_first ? std::vector{&near, &far} : std::vector{&far, &near})
            max_depth_triangle(t->p[0], t->p[1], t->p[2], t->z[0], t->z[1], t->z[2], 0, 0, grid - 1,
                               grid - 1, depth.data(), grid);
        // (30, 30) is inside both: the near triangle's depth there, whatever the order.
        const float z = depth[30 * grid + 30];
        EXPECT_GT(z, 2.0f);
        EXPECT_LT(z, 4.0f);
        EXPECT_FLOAT_EQ(depth[55 * grid + 21], -1.0f) << "inside the far triangle only";
        EXPECT_EQ(depth[90 * grid + 90], none) << "inside neither";
    }
}

}  // namespace
