// The photo view on shared pairs: the frame at t = 0 is the photo, the expression arrives (dlib's
// landmarks on the frames against photo B's), nothing outside the warped region changes, and the
// face's outline leaves no seam.

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "facetween/core/error.hpp"
#include "facetween/export/png.hpp"
#include "facetween/io/cv_image.hpp"
#include "facetween/pipeline/frame_engine.hpp"
#include "facetween/pipeline/in_photo.hpp"
#include "facetween/pipeline/morph_job.hpp"
#include "facetween/pipeline/prepare.hpp"
#include "pipeline_resources.hpp"
#include "test_support.hpp"

namespace facetween {
namespace {
namespace fs = std::filesystem;

pipeline::Resources& resources() {
    return test::pipeline_resources();
}

using Points = std::array<Eigen::Vector2d, landmark_count>;

Points points_of(const FaceLandmarks& landmarks) {
    Points p;
    for (std::size_t i = 0; i < landmark_count; ++i)
        p[i] = landmarks.points[i].cast<double>();
    return p;
}

/// `from` moved onto `to` by the similarity that best maps the rigid points (the eyes' corners
/// 36, 39, 42, 45 and the nose 27..35) of one onto the other.
Points aligned(const Points& from, const Points& to) {
    std::vector<int> rigid = {36, 39, 42, 45};
    for (int i = 27; i <= 35; ++i)
        rigid.push_back(i);
    // The least-squares similarity in closed form: with centred points as complex numbers,
    // the scaled rotation is sum(conj(a) b) / sum(|a|^2).
    Eigen::Vector2d ca = Eigen::Vector2d::Zero(), cb = Eigen::Vector2d::Zero();
    for (const int i : rigid) {
        ca += from[std::size_t(i)];
        cb += to[std::size_t(i)];
    }
    ca /= double(rigid.size());
    cb /= double(rigid.size());
    double re = 0, im = 0, norm = 0;
    for (const int i : rigid) {
        const Eigen::Vector2d a = from[std::size_t(i)] - ca, b = to[std::size_t(i)] - cb;
        re += a.x() * b.x() + a.y() * b.y();
        im += a.x() * b.y() - a.y() * b.x();
        norm += a.squaredNorm();
    }
    Eigen::Matrix2d m;
    m << re / norm, -im / norm, im / norm, re / norm;
    Points out;
    for (std::size_t i = 0; i < landmark_count; ++i)
        out[i] = m * (from[i] - ca) + cb;
    return out;
}

/// The mean distance of the eyes' and the mouth's points (36..47, 48..67) over the outer-eye
/// distance of `to`.
double nme(const Points& from, const Points& to) {
    const Points a = aligned(from, to);
    double sum = 0;
    int count = 0;
    for (std::size_t i = 36; i < landmark_count; ++i, ++count)
        sum += (a[i] - to[i]).norm();
    return sum / count / (to[36] - to[45]).norm();
}

FaceLandmarks detect(const Image& image) {
    return resources().detector().detect_largest(image, "frame").landmarks;
}

/// dlib's landmarks on a frame, each the median of the points found on the frame resized by
/// 0.9, 0.95, 1, 1.05 and 1.1: the regression trees can move a closed eye's points by a few
/// pixels for a change of a few grey levels on a hundred pixels, which one detection would
/// take as the frame's.
Points detect_steady(const Image& image) {
    constexpr double scales[] = {0.9, 0.95, 1.0, 1.05, 1.1};
    std::vector<Points> found;
    for (const double s : scales) {
        Image resized(int(std::lround(image.width * s)), int(std::lround(image.height * s)), 3);
        cv::Mat target = io::mat_view(resized);
        cv::resize(io::mat_view(image), target, target.size(), 0, 0, cv::INTER_AREA);
        Points p = points_of(detect(resized));
        for (Eigen::Vector2d& q : p)
            q = (q.array() + 0.5) / s - 0.5;
        found.push_back(p);
    }
    Points median;
    for (std::size_t i = 0; i < landmark_count; ++i)
        for (int c = 0; c < 2; ++c) {
            std::vector<double> v;
            for (const Points& p : found)
                v.push_back(p[i][c]);
            std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
            median[i][c] = v[v.size() / 2];
        }
    return median;
}

double psnr_inside(const Image& a, const Image& b, const Image& face) {
    double sum = 0;
    long count = 0;
    for (int y = 0; y < a.height; ++y)
        for (int x = 0; x < a.width; ++x) {
            if (face.at(x, y)[3] < 255)
                continue;
            for (int c = 0; c < 3; ++c) {
                const double d = double(a.at(x, y)[c]) - double(b.at(x, y)[c]);
                sum += d * d;
            }
            count += 3;
        }
    return 10.0 * std::log10(255.0 * 255.0 / std::max(sum / double(count), 1e-12));
}

double grey(const Image& image, int x, int y) {
    const std::uint8_t* p = image.at(x, y);
    return 0.299 * p[0] + 0.587 * p[1] + 0.114 * p[2];
}

/// Gradient energy (mean squared central difference of grey) of `image` where `select` holds.
template <typename Select>
double gradient_energy(const Image& image, Select select) {
    double sum = 0;
    long count = 0;
    for (int y = 1; y + 1 < image.height; ++y)
        for (int x = 1; x + 1 < image.width; ++x) {
            if (!select(x, y))
                continue;
            const double gx = 0.5 * (grey(image, x + 1, y) - grey(image, x - 1, y));
            const double gy = 0.5 * (grey(image, x, y + 1) - grey(image, x, y - 1));
            sum += gx * gx + gy * gy;
            ++count;
        }
    return count ? sum / double(count) : 0.0;
}

struct Figures {
    double psnr = 0, nme_ab = 0, nme_t1 = 0, nme_mesh = 0, nme_half_a = 0, nme_half_b = 0;
    double nme_floor = 0;  // photo B against its own landmarks, measured as the frames are
    double seam = 0, skin = 0, photo_seam = 0;
    long changed_outside = 0;
};

Figures measure(const char* a, const char* b) {
    const fs::path dir = test::faces_dir() / "pairs";
    const pipeline::PairResult pair = pipeline::prepare(resources(), {dir / a, dir / b}, {});
    const pipeline::MorphOptions options;
    const pipeline::FrameEngine engine(pair.scene, 0, options.texture_morph,
                                       options.render.shading);
    pipeline::InPhotoView view(pair, engine, options.in_photo, options.still_render_options(), 0);
    Figures f;
    pipeline::Frame frame;
    Image at[3];
    const float ts[3] = {0.0f, 0.5f, 1.0f};
    for (int k = 0; k < 3; ++k) {
        engine.frame(ts[k], frame);
        view.render(frame, at[k]);
    }
    const Image& photo = view.photo();
    // FACETWEEN_TEST_IMAGES=DIR: the frames, the face at t = 1 and the occlusions as PNGs there.
    if (const char* dump = std::getenv("FACETWEEN_TEST_IMAGES")) {
        for (int k = 0; k < 3; ++k)
            exporter::write_png(fs::path(dump) / fmt::format("{}_{}.png", a, k), at[k]);
        engine.frame(1.0f, frame);
        exporter::write_png(fs::path(dump) / fmt::format("{}_face1.png", a), view.face(frame));
        exporter::write_png(fs::path(dump) / fmt::format("{}_occlusion.png", a),
                            view.composite().occlusion());
    }
    engine.frame(0.0f, frame);
    f.psnr = psnr_inside(at[0], photo, view.face(frame));

    // The t = 0.5 frame outside the region its warp may change is photo A's, bit for bit.
    engine.frame(0.5f, frame);
    morph::ProjectedPoints points;
    view.project(frame, points);
    const Rect region = view.composite().changed_region(points);
    for (int y = 0; y < photo.height; ++y)
        for (int x = 0; x < photo.width; ++x) {
            const bool in =
                x >= region.left && x < region.right() && y >= region.top && y < region.bottom();
            if (!in && std::memcmp(at[1].at(x, y), photo.at(x, y), 3) != 0)
                ++f.changed_outside;
        }

    // The seam: gradient energy in a band 2 pixels either side of the face's outline at t = 0.5
    // against the skin 6 to 14 pixels inside it, and against the photo's own in the same band.
    const Image face = view.face(frame);
    std::vector<float> inside_distance(std::size_t(photo.width) * photo.height, 0.0f);
    {
        // Distance to the outline by a two-pass chamfer over the coverage.
        const int w = photo.width, h = photo.height;
        std::vector<float> d[2] = {std::vector<float>(std::size_t(w) * h, 1e9f),
                                   std::vector<float>(std::size_t(w) * h, 1e9f)};
        for (int side = 0; side < 2; ++side) {
            std::vector<float>& dist = d[side];
            const auto covered = [&](int x, int y) { return face.at(x, y)[3] >= 128; };
            for (int y = 0; y < h; ++y)
                for (int x = 0; x < w; ++x)
                    if (covered(x, y) != (side == 0))
                        dist[std::size_t(y) * w + x] = 0;
            for (int pass = 0; pass < 2; ++pass) {
                const int step = pass == 0 ? 1 : -1;
                for (int y = pass == 0 ? 0 : h - 1; y >= 0 && y < h; y += step)
                    for (int x = pass == 0 ? 0 : w - 1; x >= 0 && x < w; x += step) {
                        float& v = dist[std::size_t(y) * w + x];
                        for (const auto& [dx, dy, cost] :
                             {std::tuple{-step, 0, 1.0f}, std::tuple{0, -step, 1.0f},
                              std::tuple{-step, -step, 1.4142f},
                              std::tuple{step, -step, 1.4142f}}) {
                            const int nx = x + dx, ny = y + dy;
                            if (nx >= 0 && nx < w && ny >= 0 && ny < h)
                                v = std::min(v, dist[std::size_t(ny) * w + nx] + cost);
                        }
                    }
            }
        }
        for (std::size_t i = 0; i < inside_distance.size(); ++i)
            inside_distance[i] = d[0][i] > 0 ? d[0][i] : -d[1][i];
    }
    const auto distance = [&](int x, int y) {
        return inside_distance[std::size_t(y) * photo.width + x];
    };
    const auto band = [&](int x, int y) { return std::abs(distance(x, y)) <= 2.0f; };
    const auto skin = [&](int x, int y) {
        return distance(x, y) >= 6.0f && distance(x, y) <= 14.0f;
    };
    f.seam = gradient_energy(at[1], band);
    f.skin = gradient_energy(at[1], skin);
    f.photo_seam = gradient_energy(photo, band);

    const Points pa = points_of(pair.photos[0].landmarks), pb = points_of(pair.photos[1].landmarks);
    const Points p1 = detect_steady(at[2]), half = detect_steady(at[1]);
    const double nme_t1_once = nme(points_of(detect(at[2])), pb);
    // The measure's own floor: photo B itself measured the same way against its landmarks.
    f.nme_floor = nme(detect_steady(pair.photos[1].photo), pb);
    // The mesh's own floor: its landmark vertices at t = 1 through the base camera (points
    // without a vertex take B's own, adding nothing).
    Points mesh_points = pb;
    const fit::Correspondences& c = pair.photos[1].fit.correspondences;
    for (std::size_t k = 0; k < c.landmark.size(); ++k)
        mesh_points[std::size_t(c.landmark[k])] =
            pair.photos[0]
                .fit.camera.project(pair.scene.b.row(c.vertex[k]).transpose())
                .head<2>()
                .cast<double>();
    f.nme_mesh = nme(mesh_points, pb);
    f.nme_ab = nme(pa, pb);
    f.nme_t1 = nme(p1, pb);
    f.nme_half_a = nme(half, pa);
    f.nme_half_b = nme(half, pb);
    std::printf(
        "%s -> %s: PSNR at t = 0 inside the face %.2f dB; NME to B's landmarks: A %.4f, t = 1 "
        "%.4f (%.2f x; one detection %.4f; the mesh itself %.4f; photo B itself %.4f), t = 0.5 "
        "%.4f (to A %.4f); seam "
        "energy %.1f, skin "
        "%.1f (%.2f x), the "
        "photo's own in the band %.1f; changed outside the region %ld\n",
        a, b, f.psnr, f.nme_ab, f.nme_t1, f.nme_t1 / f.nme_ab, nme_t1_once, f.nme_mesh, f.nme_floor,
        f.nme_half_b, f.nme_half_a, f.seam, f.skin, f.seam / f.skin, f.photo_seam,
        f.changed_outside);
    return f;
}

class InPhotoPairs : public ::testing::TestWithParam<std::pair<const char*, const char*>> {};

TEST_P(InPhotoPairs, ThePhotoComesAlive) {
    const auto [a, b] = GetParam();
    FACETWEEN_REQUIRE_DATA(test::faces_dir() / "pairs" / b);
    const Figures f = measure(a, b);
    EXPECT_GE(f.psnr, 30.0);
    EXPECT_EQ(f.changed_outside, 0);
    // The expression arrives most of the way: the frame's landmarks at t = 1 are within 0.42 x
    // of photo A's distance to B's, once the measure's own floor is taken out (dlib finds photo
    // B's points again within 0.002-0.006 of where it found them: independent noise, removed in
    // quadrature; 0.23-0.39 x so measured, 0.23-0.47 x before; see docs/BENCHMARKS.md, "The face
    // in the photo"). The texture's edge moves dlib's jaw line a little: with the extraction's
    // backdrop test London 001 went from 0.398 to 0.409 x, the others within 0.01.
    const double beyond_floor =
        std::sqrt(std::max(0.0, f.nme_t1 * f.nme_t1 - f.nme_floor * f.nme_floor));
    EXPECT_LE(beyond_floor, 0.42 * f.nme_ab) << "raw " << f.nme_t1 << ", floor " << f.nme_floor;
    EXPECT_LE(f.nme_t1, 0.55 * f.nme_ab);
    // Half way is between the two.
    EXPECT_LT(f.nme_half_a, f.nme_ab);
    EXPECT_LT(f.nme_half_b, f.nme_ab);
    // No seam: across the outline the frame has no more gradient energy than the photo has at
    // the same place (the outline runs along the jaw and the hairline, real edges).
    EXPECT_LE(f.seam, 1.5 * f.photo_seam);
}

INSTANTIATE_TEST_SUITE_P(
    SharedPairs, InPhotoPairs,
    ::testing::Values(std::pair{"london_001_neutral.jpg", "london_001_smile.jpg"},
                      std::pair{"london_005_neutral.jpg", "london_005_smile.jpg"},
                      std::pair{"webcam_A_eyes_open.jpg", "webcam_A_eyes_closed.jpg"},
                      std::pair{"yale_s01_normal.gif", "yale_s01_surprised.gif"}),
    [](const auto& info) {
        // "london_001_neutral.jpg" -> "london_001_neutral": letters, digits and '_' only.
        std::string name = info.param.first;
        name = name.substr(0, name.find('.'));
        for (char& c : name)
            if (!std::isalnum(static_cast<unsigned char>(c)))
                c = '_';
        return name;
    });

}  // namespace
}  // namespace facetween
