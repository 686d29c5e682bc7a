// The eyes and the mouth's interior on real pairs (pipeline/face_parts.hpp): the eyeballs show
// where the lids are open and hide where they close, never poke through the lids; the teeth
// stay in the cavity and behind the lips; the open mouth is dark and free of streaks; the iris
// keeps the photo's colour. Visibility is read from an id buffer: a depth-tested rasterisation
// of the drawn triangles in the renderer's own view transform (render::view_from_model).

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <Eigen/Dense>

#include "facetween/core/error.hpp"
#include "facetween/core/landmarks.hpp"
#include "facetween/core/polygon.hpp"
#include "facetween/io/scene.hpp"
#include "facetween/model/face_parts.hpp"
#include "facetween/pipeline/face_parts.hpp"
#include "facetween/pipeline/frame_engine.hpp"
#include "facetween/pipeline/prepare.hpp"
#include "facetween/render/framing.hpp"
#include "facetween/render/renderer.hpp"
#include "facetween/texture/quality.hpp"
#include "pipeline_resources.hpp"
#include "test_support.hpp"

namespace facetween {
namespace {
namespace fs = std::filesystem;
using Vec3 = Eigen::Vector3f;

pipeline::PairResult prepare_pair(const std::string& a, const std::string& b,
                                  pipeline::PrepareOptions options = {}) {
    const fs::path dir = test::faces_dir() / "pairs";
    return pipeline::prepare(test::pipeline_resources(), {dir / a, dir / b}, options);
}

const MeshPart& find_part(const std::vector<MeshPart>& parts, const std::string& name) {
    for (const MeshPart& p : parts)
        if (p.name == name)
            return p;
    throw std::runtime_error("no part " + name);
}

MatrixX3f vertices_at(const io::Scene& scene, float t) {
    return (1.0f - t) * scene.a + t * scene.b;
}

/// The drawn triangle nearest the camera at each cell of a size x size grid of `view` (-1:
/// none). A cell's centre is inside a triangle by the edge functions of either orientation.
std::vector<int> id_buffer(const MatrixX3f& vertices, const MatrixX3i& triangles,
                           const render::View& view, const Framing& framing, int size) {
    const Eigen::Matrix4f m = render::view_from_model(view, framing);
    std::vector<Eigen::Vector3f> p(std::size_t(vertices.rows()));
    const float scale = float(size) / (2 * framing.radius);
    for (Eigen::Index v = 0; v < vertices.rows(); ++v) {
        const Eigen::Vector4f q =
            m * Eigen::Vector4f(vertices(v, 0), vertices(v, 1), vertices(v, 2), 1);
        p[std::size_t(v)] = {(q.x() + framing.radius) * scale, (framing.radius - q.y()) * scale,
                             q.z()};
    }
    std::vector<float> depth(std::size_t(size) * size, -1e30f);
    std::vector<int> id(std::size_t(size) * size, -1);
    for (Eigen::Index f = 0; f < triangles.rows(); ++f) {
        const Vec3 &a = p[std::size_t(triangles(f, 0))], &b = p[std::size_t(triangles(f, 1))],
                   &c = p[std::size_t(triangles(f, 2))];
        const float area = (b.x() - a.x()) * (c.y() - a.y()) - (b.y() - a.y()) * (c.x() - a.x());
        if (std::abs(area) < 1e-9f)
            continue;
        const int x0 = std::max(0, int(std::floor(std::min({a.x(), b.x(), c.x()}))));
        const int x1 = std::min(size - 1, int(std::ceil(std::max({a.x(), b.x(), c.x()}))));
        const int y0 = std::max(0, int(std::floor(std::min({a.y(), b.y(), c.y()}))));
        const int y1 = std::min(size - 1, int(std::ceil(std::max({a.y(), b.y(), c.y()}))));
        for (int y = y0; y <= y1; ++y) {
            for (int x = x0; x <= x1; ++x) {
                const float px = float(x) + 0.5f, py = float(y) + 0.5f;
                const float wa = ((b.x() - px) * (c.y() - py) - (b.y() - py) * (c.x() - px)) / area;
                const float wb = ((c.x() - px) * (a.y() - py) - (c.y() - py) * (a.x() - px)) / area;
                const float wc = 1 - wa - wb;
                if (wa < 0 || wb < 0 || wc < 0)
                    continue;
                const float z = wa * a.z() + wb * b.z() + wc * c.z();
                const std::size_t i = std::size_t(y) * size + x;
                if (z > depth[i])
                    depth[i] = z, id[i] = int(f);
            }
        }
    }
    return id;
}

/// The iris's edge in the eye's patch: its distance from the centre over the patch's width
/// (model::build_eye's mapping).
float iris_patch_radius() {
    return 0.5f * std::asin(model::iris_radius / model::eyeball_radius) /
           model::eyeball_patch_angle;
}

/// Cells of `ids` whose triangle lies in `part`, and of those the ones in the iris (every corner
/// of the triangle within the iris's radius of the eye patch's centre) when `iris`.
int count_cells(const std::vector<int>& ids, const MeshPart& part, const io::Scene& scene,
                const Rect& patch, bool iris, const MatrixX3i& triangles) {
    const float iris_rho = iris_patch_radius();
    int count = 0;
    for (const int f : ids) {
        if (f < part.first_triangle || f >= part.first_triangle + part.triangle_count)
            continue;
        bool inside = true;
        for (int k = 0; k < 3 && iris; ++k) {
            const Eigen::Vector2f uv = scene.uvs.row(triangles(f, k)).transpose();
            const Eigen::Vector2f centre(patch.left + 0.5f * patch.width,
                                         patch.top + 0.5f * patch.height);
            inside = inside && (uv - centre).norm() / patch.width <= iris_rho + 1e-4f;
        }
        count += inside ? 1 : 0;
    }
    return count;
}

const io::ScenePart& scene_part(const io::Scene& scene, const std::string& name) {
    for (const io::ScenePart& p : scene.parts)
        if (p.name == name)
            return p;
    throw std::runtime_error("no part " + name);
}

TEST(FaceParts, EyeballsShowWhereTheLidsAreOpenAndHideWhereTheyClose) {
    FACETWEEN_REQUIRE_DATA(test::faces_dir() / "pairs" / "webcam_A_eyes_closed.jpg");
    const pipeline::PairResult pair =
        prepare_pair("webcam_A_eyes_open.jpg", "webcam_A_eyes_closed.jpg");
    const io::Scene& scene = pair.scene;
    const MatrixX3i drawn = io::drawn_triangles(scene);
    const std::vector<MeshPart> parts = io::drawn_parts(scene);
    for (const char* eye : {"eye_right", "eye_left"}) {
        SCOPED_TRACE(eye);
        const MeshPart& ball = find_part(parts, eye);
        const Rect patch = scene_part(scene, eye).patch;
        const auto ids = [&](float t, const render::View& view) {
            return id_buffer(vertices_at(scene, t), drawn, view, scene.framing, 512);
        };
        const int iris_open =
            count_cells(ids(0, render::front_view), ball, scene, patch, true, drawn);
        EXPECT_GE(iris_open, 60) << "the iris at t = 0, front";
        for (const render::View& view :
             {render::front_view, render::side_view, render::View{-60, 0}})
            EXPECT_EQ(count_cells(ids(1, view), ball, scene, patch, false, drawn), 0)
                << "eyeball cells at t = 1, yaw " << view.yaw_deg;
    }
}

/// The pairs the eyes' tests look at: eyes that close, and a neutral face against a smile.
constexpr std::array<std::pair<const char*, const char*>, 2> eye_pairs{
    {{"webcam_A_eyes_open.jpg", "webcam_A_eyes_closed.jpg"},
     {"london_001_neutral.jpg", "london_001_smile.jpg"}}};

double grey(const std::uint8_t* p) {
    return 0.299 * p[0] + 0.587 * p[1] + 0.114 * p[2];
}

TEST(FaceParts, TheIrisKeepsThePhotosColour) {
    FACETWEEN_REQUIRE_DATA(test::faces_dir() / "pairs" / "webcam_A_eyes_closed.jpg");
    for (const auto& [a, b] : eye_pairs) {
        SCOPED_TRACE(a);
        const pipeline::PairResult pair = prepare_pair(a, b);
        const io::Scene& scene = pair.scene;
        const MatrixX3i drawn = io::drawn_triangles(scene);
        const std::vector<MeshPart> parts = io::drawn_parts(scene);
        const std::vector<int> ids =
            id_buffer(vertices_at(scene, 0), drawn, render::front_view, scene.framing, 512);
        const pipeline::PhotoResult& photo = pair.photos[0];
        for (int e = 0; e < 2; ++e) {
            const std::string eye = e == 0 ? "eye_right" : "eye_left";
            const MeshPart& ball = find_part(parts, eye);
            const Rect patch = scene_part(scene, eye).patch;
            // The texture the frame at t = 0 draws on the visible iris (its triangles' corners).
            double sum = 0;
            int count = 0;
            for (const int f : ids) {
                if (f < ball.first_triangle || f >= ball.first_triangle + ball.triangle_count)
                    continue;
                for (int k = 0; k < 3; ++k) {
                    const Eigen::Vector2f uv = scene.uvs.row(drawn(f, k)).transpose();
                    const Eigen::Vector2f centre(patch.left + 0.5f * patch.width,
                                                 patch.top + 0.5f * patch.height);
                    const float rho = (uv - centre).norm() / patch.width;
                    const float iris_rho = iris_patch_radius();
                    if (rho > 0.9f * iris_rho)
                        continue;
                    const int x = std::clamp(int(uv.x() * scene.texture_a.width), 0,
                                             scene.texture_a.width - 1);
                    const int y = std::clamp(int(uv.y() * scene.texture_a.height), 0,
                                             scene.texture_a.height - 1);
                    sum += grey(
                        &scene.texture_a.pixels[(std::size_t(y) * scene.texture_a.width + x) * 3]);
                    ++count;
                }
            }
            // The photo's iris: its disc between the lids.
            std::vector<Eigen::Vector2f> lids;
            for (int k = 0; k < 6; ++k)
                lids.push_back(photo.landmarks.points[ibug(37 + 6 * e + k)]);
            const pipeline::Iris iris = pipeline::find_iris(photo.photo, photo.landmarks, e);
            ASSERT_TRUE(iris.found) << eye;
            double photo_sum = 0;
            int photo_count = 0;
            for (int dy = -int(iris.radius); dy <= int(iris.radius); ++dy) {
                for (int dx = -int(iris.radius); dx <= int(iris.radius); ++dx) {
                    if (dx * dx + dy * dy > 0.81 * iris.radius * iris.radius)
                        continue;
                    const int x = int(std::lround(iris.centre.x())) + dx;
                    const int y = int(std::lround(iris.centre.y())) + dy;
                    if (!inside_polygon(Eigen::Vector2f(float(x), float(y)), lids))
                        continue;
                    photo_sum +=
                        grey(&photo.photo.pixels[(std::size_t(y) * photo.photo.width + x) * 3]);
                    ++photo_count;
                }
            }
            ASSERT_GT(count, 20) << eye;
            ASSERT_GT(photo_count, 10) << eye;
            const double drawn_grey = sum / count, photo_grey = photo_sum / photo_count;
            std::printf("%s %s: iris grey drawn %.1f, photo %.1f\n", a, eye.c_str(), drawn_grey,
                        photo_grey);
            EXPECT_NEAR(drawn_grey, photo_grey, 15.0) << eye;
        }
    }
}

TEST(FaceParts, EachPartCanBeLeftOut) {
    FACETWEEN_REQUIRE_DATA(test::faces_dir() / "pairs" / "london_001_smile.jpg");
    pipeline::PrepareOptions none;
    none.eyes = none.mouth = false;
    const io::Scene plain =
        prepare_pair("london_001_neutral.jpg", "london_001_smile.jpg", none).scene;
    EXPECT_TRUE(plain.parts.empty());
    EXPECT_EQ(plain.a.rows(), 3448);
    EXPECT_EQ(plain.triangles.rows(), 6736);
    EXPECT_EQ(io::drawn_triangles(plain).rows(), 6736 + plain.mouth_cap.rows());

    pipeline::PrepareOptions eyes_only;
    eyes_only.mouth = false;
    const io::Scene eyes =
        prepare_pair("london_001_neutral.jpg", "london_001_smile.jpg", eyes_only).scene;
    ASSERT_EQ(eyes.parts.size(), 4u);
    EXPECT_EQ(eyes.parts.back().name, "lids_left");
    // Without the mouth's part the cap closes the lips, and the openings are cut for the eyes.
    EXPECT_EQ(io::drawn_triangles(eyes).rows(), eyes.triangles.rows() + eyes.mouth_cap.rows());
    EXPECT_LT(eyes.parts.front().first_triangle, 6736);
}

TEST(FaceParts, ASceneWithABrokenPartIsAnInputError) {
    FACETWEEN_REQUIRE_DATA(test::faces_dir() / "pairs" / "london_001_smile.jpg");
    pipeline::PrepareOptions small;
    small.texture_size = 256;
    const io::Scene scene =
        prepare_pair("london_001_neutral.jpg", "london_001_smile.jpg", small).scene;
    test::TempDir dir;
    io::write_scene(dir / "viewer", scene);
    const io::Scene again = io::read_scene(dir / "viewer");
    ASSERT_EQ(again.parts.size(), scene.parts.size());
    EXPECT_EQ(again.parts[4].name, "mouth");
    EXPECT_EQ(again.parts[4].first_vertex, scene.parts[4].first_vertex);
    EXPECT_EQ(again.parts[4].patch.width, scene.parts[4].patch.width);
    // A part's rows past the scene's: refused, naming the file.
    const fs::path json = dir / "viewer" / "scene.json";
    std::string text = test::read_bytes(json);
    const std::string rows = std::to_string(scene.parts[4].vertex_count);
    const std::size_t at = text.find(rows);
    ASSERT_NE(at, std::string::npos);
    text.replace(at, rows.size(), "999999");
    test::write_bytes(json, text);
    try {
        io::read_scene(dir / "viewer");
        ADD_FAILURE() << "a broken part was read";
    } catch (const Error& e) {
        EXPECT_EQ(e.kind(), ErrorKind::input);
        EXPECT_NE(std::string(e.what()).find("scene.json"), std::string::npos) << e.what();
    }
}

/// The centre and radius of the sphere through `points` (least squares).
std::pair<Vec3, float> fit_sphere(const MatrixX3f& points) {
    Eigen::MatrixXd a(points.rows(), 4);
    Eigen::VectorXd b(points.rows());
    for (Eigen::Index i = 0; i < points.rows(); ++i) {
        const Eigen::Vector3d p = points.row(i).transpose().cast<double>();
        a.row(i) << 2 * p.x(), 2 * p.y(), 2 * p.z(), 1;
        b(i) = p.squaredNorm();
    }
    const Eigen::Vector4d x = a.colPivHouseholderQr().solve(b);
    const Eigen::Vector3d c = x.head<3>();
    return {c.cast<float>(), float(std::sqrt(x(3) + c.squaredNorm()))};
}

TEST(FaceParts, EyeballsNeverPokeThroughTheLids) {
    FACETWEEN_REQUIRE_DATA(test::faces_dir() / "pairs" / "webcam_A_eyes_closed.jpg");
    for (const auto& [a, b] : eye_pairs) {
        SCOPED_TRACE(a);
        const pipeline::PairResult pair = prepare_pair(a, b);
        const io::Scene& scene = pair.scene;
        const Eigen::Index skin_triangles = scene.parts.front().first_triangle;
        for (const char* eye : {"eye_right", "eye_left"}) {
            const io::ScenePart& ball = scene_part(scene, eye);
            float nearest = 1e30f;
            for (int k = 0; k <= 10; ++k) {
                const MatrixX3f v = vertices_at(scene, float(k) / 10);
                const auto [centre, radius] =
                    fit_sphere(v.middleRows(ball.first_vertex, ball.vertex_count));
                EXPECT_NEAR(radius, model::eyeball_radius, 0.3f) << eye << " t " << k / 10.0;
                // Every vertex of the skin and the middle of every skin edge stay outside.
                for (Eigen::Index f = 0; f < skin_triangles; ++f) {
                    for (int e = 0; e < 3; ++e) {
                        const Vec3 p = v.row(scene.triangles(f, e)).transpose();
                        const Vec3 q = v.row(scene.triangles(f, (e + 1) % 3)).transpose();
                        nearest = std::min({nearest, (p - centre).norm() - radius,
                                            (0.5f * (p + q) - centre).norm() - radius});
                    }
                }
            }
            EXPECT_GE(nearest, 0.0f) << eye << ": the lids come this close to the ball (mm)";
        }
    }
}

/// The distance along `d` from `p` to triangle (a, b, c) (Moller-Trumbore), or a negative
/// number when the ray misses it.
float ray_distance(const Vec3& p, const Vec3& d, const Vec3& a, const Vec3& b, const Vec3& c) {
    const Vec3 e1 = b - a, e2 = c - a, h = d.cross(e2);
    const float det = e1.dot(h);
    if (std::abs(det) < 1e-9f)
        return -1;
    const Vec3 s = p - a, q = s.cross(e1);
    const float u = s.dot(h) / det, w = d.dot(q) / det;
    if (u < 0 || w < 0 || u + w > 1)
        return -1;
    return e2.dot(q) / det;
}

Vec3 corner(const MatrixX3f& v, int row) {
    return v.row(row).transpose();
}

/// Whether `p` is inside the closed surface `triangles` of `v` (crossings of a ray).
bool inside_mesh(const Vec3& p, const MatrixX3f& v, const std::vector<Eigen::Vector3i>& triangles) {
    const Vec3 d = Vec3(1.0f, 0.0137f, 0.0071f).normalized();
    int crossings = 0;
    for (const Eigen::Vector3i& t : triangles)
        crossings += ray_distance(p, d, corner(v, t[0]), corner(v, t[1]), corner(v, t[2])) > 0;
    return crossings % 2 == 1;
}

/// Whether the ray from `p` along -z meets one of `triangles` (rows [0, count)) of `v`.
bool skin_behind(const Vec3& p, const MatrixX3f& v, const MatrixX3i& triangles,
                 Eigen::Index count) {
    for (Eigen::Index f = 0; f < count; ++f) {
        if (ray_distance(p, Vec3(0, 0, -1), corner(v, triangles(f, 0)), corner(v, triangles(f, 1)),
                         corner(v, triangles(f, 2))) > 0)
            return true;
    }
    return false;
}

/// Pixel positions of `vertices` rows in a size x size picture of `view` (as id_buffer and the
/// renderer place them).
std::vector<Eigen::Vector2f> projected(const MatrixX3f& vertices, const std::vector<int>& rows,
                                       const render::View& view, const Framing& framing, int size) {
    const Eigen::Matrix4f m = render::view_from_model(view, framing);
    const float scale = float(size) / (2 * framing.radius);
    std::vector<Eigen::Vector2f> out;
    for (int v : rows) {
        const Eigen::Vector4f q =
            m * Eigen::Vector4f(vertices(v, 0), vertices(v, 1), vertices(v, 2), 1);
        out.emplace_back((q.x() + framing.radius) * scale, (framing.radius - q.y()) * scale);
    }
    return out;
}

/// What the front view at t = 1 shows between the lips and on them.
struct MouthFigures {
    double open_grey = 0, lips_grey = 0;  ///< mean grey inside the opening, on the lips
    double ratio = 0;                     ///< the opening's detail: gradient energy across / along
    double open_detail = 0;               ///< mean squared detail gradient inside the opening
    double lips_detail = 0;               ///< the same on the lips
    int open_pixels = 0;
};

/// The opening is the polygon of the lips' inner edge (the mouth slit's loop), 6 pixels in
/// from it (the blur's reach: the lips' edge is a shape, not a streak); the lips lie between it
/// and the outer lip landmarks. Streaks are detail that runs one way: the structure tensor of
/// the luminance less its Gaussian blur (sigma 2 pixels), summed over the region; its
/// eigenvalues are the gradient energy across and along the main direction.
MouthFigures measure_open_mouth(const io::Scene& scene) {
    const int size = 512;
    pipeline::FrameEngine engine(scene);
    render::RenderOptions options;
    options.width = options.height = size;
    render::Renderer renderer(options);
    engine.set_topology(renderer);
    pipeline::Frame frame;
    engine.frame(1.0f, frame);
    Image picture;
    engine.render(renderer, frame, render::front_view, picture);

    pipeline::Resources& resources = test::pipeline_resources();
    const std::vector<int>& loop = resources.parts_layout()->mouth.loop;
    std::vector<int> outer_rows;
    const model::LandmarkMapping& mapping = resources.face_model().landmarks;
    for (int ibug_number = 49; ibug_number <= 60; ++ibug_number)
        for (std::size_t k = 0; k < mapping.landmark.size(); ++k)
            if (mapping.landmark[k] == ibug_number - 1)
                outer_rows.push_back(mapping.vertex[k]);
    const auto inner = projected(frame.vertices, loop, render::front_view, scene.framing, size);
    const auto outer =
        projected(frame.vertices, outer_rows, render::front_view, scene.framing, size);
    const MatrixX3i drawn = io::drawn_triangles(scene);
    const std::vector<MeshPart> parts = io::drawn_parts(scene);
    const std::vector<int> ids =
        id_buffer(frame.vertices, drawn, render::front_view, scene.framing, size);
    // With a mouth part, the pixels whose 13 x 13 neighbourhood is all cavity wall: what
    // replaced the flat cap there (the teeth and the tongue are shapes whose edges are not
    // streaks).
    const MeshPart* wall = nullptr;
    for (const MeshPart& p : parts)
        if (p.name == "mouth")
            wall = &p;
    const auto measured = [&](int x, int y) {
        if (!wall)
            return true;
        for (int dy = -6; dy <= 6; ++dy) {
            for (int dx = -6; dx <= 6; ++dx) {
                const int xx = std::clamp(x + dx, 0, size - 1),
                          yy = std::clamp(y + dy, 0, size - 1);
                const int f = ids[std::size_t(yy) * size + xx];
                if (f < wall->first_triangle || f >= wall->first_triangle + wall->triangle_count)
                    return false;
            }
        }
        return true;
    };
    std::vector<double> luminance(std::size_t(size) * size), blurred(luminance.size()),
        across(luminance.size());
    for (std::size_t i = 0; i < luminance.size(); ++i)
        luminance[i] = grey(&picture.pixels[3 * i]);
    std::vector<double> kernel;
    for (int k = -6; k <= 6; ++k)
        kernel.push_back(std::exp(-k * k / 8.0));
    const auto blur = [&](const std::vector<double>& in, std::vector<double>& out, int dx, int dy) {
        for (int y = 0; y < size; ++y) {
            for (int x = 0; x < size; ++x) {
                double sum = 0, weight = 0;
                for (int k = -6; k <= 6; ++k) {
                    const int xx = x + k * dx, yy = y + k * dy;
                    if (xx >= 0 && yy >= 0 && xx < size && yy < size) {
                        sum += kernel[std::size_t(k + 6)] * in[std::size_t(yy) * size + xx];
                        weight += kernel[std::size_t(k + 6)];
                    }
                }
                out[std::size_t(y) * size + x] = sum / weight;
            }
        }
    };
    blur(luminance, across, 1, 0);
    blur(across, blurred, 0, 1);
    const auto detail = [&](int x, int y) {
        const std::size_t i = std::size_t(y) * size + x;
        return luminance[i] - blurred[i];
    };
    MouthFigures m;
    Eigen::Matrix2d tensor = Eigen::Matrix2d::Zero();
    int lips_pixels = 0;
    for (int y = 1; y + 1 < size; ++y) {
        for (int x = 1; x + 1 < size; ++x) {
            const Eigen::Vector2f p(float(x) + 0.5f, float(y) + 0.5f);
            const float d = polygon_signed_distance(p, inner);
            const double gx = 0.5 * (detail(x + 1, y) - detail(x - 1, y));
            const double gy = 0.5 * (detail(x, y + 1) - detail(x, y - 1));
            const double value = luminance[std::size_t(y) * size + x];
            if (d > 6 && measured(x, y)) {
                m.open_grey += value;
                m.open_detail += gx * gx + gy * gy;
                tensor += Eigen::Matrix2d{{gx * gx, gx * gy}, {gx * gy, gy * gy}};
                ++m.open_pixels;
            } else if (d < -2 && polygon_signed_distance(p, outer) > 2) {
                m.lips_grey += value;
                m.lips_detail += gx * gx + gy * gy;
                ++lips_pixels;
            }
        }
    }
    const Eigen::Vector2d energy =
        Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d>(tensor).eigenvalues();
    m.ratio = energy(1) / std::max(energy(0), 1e-12);
    m.open_grey /= std::max(m.open_pixels, 1);
    m.open_detail /= std::max(m.open_pixels, 1);
    m.lips_grey /= std::max(lips_pixels, 1);
    m.lips_detail /= std::max(lips_pixels, 1);
    return m;
}

TEST(FaceParts, TheOpenMouthIsDarkAndWithoutStreaks) {
    FACETWEEN_REQUIRE_DATA(test::faces_dir() / "pairs" / "yale_s01_surprised.gif");
    pipeline::PrepareOptions cap;
    cap.mouth = false;
    const MouthFigures now =
        measure_open_mouth(prepare_pair("yale_s01_normal.gif", "yale_s01_surprised.gif").scene);
    const MouthFigures before = measure_open_mouth(
        prepare_pair("yale_s01_normal.gif", "yale_s01_surprised.gif", cap).scene);
    for (const auto& [name, m] : {std::pair{"mouth", now}, std::pair{"flat cap", before}})
        std::printf(
            "open mouth at t = 1, %s: %d pixels, grey %.1f (lips %.1f), detail %.2f "
            "(lips %.2f), across / along %.2f\n",
            name, m.open_pixels, m.open_grey, m.lips_grey, m.open_detail, m.lips_detail, m.ratio);
    ASSERT_GT(now.open_pixels, 100) << "the mouth at t = 1 is open";
    EXPECT_LT(now.open_grey, now.lips_grey);
    // No streaks: the detail has no main direction, or there is next to none of it (a quarter of
    // the lips' at most: the cavity's walls are dark and smooth, and a direction of their faint
    // shading is no streak; the flat cap had 4 times the lips' detail, across / along 13).
    EXPECT_TRUE(now.ratio <= 2.0 || now.open_detail <= 0.25 * now.lips_detail)
        << "across / along " << now.ratio << ", detail " << now.open_detail;
}

class LondonSmiles : public testing::TestWithParam<const char*> {};

TEST_P(LondonSmiles, TeethStayInTheCavityAndBehindTheLips) {
    const std::string id = GetParam();
    FACETWEEN_REQUIRE_DATA(test::faces_dir() / "pairs" / ("london_" + id + "_smile.jpg"));
    const pipeline::PairResult pair =
        prepare_pair("london_" + id + "_neutral.jpg", "london_" + id + "_smile.jpg");
    const io::Scene& scene = pair.scene;
    const io::ScenePart& cavity = scene_part(scene, "mouth");
    const std::size_t loop = test::pipeline_resources().parts_layout()->mouth.loop.size();
    const Eigen::Index skin_triangles = scene.parts.front().first_triangle;
    for (int k = 0; k <= 10; ++k) {
        const float t = float(k) / 10;
        SCOPED_TRACE(t);
        const MatrixX3f v = vertices_at(scene, t);
        // The cavity closed at the lips by a fan over its first ring.
        std::vector<Eigen::Vector3i> closed;
        for (Eigen::Index f = 0; f < cavity.triangle_count; ++f)
            closed.push_back(scene.triangles.row(cavity.first_triangle + f).transpose());
        MatrixX3f with_centre(v.rows() + 1, 3);
        with_centre << v, Eigen::RowVector3f::Zero();
        for (std::size_t i = 0; i < loop; ++i)
            with_centre.row(v.rows()) += v.row(cavity.first_vertex + Eigen::Index(i)) / float(loop);
        for (std::size_t i = 0; i < loop; ++i)
            closed.emplace_back(int(cavity.first_vertex + Eigen::Index(i)),
                                int(cavity.first_vertex + Eigen::Index((i + 1) % loop)),
                                int(v.rows()));
        int outside = 0, in_front = 0, teeth = 0;
        Vec3 first_outside = Vec3::Zero();
        for (const char* name : {"teeth_upper", "teeth_lower"}) {
            const io::ScenePart& part = scene_part(scene, name);
            for (Eigen::Index i = 0; i < part.vertex_count; ++i) {
                const Vec3 p = v.row(part.first_vertex + i).transpose();
                const bool out_of_cavity = !inside_mesh(p, with_centre, closed);
                if (out_of_cavity && outside == 0)
                    first_outside = p;
                outside += out_of_cavity ? 1 : 0;
                in_front += skin_behind(p, v, scene.triangles, skin_triangles) ? 1 : 0;
                ++teeth;
            }
        }
        EXPECT_EQ(outside, 0) << "of " << teeth
                              << " teeth vertices outside the cavity, the first at "
                              << first_outside.transpose();
        EXPECT_EQ(in_front, 0) << "of " << teeth << " teeth vertices in front of the skin";
    }
}

INSTANTIATE_TEST_SUITE_P(Pairs, LondonSmiles,
                         testing::Values("001", "005", "006", "021", "025", "042"));

}  // namespace
}  // namespace facetween
