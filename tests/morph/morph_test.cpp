// Tests of the morph module: Delaunay, the piecewise-affine warp, the texture morph and the 2D
// photo morph.

#include <cmath>
#include <cstdlib>
#include <set>

#include <gtest/gtest.h>

#include "facetween/core/error.hpp"
#include "facetween/export/sheet.hpp"
#include "facetween/io/image_io.hpp"
#include "facetween/landmarks/detector.hpp"
#include "facetween/morph/delaunay.hpp"
#include "facetween/morph/photo_morph.hpp"
#include "facetween/morph/texture_morph.hpp"
#include "test_support.hpp"

namespace facetween::morph {
namespace {

/// A smooth colour pattern (periods of 20-40 pixels) so bilinear sampling is accurate.
Eigen::Vector3f pattern(float x, float y) {
    return {127.5f + 100.0f * std::sin(x * 0.21f) * std::cos(y * 0.17f),
            127.5f + 100.0f * std::sin((x + y) * 0.13f),
            127.5f + 100.0f * std::cos(x * 0.09f - y * 0.15f)};
}

Image pattern_image(int width, int height, Eigen::Vector2f shift) {
    Image image(width, height);
    for (int y = 0; y < height; ++y)
        for (int x = 0; x < width; ++x) {
            const Eigen::Vector3f c = pattern(x - shift.x(), y - shift.y());
            for (int k = 0; k < 3; ++k)
                image.at(x, y)[k] = static_cast<std::uint8_t>(std::lround(c[k]));
        }
    return image;
}

int max_difference(const Image& a, const Image& b) {
    int worst = 0;
    for (std::size_t i = 0; i < a.pixels.size(); ++i)
        worst = std::max(worst, std::abs(int(a.pixels[i]) - int(b.pixels[i])));
    return worst;
}

TEST(Delaunay, GridGivesTwoTrianglesPerCellAndUsesEveryPoint) {
    std::vector<Eigen::Vector2f> points;
    for (int y = 0; y < 5; ++y)
        for (int x = 0; x < 6; ++x)
            points.emplace_back(x * 10.0f + 0.01f * y, y * 10.0f + 0.02f * x);
    const MatrixX3i triangles = delaunay_triangulation(points);
    EXPECT_EQ(triangles.rows(), 2 * 5 * 4);
    std::set<int> used;
    double area = 0;
    for (Eigen::Index f = 0; f < triangles.rows(); ++f) {
        const Eigen::Vector2f e1 = points[triangles(f, 1)] - points[triangles(f, 0)];
        const Eigen::Vector2f e2 = points[triangles(f, 2)] - points[triangles(f, 0)];
        const float cross = e1.x() * e2.y() - e1.y() * e2.x();
        EXPECT_GT(cross, 0);
        area += 0.5 * cross;
        for (int k = 0; k < 3; ++k)
            used.insert(triangles(f, k));
    }
    EXPECT_EQ(used.size(), points.size());
    EXPECT_NEAR(area, 50.0 * 40.0, 1.0);  // the triangles tile the convex hull
}

TEST(Delaunay, DuplicatePointsAreLeftOutAndBadInputIsRefused) {
    std::vector<Eigen::Vector2f> points = {{0, 0}, {10, 0}, {0, 10}, {10, 10}, {10, 10}};
    const MatrixX3i triangles = delaunay_triangulation(points);
    EXPECT_EQ(triangles.rows(), 2);
    EXPECT_TRUE((triangles.array() != 4).all());
    EXPECT_THROW(delaunay_triangulation({{0, 0}, {1, 1}}), Error);
    EXPECT_THROW(delaunay_triangulation({{0, 0}, {1, 1}, {2, 2}}), Error);
    EXPECT_THROW(delaunay_triangulation({{0, 0}, {1, NAN}, {2, 0}}), Error);
}

std::vector<Eigen::Vector2f> inner_grid_uv(Eigen::Vector2f offset_px, int size) {
    std::vector<Eigen::Vector2f> uv;
    for (int j = 0; j < 5; ++j)
        for (int i = 0; i < 5; ++i)
            uv.emplace_back((0.3f + 0.1f * i) + offset_px.x() / size,
                            (0.3f + 0.1f * j) + offset_px.y() / size);
    return uv;
}

TEST(TextureMorph, EndsReturnTheInputTextures) {
    const int size = 256;
    const Image a = pattern_image(size, size, {0, 0});
    const Image b = pattern_image(size, size, {7, -5});
    const TextureMorph morph(a, b, inner_grid_uv({0, 0}, size), inner_grid_uv({7, -5}, size));
    Image out(size, size);
    morph.frame(0.0f, out);
    EXPECT_LE(max_difference(out, a), 1);
    morph.frame(1.0f, out);
    EXPECT_LE(max_difference(out, b), 1);
}

TEST(TextureMorph, RecoversAKnownDisplacementAtMidway) {
    // b is a shifted by d; its landmarks are a's shifted by d. Midway, both warps must agree on
    // the pattern shifted by d / 2 inside the landmark hull; a plain cross-fade would not.
    const int size = 256;
    const Eigen::Vector2f d(8, -6);
    const Image a = pattern_image(size, size, {0, 0});
    const Image b = pattern_image(size, size, d);
    const TextureMorph morph(a, b, inner_grid_uv({0, 0}, size), inner_grid_uv(d, size));
    Image out(size, size);
    morph.frame(0.5f, out);
    const Image expected = pattern_image(size, size, 0.5f * d);
    double error = 0, fade_error = 0;
    int count = 0;
    for (int y = 90; y < 160; ++y)
        for (int x = 90; x < 160; ++x)
            for (int k = 0; k < 3; ++k) {
                const int e = expected.at(x, y)[k];
                error += std::abs(out.at(x, y)[k] - e);
                fade_error += std::abs(0.5 * (a.at(x, y)[k] + b.at(x, y)[k]) - e);
                ++count;
            }
    error /= count;
    fade_error /= count;
    EXPECT_LT(error, 1.5) << "mean absolute error in grey levels";
    EXPECT_GT(fade_error, 10 * error) << "the cross-fade should be far worse than the warp";
}

/// Runs `body` with the AVX2 kernel turned off (FACETWEEN_NO_AVX2, see PiecewiseAffineMorph).
template <typename Body>
void without_avx2(Body&& body) {
    ::setenv("FACETWEEN_NO_AVX2", "1", 1);
    body();
    ::unsetenv("FACETWEEN_NO_AVX2");
}

TEST(TextureMorph, SimdKernelsAgree) {
    // The kernel the CPU gets (AVX2 here, 6-bit sample fractions) and the SSE2 one (8-bit)
    // give the same frames within rounding, and both return the inputs at the ends.
    const int size = 256;
    const Eigen::Vector2f d(8, -6);
    const Image a = pattern_image(size, size, {0, 0});
    const Image b = pattern_image(size, size, d);
    const TextureMorph morph(a, b, inner_grid_uv({0, 0}, size), inner_grid_uv(d, size));
    for (float t : {0.0f, 0.37f, 0.5f, 1.0f}) {
        Image fast(size, size), sse2(size, size);
        morph.frame(t, fast);
        without_avx2([&] { morph.frame(t, sse2); });
        double sum = 0;
        for (std::size_t i = 0; i < fast.pixels.size(); ++i)
            sum += std::abs(int(fast.pixels[i]) - int(sse2.pixels[i]));
        EXPECT_LE(max_difference(fast, sse2), 2) << "t = " << t;  // measured 1
        EXPECT_LT(sum / fast.pixels.size(), 0.5) << "t = " << t;
        if (t == 0.0f) {
            EXPECT_LE(max_difference(sse2, a), 1);
        }
        if (t == 1.0f) {
            EXPECT_LE(max_difference(sse2, b), 1);
        }
    }
}

TEST(TextureMorph, RefusesBadInput) {
    const Image a(64, 64), b(64, 32), c(64, 64, 4);
    const auto uv = inner_grid_uv({0, 0}, 64);
    EXPECT_THROW(TextureMorph(a, b, uv, uv), Error);
    EXPECT_THROW(TextureMorph(a, c, uv, uv), Error);
    EXPECT_THROW(TextureMorph(a, a, uv, {uv.begin(), uv.end() - 1}), Error);
    auto outside = uv;
    outside[3].x() = 1.5f;
    EXPECT_THROW(TextureMorph(a, a, uv, outside), Error);
    TextureMorphOptions options;
    options.border_points_per_edge = -1;
    EXPECT_THROW(TextureMorph(a, a, uv, uv, options), Error);
    const TextureMorph morph(a, a, uv, uv);
    Image wrong(32, 64);
    EXPECT_THROW(morph.frame(0.5f, wrong), Error);
}

TEST(TextureMorph, CoversEveryTexelAtEveryT) {
    // A white texture stays white everywhere: no texel is left uncovered by the triangulation.
    const int size = 300;
    const Image white(size, size, 3, 255);
    auto moved = inner_grid_uv({0, 0}, size);
    for (std::size_t i = 0; i < moved.size(); ++i)
        moved[i] += Eigen::Vector2f(0.02f * (i % 3), -0.015f * (i % 4));
    const TextureMorph morph(white, white, inner_grid_uv({0, 0}, size), moved);
    for (float t : {0.0f, 0.3f, 0.5f, 0.77f, 1.0f}) {
        Image out(size, size, 3, 0);  // black before every frame: an uncovered texel stays black
        morph.frame(t, out);
        int black = 0;
        for (std::size_t i = 0; i < out.pixels.size(); ++i)
            if (out.pixels[i] < 250) {
                if (black++ < 5)
                    ADD_FAILURE() << "t = " << t << ": texel " << (i / 3) % size << ", "
                                  << (i / 3) / size << " channel " << i % 3 << " is "
                                  << int(out.pixels[i]);
            }
        EXPECT_EQ(black, 0) << "t = " << t;
    }
}

TEST(PhotoMorph, LondonPairAlignsFeaturesMidway) {
    const auto dir = test::faces_dir() / "pairs";
    FACETWEEN_REQUIRE_DATA(dir / "london_005_neutral.jpg");
    const Image a = io::load_image(dir / "london_005_neutral.jpg");
    const Image b = io::load_image(dir / "london_005_smile.jpg");
    const landmarks::LandmarkDetector detector;
    const auto faces_a = detector.detect(a);
    const auto faces_b = detector.detect(b);
    ASSERT_FALSE(faces_a.empty());
    ASSERT_FALSE(faces_b.empty());
    const PiecewiseAffineMorph morph =
        make_photo_morph(a, faces_a[0].landmarks, b, faces_b[0].landmarks);
    Image mid(a.width, a.height);
    morph.frame(0.5f, mid);
    // The landmarks found on the midway frame lie near the midway landmark positions.
    const auto faces_mid = detector.detect(mid);
    ASSERT_FALSE(faces_mid.empty());
    const auto& lm_a = faces_a[0].landmarks.points;
    const auto& lm_b = faces_b[0].landmarks.points;
    const float eye_distance = (lm_a[ibug(37)] - lm_a[ibug(46)]).norm();
    double error = 0;
    for (std::size_t i = 0; i < landmark_count; ++i)
        error += (faces_mid[0].landmarks.points[i] - 0.5f * (lm_a[i] + lm_b[i])).norm();
    error /= landmark_count;
    EXPECT_LT(error / eye_distance, 0.05) << "mean landmark error " << error << " px";
    const Image sheet = exporter::contact_sheet({a, mid, b}, 3, 200);
    EXPECT_EQ(sheet.height, 208);
}

}  // namespace
}  // namespace facetween::morph

