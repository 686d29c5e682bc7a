// `facetween view` under a virtual X server: the screenshot matches the offscreen renderer's
// frame at the same t, and without a display the viewer exits 1 with one clear line.

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "facetween/animate/mesh_morph.hpp"
#include "facetween/core/error.hpp"
#include "facetween/io/image_io.hpp"
#include "facetween/io/scene.hpp"
#include "facetween/morph/texture_morph.hpp"
#include "facetween/pipeline/frame_engine.hpp"
#include "facetween/render/renderer.hpp"
#include "test_support.hpp"

namespace facetween {
namespace {
namespace fs = std::filesystem;

/// One small `facetween morph` of the webcam_C pair, shared by the tests of this program.
class ViewerTest : public ::testing::Test {
protected:
    static void SetUpTestSuite() {
        const fs::path a = test::faces_dir() / "pairs/webcam_C_neutral.jpg";
        const fs::path b = test::faces_dir() / "pairs/webcam_C_smile.jpg";
        if (!fs::exists(a) || !fs::exists(b))
            return;
        dir_ = new test::TempDir;
        const auto r =
            test::run_cli({"morph", a.string(), b.string(), "-o", (dir_->path() / "out").string(),
                           "--frames", "3", "--size", "256", "--texture-size", "512", "--no-gif",
                           "--no-glb", "--no-video", "--no-meshes", "-q"});
        morph_exit_code_ = r.exit_code;
        morph_err_ = r.err;
    }
    static void TearDownTestSuite() {
        delete dir_;
        dir_ = nullptr;
    }
    void SetUp() override {
        FACETWEEN_REQUIRE_DATA(test::faces_dir() / "pairs/webcam_C_neutral.jpg");
        ASSERT_NE(dir_, nullptr);
        ASSERT_EQ(morph_exit_code_, 0) << morph_err_;
    }
    static fs::path out() { return dir_->path() / "out"; }

