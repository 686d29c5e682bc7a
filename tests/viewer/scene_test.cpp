// OUT/viewer/: write_scene and read_scene round-trip, and read_scene refuses damaged folders.

#include <filesystem>
#include <string>

#include <gtest/gtest.h>
#include <Eigen/Geometry>

#include "facetween/core/error.hpp"
#include "facetween/io/scene.hpp"
#include "test_support.hpp"

namespace facetween {
namespace {
namespace fs = std::filesystem;

/// A tetrahedron with a 16 x 16 texture pair and 3 landmarks.
io::Scene small_scene() {
    io::Scene s;
    s.a.resize(4, 3);
    s.a << 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1;
    s.b = s.a * 1.5f;
    s.triangles.resize(4, 3);
    s.triangles << 0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3;
    s.mouth_cap.resize(1, 3);
    s.mouth_cap << 1, 2, 3;
    s.uvs.resize(4, 2);
    s.uvs << 0, 0, 1, 0, 0, 1, 0.5f, 0.5f;
    s.texture_a = Image(16, 16, 3, 10);
    s.texture_b = Image(16, 16, 3, 200);
    s.texture_a.at(3, 5)[1] = 99;
    s.uv_landmarks_a = {{0.1f, 0.2f}, {0.5f, 0.5f}, {0.9f, 0.3f}};
    s.uv_landmarks_b = {{0.2f, 0.2f}, {0.5f, 0.6f}, {0.8f, 0.3f}};
    s.framing = {Eigen::Vector3f(0.5f, 0.25f, -1.0f), 2.5f};
    return s;
}

ErrorKind kind_of_read(const fs::path& dir) {
    try {
        io::read_scene(dir);
    } catch (const Error& e) {
        return e.kind();
    }
    return ErrorKind::internal;  // read without complaint: never expected here
}

TEST(Scene, RoundTrip) {
    test::TempDir dir;
    const io::Scene in = small_scene();
    io::write_scene(dir / "viewer", in);
    const io::Scene out = io::read_scene(dir / "viewer");
    EXPECT_EQ(out.a, in.a);
    EXPECT_EQ(out.b, in.b);
    EXPECT_EQ(out.triangles, in.triangles);
    EXPECT_EQ(out.mouth_cap, in.mouth_cap);
    EXPECT_EQ(out.uvs, in.uvs);
    EXPECT_EQ(out.texture_a.pixels, in.texture_a.pixels);
    EXPECT_EQ(out.texture_b.pixels, in.texture_b.pixels);
    ASSERT_EQ(out.uv_landmarks_b.size(), 3u);
    EXPECT_EQ(out.uv_landmarks_a[2], in.uv_landmarks_a[2]);
    EXPECT_EQ(out.uv_landmarks_b[1], in.uv_landmarks_b[1]);
    EXPECT_EQ(out.framing.center, in.framing.center);
    EXPECT_EQ(out.framing.radius, in.framing.radius);

    // Without a cap there is no mouth_cap.bin, and the scene reads back with an empty one.
    io::Scene uncapped = small_scene();
    uncapped.mouth_cap.resize(0, 3);
    io::write_scene(dir / "uncapped", uncapped);
    EXPECT_FALSE(fs::exists(dir / "uncapped" / "mouth_cap.bin"));
    EXPECT_EQ(io::read_scene(dir / "uncapped").mouth_cap.rows(), 0);
    EXPECT_FALSE(out.has_albedo());
    EXPECT_FALSE(fs::exists(dir / "viewer" / "albedo_a.png"));
}

TEST(Scene, AlbedosAndLightsRoundTripAndAreChecked) {
    test::TempDir dir;
    io::Scene in = small_scene();
    in.albedo_a = Image(16, 16, 3, 60);
    in.albedo_b = Image(16, 16, 3, 70);
    in.lights[0] = ShLight::ambient(0.5f);
    in.lights[1].coefficients(3, 1) = 0.25f;
    in.light_frames[1] = Eigen::AngleAxisf(0.3f, Eigen::Vector3f::UnitY()).toRotationMatrix();
    const fs::path v = dir / "viewer";
    io::write_scene(v, in);
    const io::Scene out = io::read_scene(v);
    ASSERT_TRUE(out.has_albedo());
    EXPECT_EQ(out.albedo_a.pixels, in.albedo_a.pixels);
    EXPECT_EQ(out.albedo_b.pixels, in.albedo_b.pixels);
    EXPECT_TRUE(out.lights[0].coefficients.isApprox(in.lights[0].coefficients));
    EXPECT_EQ(out.lights[1].coefficients(3, 1), 0.25f);
    EXPECT_TRUE(out.light_frames[1].isApprox(in.light_frames[1], 1e-6f));

    fs::remove(v / "albedo_b.png");
    EXPECT_EQ(kind_of_read(v), ErrorKind::input);
    io::write_scene(v, in);
    const std::string json = test::read_bytes(v / "scene.json");
    std::string bad = json;
    bad.replace(bad.find("\"frame\""), 7, "\"frame_\"");
    test::write_bytes(v / "scene.json", bad);
    EXPECT_EQ(kind_of_read(v), ErrorKind::input);
    in.light_frames[0] *= 2;  // not a rotation
    io::write_scene(v, in);
    EXPECT_EQ(kind_of_read(v), ErrorKind::input);
}

TEST(Scene, RefusesDamagedFolders) {
    test::TempDir dir;
    const fs::path v = dir / "viewer";
    io::write_scene(v, small_scene());
    const std::string a = test::read_bytes(v / "a.bin");
    const std::string triangles = test::read_bytes(v / "triangles.bin");
    const std::string cap = test::read_bytes(v / "mouth_cap.bin");
    const std::string json = test::read_bytes(v / "scene.json");

    test::write_bytes(v / "a.bin", a.substr(0, a.size() - 4));  // truncated
    EXPECT_EQ(kind_of_read(v), ErrorKind::input);
    test::write_bytes(v / "a.bin", a);

    std::string bad = triangles;
    bad[0] = '\x07';  // vertex 7 of 4
    test::write_bytes(v / "triangles.bin", bad);
    EXPECT_EQ(kind_of_read(v), ErrorKind::input);
    test::write_bytes(v / "triangles.bin", triangles);

    bad = cap;
    bad[4] = '\x04';  // vertex 4 of 4
    test::write_bytes(v / "mouth_cap.bin", bad);
    EXPECT_EQ(kind_of_read(v), ErrorKind::input);
    fs::remove(v / "mouth_cap.bin");
    EXPECT_EQ(kind_of_read(v), ErrorKind::input);
    test::write_bytes(v / "mouth_cap.bin", cap);

    test::write_bytes(v / "scene.json", "{\"version\": 1, \"vertices\": 4");  // cut short
    EXPECT_EQ(kind_of_read(v), ErrorKind::input);
    test::write_bytes(v / "scene.json", json);

    fs::remove(v / "texture_b.png");
    EXPECT_EQ(kind_of_read(v), ErrorKind::input);
}

TEST(Scene, WriteRefusesInconsistentShapes) {
    test::TempDir dir;
    io::Scene s = small_scene();
    s.b.conservativeResize(3, 3);
    EXPECT_THROW(io::write_scene(dir / "viewer", s), Error);
}

}  // namespace
}  // namespace facetween