namespace facetween::morph {
namespace {

TEST(Morph2dCli, WritesFramesAndSheetOrNothing) {
    const auto dir = test::faces_dir() / "pairs";
    FACETWEEN_REQUIRE_DATA(dir / "london_021_neutral.jpg");
    const test::TempDir temp;
    const auto a = (dir / "london_021_neutral.jpg").string(),
               b = (dir / "london_021_smile.jpg").string();
    const auto out = temp / "out";
    const test::CliResult ok =
        test::run_cli({"morph2d", a, b, "-o", out.string(), "--frames", "3", "--quiet"});
    ASSERT_EQ(ok.exit_code, 0) << ok.err;
    EXPECT_TRUE(std::filesystem::exists(out / "sheet.png"));
    for (const char* name : {"frame_000.png", "frame_001.png", "frame_002.png"})
        EXPECT_TRUE(std::filesystem::exists(out / "frames" / name)) << name;

    const test::CliResult exists = test::run_cli({"morph2d", a, b, "-o", out.string(), "--quiet"});
    EXPECT_EQ(exists.exit_code, 6) << exists.err;

    const auto missing_out = temp / "missing";
    const test::CliResult missing = test::run_cli(
        {"morph2d", a, (temp / "nope.jpg").string(), "-o", missing_out.string(), "--quiet"});
    EXPECT_EQ(missing.exit_code, 3) << missing.err;
    EXPECT_NE(missing.err.find("facetween: error:"), std::string::npos);
    EXPECT_FALSE(std::filesystem::exists(missing_out));

    const auto noface_out = temp / "noface";
    FACETWEEN_REQUIRE_DATA(test::faces_dir() / "bad");
    std::string no_face_photo;
    for (const auto& entry : std::filesystem::directory_iterator(test::faces_dir() / "bad"))
        if (entry.path().filename().string().find("noface") != std::string::npos ||
            entry.path().filename().string().find("no_face") != std::string::npos)
            no_face_photo = entry.path().string();
    if (!no_face_photo.empty()) {
        const test::CliResult none =
            test::run_cli({"morph2d", a, no_face_photo, "-o", noface_out.string(), "--quiet"});
        EXPECT_EQ(none.exit_code, 4) << none.err;
        EXPECT_FALSE(std::filesystem::exists(noface_out));
    }
}

}  // namespace
}  // namespace facetween::morph