    static inline test::TempDir* dir_ = nullptr;
    static inline int morph_exit_code_ = -1;
    static inline std::string morph_err_;
};

std::string quoted(const fs::path& path) {
    std::string q = "'";
    for (const char c : path.string())
        q += c == '\'' ? std::string("'\\''") : std::string(1, c);
    return q + "'";
}

bool have_xvfb_run() {
    return std::system("command -v xvfb-run > /dev/null 2>&1") == 0;
}

/// Skips the test without xvfb-run (fails it under CI=true).
#define REQUIRE_XVFB_RUN()                                     \
    do {                                                       \
        if (!have_xvfb_run()) {                                \
            if (test::in_ci())                                 \
                FAIL() << "xvfb-run is missing under CI=true"; \
            GTEST_SKIP() << "xvfb-run is not installed";       \
        }                                                      \
    } while (0)

/// The offscreen renderer's front view of the scene at t, as `morph` renders it.
Image offscreen_frame(const io::Scene& scene, float t, int size) {
    const morph::TextureMorph texture_morph(scene.texture_a, scene.texture_b, scene.uv_landmarks_a,
                                            scene.uv_landmarks_b);
    const animate::MeshMorph mesh_morph(scene.a, scene.b, scene.triangles);
    MatrixX3f vertices(scene.a.rows(), 3), normals(scene.a.rows(), 3);
    mesh_morph.evaluate(t, vertices, normals);
    Image texture(scene.texture_a.width, scene.texture_a.height, 3);
    texture_morph.frame(t, texture);
    render::RenderOptions options;
    options.width = options.height = size;
    render::Renderer renderer(options);
    // Drawn as `morph` and the viewer draw it: with the mouth cap.
    MatrixX3i drawn(scene.triangles.rows() + scene.mouth_cap.rows(), 3);
    drawn << scene.triangles, scene.mouth_cap;
    renderer.set_topology(drawn, scene.uvs);
    renderer.set_texture(texture);
    Image frame;
    renderer.render(vertices, normals, render::front_view, scene.framing, frame);
    return frame;
}

/// The same through the frame engine with relit or studio shading (the albedos, the lights).
Image offscreen_lit_frame(const io::Scene& scene, float t, int size, render::Shading shading) {
    const pipeline::FrameEngine engine(scene, 0, {}, shading);
    render::RenderOptions options;
    options.width = options.height = size;
    options.shading = shading;
    render::Renderer renderer(options);
    engine.set_topology(renderer);
    pipeline::Frame frame;
    engine.frame(t, frame);
    Image out;
    engine.render(renderer, frame, render::front_view, out);
    return out;
}

TEST_F(ViewerTest, SceneHoldsBothEndsOfTheMorph) {
    const io::Scene scene = io::read_scene(out() / "viewer");
    // The model's vertices, then the parts', which travel with the scene.
    ASSERT_EQ(scene.parts.size(), 8u);
    EXPECT_EQ(scene.parts.front().first_vertex, 3448);
    EXPECT_EQ(scene.parts.back().name, "tongue");
    EXPECT_GT(scene.parts.back().patch.width, 0.05f);
    EXPECT_EQ(scene.b.rows(), scene.a.rows());
    EXPECT_EQ(scene.uvs.rows(), scene.a.rows());
    EXPECT_GT(scene.triangles.rows(), 6000);
    // The cap over the mouth slit travels with the scene, so the viewer closes the lips too.
    EXPECT_GT(scene.mouth_cap.rows(), 4);
    EXPECT_EQ(scene.texture_a.width, 512);
    EXPECT_EQ(scene.uv_landmarks_a.size(), 68u);
    // A smile against a neutral face: the meshes differ, but by a fraction of the face's size.
    const float moved = (scene.a - scene.b).rowwise().norm().maxCoeff();
    EXPECT_GT(moved, 0.005f * scene.framing.radius);
    EXPECT_LT(moved, 0.5f * scene.framing.radius);
}

/// The window's picture against the offscreen renderer's, for each shading.
void expect_screenshot_matches(const fs::path& out, const char* shading) {
    SCOPED_TRACE(shading);
    const char* cli = std::getenv("FACETWEEN_CLI");
    ASSERT_NE(cli, nullptr);
    test::TempDir shots;
    const fs::path shot = shots / "shot.png";
    const std::string command = "xvfb-run -a -s '-screen 0 640x480x24' " + quoted(cli) + " view " +
                                quoted(out) + " --t 0.5 --size 256x256 --shading " + shading +
                                " --screenshot " + quoted(shot) + " > " +
                                quoted(shots / "log.txt") + " 2>&1";
    ASSERT_EQ(std::system(command.c_str()), 0) << test::read_bytes(shots / "log.txt");
    const Image window = io::load_image(shot);
    ASSERT_EQ(window.width, 256);
    ASSERT_EQ(window.height, 256);

    const io::Scene scene = io::read_scene(out / "viewer");
    const render::Shading mode = render::parse_shading(shading);
    const Image offscreen = mode == render::Shading::photo
                                ? offscreen_frame(scene, 0.5f, 256)
                                : offscreen_lit_frame(scene, 0.5f, 256, mode);
    ASSERT_EQ(offscreen.pixels.size(), window.pixels.size());
    double difference = 0;
    std::size_t face = 0;
    for (std::size_t i = 0; i < window.pixels.size(); i += 3) {
        for (int c = 0; c < 3; ++c)
            difference += std::abs(int(window.pixels[i + c]) - int(offscreen.pixels[i + c]));
        // The background is (240, 240, 240); the face is darker.
        if (window.pixels[i] + window.pixels[i + 1] + window.pixels[i + 2] < 3 * 225)
            ++face;
    }
    const double mean = difference / double(window.pixels.size());
    std::printf("%s: mean absolute difference: %.3f grey levels\n", shading, mean);
    // Both are llvmpipe with 4 samples and the same camera: only rounding and the order of the
    // rows (the offscreen renderer draws upside down) may differ.
    EXPECT_LT(mean, 3.0) << "mean absolute difference in grey levels";
    const double face_fraction = double(face) / double(window.width * window.height);
    EXPECT_GT(face_fraction, 0.2) << "the face should fill a good part of the picture";
}

TEST_F(ViewerTest, ScreenshotMatchesTheOffscreenRenderer) {
    REQUIRE_XVFB_RUN();
    for (const char* shading : {"photo", "relit", "studio"})
        expect_screenshot_matches(out(), shading);
}

TEST_F(ViewerTest, ViewOfTwoPhotosRunsInMemoryAndWritesNothing) {
    REQUIRE_XVFB_RUN();
    const char* cli = std::getenv("FACETWEEN_CLI");
    ASSERT_NE(cli, nullptr);
    test::TempDir shots, temporary;
    const fs::path shot = shots / "shot.png";
    const fs::path a = test::faces_dir() / "pairs/webcam_C_neutral.jpg";
    const fs::path b = test::faces_dir() / "pairs/webcam_C_smile.jpg";
    // The temporary folder of facetween alone (xvfb-run keeps its own files in TMPDIR).
    const std::string command =
        "xvfb-run -a -s '-screen 0 640x480x24' env TMPDIR=" + quoted(temporary.path()) + " " +
        quoted(cli) + " view " + quoted(a) + " " + quoted(b) +
        " --t 1 --size 128x128 --screenshot " + quoted(shot) + " > " + quoted(shots / "log.txt") +
        " 2>&1";
    ASSERT_EQ(std::system(command.c_str()), 0) << test::read_bytes(shots / "log.txt");
    const Image window = io::load_image(shot);
    EXPECT_EQ(window.width, 128);
    std::size_t face = 0;
    for (std::size_t i = 0; i < window.pixels.size(); i += 3)
        face += window.pixels[i] + window.pixels[i + 1] + window.pixels[i + 2] < 3 * 225;
    EXPECT_GT(double(face) / double(128 * 128), 0.2) << "the face is drawn";
    EXPECT_TRUE(fs::is_empty(temporary.path())) << "nothing was written to the temporary folder";
    EXPECT_EQ(test::listing(shots.path()), (std::vector<std::string>{"log.txt", "shot.png"}));
}

TEST_F(ViewerTest, ThePhotoViewShowsTheFaceInThePhoto) {
    REQUIRE_XVFB_RUN();
    const char* cli = std::getenv("FACETWEEN_CLI");
    ASSERT_NE(cli, nullptr);
    test::TempDir shots;
    const fs::path a = test::faces_dir() / "pairs/webcam_C_neutral.jpg";
    const fs::path b = test::faces_dir() / "pairs/webcam_C_smile.jpg";
    const Image photo = io::load_image(a);  // 200 x 250: the window's size, so 1:1
    for (const char* t : {"0", "1"}) {
        const fs::path shot = shots / fmt::format("t{}.png", t);
        const std::string command = "xvfb-run -a -s '-screen 0 640x480x24' " + quoted(cli) +
                                    " view " + quoted(a) + " " + quoted(b) + " --view photo --t " +
                                    t + " --size 200x250 --screenshot " + quoted(shot) + " > " +
                                    quoted(shots / "log.txt") + " 2>&1";
        ASSERT_EQ(std::system(command.c_str()), 0) << test::read_bytes(shots / "log.txt");
        const Image window = io::load_image(shot);
        ASSERT_EQ(window.width, 200);
        ASSERT_EQ(window.height, 250);
        // The room is the photo's, bit for bit (a corner far from the face); at t = 1 the face
        // has moved (the smile), at t = 0 it is the photo.
        long corner = 0, face = 0;
        for (int y = 0; y < 250; ++y)
            for (int x = 0; x < 200; ++x)
                for (int c = 0; c < 3; ++c) {
                    const int d = std::abs(int(window.at(x, y)[c]) - int(photo.at(x, y)[c]));
                    (x < 20 && y < 20 ? corner : face) += d;
                }
        EXPECT_EQ(corner, 0) << "t = " << t;
        if (std::string(t) == "1")
            EXPECT_GT(double(face) / (3.0 * 200 * 250), 0.5);
        else
            EXPECT_LT(double(face) / (3.0 * 200 * 250), 0.5);
    }
    // A saved scene holds no photo: exit 2 before any window.
    const auto r = test::run_cli({"view", out().string(), "--view", "photo"});
    EXPECT_EQ(r.exit_code, 2);
    test::expect_one_error_line(r, "--view photo");
}

TEST_F(ViewerTest, NoDisplayExitsOneWithOneLine) {
    const char* display = std::getenv("DISPLAY");
    const std::string saved = display ? display : "";
    unsetenv("DISPLAY");
    const auto r = test::run_cli({"view", out().string()});
    if (!saved.empty())
        setenv("DISPLAY", saved.c_str(), 1);
    EXPECT_EQ(r.exit_code, 1);
    EXPECT_EQ(r.err,
              "facetween: error: no display for the viewer (DISPLAY is not set); use 'facetween "
              "morph' for offscreen output\n");
}

TEST_F(ViewerTest, MissingSceneIsAnInputError) {
    test::TempDir empty;
    EXPECT_THROW(io::read_scene(empty.path()), Error);
    try {
        io::read_scene(empty.path());
    } catch (const Error& e) {
        EXPECT_EQ(e.kind(), ErrorKind::input);
    }
}

}  // namespace
}  // namespace facetween
