#include "facetween/render/renderer.hpp"

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <numbers>
#include <string>
#include <thread>

#include <gtest/gtest.h>
#include <Eigen/Geometry>

#include "facetween/core/error.hpp"
#include "facetween/core/normals.hpp"
#include "test_meshes.hpp"

namespace facetween::render {
namespace {

MatrixX3f normals_of(const Mesh& mesh) {
    MatrixX3f normals;
    compute_vertex_normals(mesh.vertices, mesh.triangles, normals);
    return normals;
}

/// A texture of four flat quadrants: red top-left, green top-right, blue bottom-left, yellow
/// bottom-right (rows top first, as Image stores them).
Image quadrant_texture(int size) {
    Image image(size, size, 3);
    for (int y = 0; y < size; ++y) {
        for (int x = 0; x < size; ++x) {
            const bool right = x >= size / 2, bottom = y >= size / 2;
            std::uint8_t* p = image.at(x, y);
            p[0] = (!bottom && !right) || (bottom && right) ? 255 : 0;
            p[1] = (right) ? 255 : 0;
            p[2] = (bottom && !right) ? 255 : 0;
        }
    }
    return image;
}

int brightness(const Image& image, int x, int y) {
    const std::uint8_t* p = image.at(x, y);
    return p[0] + p[1] + p[2];
}

void expect_colour(const Image& image, int x, int y, int r, int g, int b, int tolerance = 3) {
    const std::uint8_t* p = image.at(x, y);
    EXPECT_NEAR(p[0], r, tolerance) << "red at " << x << ", " << y;
    EXPECT_NEAR(p[1], g, tolerance) << "green at " << x << ", " << y;
    EXPECT_NEAR(p[2], b, tolerance) << "blue at " << x << ", " << y;
}

RenderOptions flat_options(int size) {
    RenderOptions o;
    o.width = size;
    o.height = size;
    o.ambient = 0.0f;
    o.diffuse = 1.0f;
    o.specular = 0.0f;
    o.background = {0.0f, 0.0f, 0.0f, 1.0f};
    return o;
}

TEST(Renderer, TexturedQuadShowsTheTextureUprightOnTheBackground) {
    // A quad over [-1, 1]^2 facing the camera, uvs in image convention (v = 0 at the top edge,
    // y = +1): the texture must appear exactly as the image, not flipped either way.
    const Mesh quad = test::jittered_grid(2, 2, 0);
    Renderer renderer(flat_options(128));
    renderer.set_topology(quad.triangles, quad.uvs);
    renderer.set_texture(quadrant_texture(64));
    Image frame;
    renderer.render(quad.vertices, normals_of(quad), front_view, Framing{{0, 0, 0}, 2.0f}, frame);
    ASSERT_EQ(frame.width, 128);
    ASSERT_EQ(frame.height, 128);
    ASSERT_EQ(frame.channels, 3);
    // The quad covers pixels 32 .. 96; the light is frontal, so n.l = 1: texture colours exactly.
    expect_colour(frame, 40, 40, 255, 0, 0);    // top-left
    expect_colour(frame, 88, 40, 0, 255, 0);    // top-right
    expect_colour(frame, 40, 88, 0, 0, 255);    // bottom-left
    expect_colour(frame, 88, 88, 255, 255, 0);  // bottom-right
    for (const auto& [x, y] : {std::pair{5, 5}, {122, 5}, {5, 122}, {122, 122}, {64, 20}}) {
        expect_colour(frame, x, y, 0, 0, 0, 0);
    }
}

TEST(Renderer, SphereIsBrighterTowardsTheLight) {
    const Mesh sphere = test::uv_sphere(1.0f, 32, 64);
    const MatrixX3f normals = normals_of(sphere);
    const Framing framing = frame_meshes({&sphere.vertices});
    RenderOptions o = flat_options(96);
    o.ambient = 0.1f;
    o.diffuse = 0.8f;
    {
        Renderer renderer(o);  // untextured: white
        renderer.set_topology(sphere.triangles, sphere.uvs);
        Image frame;
        renderer.render(sphere.vertices, normals, front_view, framing, frame);
        const int centre = brightness(frame, 48, 48);
        EXPECT_NEAR(centre, 3 * 0.9 * 255, 6);
        // Falls off towards the rim, symmetrically.
        EXPECT_GT(centre, brightness(frame, 48 + 30, 48) + 100);
        EXPECT_NEAR(brightness(frame, 48 + 30, 48), brightness(frame, 47 - 30, 48),
                    6);                         // mirror pixel
        EXPECT_EQ(brightness(frame, 2, 2), 0);  // background
    }
    o.light_direction = {1.0f, 0.0f, 1.0f};
    Renderer renderer(o);
    renderer.set_topology(sphere.triangles, sphere.uvs);
    Image frame;
    renderer.render(sphere.vertices, normals, front_view, framing, frame);
    EXPECT_GT(brightness(frame, 48 + 25, 48), brightness(frame, 47 - 25, 48) + 150);
}

TEST(Renderer, SpecularHighlightSitsWhereTheLightReflectsToTheCamera) {
    const Mesh sphere = test::uv_sphere(1.0f, 32, 64);
    RenderOptions o = flat_options(96);
    o.ambient = 0.0f;
    o.diffuse = 0.5f;
    o.specular = 0.5f;
    o.shininess = 40.0f;
    Renderer renderer(o);
    renderer.set_topology(sphere.triangles, sphere.uvs);
    Image frame;
    renderer.render(sphere.vertices, normals_of(sphere), front_view,
                    frame_meshes({&sphere.vertices}), frame);
    // Centre: diffuse 0.5 + highlight 0.5 = white; off-centre the highlight is gone.
    EXPECT_GT(brightness(frame, 48, 48), 3 * 245);
    const int off = brightness(frame, 48 + 20, 48);
    EXPECT_LT(off, 3 * 0.5 * 255);
}

/// A flat grey albedo quad under relit shading: an ambient light of level L gives the albedo's
/// linear colour times L (sRGB in and out), the mix blends photo A's light into B's, and a light
/// from +x in a photo's frame lights the sphere's +x side.
TEST(Renderer, RelitShadesTheAlbedoWithEachPhotosLight) {
    const Mesh quad = test::jittered_grid(2, 2, 0);
    RenderOptions o = flat_options(64);
    o.shading = Shading::relit;
    Renderer renderer(o);
    renderer.set_topology(quad.triangles, quad.uvs);
    renderer.set_texture(Image(8, 8, 3, 180));
    PhotoLights lights;
    lights.lights = {ShLight::ambient(0.5f), ShLight::ambient(0.25f)};
    Image frame;
    const Framing framing{{0, 0, 0}, 2.0f};
    EXPECT_THROW(renderer.render(quad.vertices, normals_of(quad), front_view, framing, frame),
                 Error);
    renderer.render(quad.vertices, normals_of(quad), front_view, framing, frame, &lights);
    const int half = linear_to_srgb(srgb_to_linear(180) * 0.5f);
    expect_colour(frame, 32, 32, half, half, half, 2);
    lights.mix = 1;
    renderer.render(quad.vertices, normals_of(quad), front_view, framing, frame, &lights);
    const int quarter = linear_to_srgb(srgb_to_linear(180) * 0.25f);
    expect_colour(frame, 32, 32, quarter, quarter, quarter, 2);

    const Mesh sphere = test::uv_sphere(1.0f, 32, 64);
    Renderer round(o);
    round.set_topology(sphere.triangles, sphere.uvs);
    round.set_texture(Image(8, 8, 3, 200));
    PhotoLights side;
    side.lights[0].coefficients.row(0).setConstant(0.5f / 0.282095f);
    side.lights[0].coefficients.row(3).setConstant(0.8f / 0.488603f);  // x: from +x
    // Photo A's camera turned the head 90 degrees: its +x is the model's +z.
    side.frames[0] = Eigen::AngleAxisf(std::numbers::pi_v<float> / 2, Eigen::Vector3f::UnitY())
                         .toRotationMatrix();
    round.render(sphere.vertices, normals_of(sphere), front_view, frame_meshes({&sphere.vertices}),
                 frame, &side);
    // Seen from the front (+z), the centre is lit (model +z is photo A's +x); left and right
    // rims alike.
    EXPECT_GT(brightness(frame, 32, 32), brightness(frame, 32, 6) + 60);
    EXPECT_NEAR(brightness(frame, 6, 32), brightness(frame, 57, 32), 12);
}

TEST(Renderer, StudioShadingLightsTheAlbedoFromTheKeyLight) {
    const Mesh sphere = test::uv_sphere(1.0f, 32, 64);
    RenderOptions o = flat_options(96);
    o.shading = Shading::studio;
    o.light_direction = {-1.0f, 0.3f, 1.0f};
    Renderer renderer(o);
    renderer.set_topology(sphere.triangles, sphere.uvs);
    renderer.set_texture(Image(8, 8, 3, 190));
    Image frame;
    renderer.render(sphere.vertices, normals_of(sphere), front_view,
                    frame_meshes({&sphere.vertices}), frame);
    // Brighter towards the key light (-x), never black on the far side (fill and sky).
    EXPECT_GT(brightness(frame, 48 - 25, 48), brightness(frame, 48 + 25, 48) + 90);
    EXPECT_GT(brightness(frame, 48 + 30, 48), 3 * 20);
    EXPECT_EQ(parse_shading("studio"), Shading::studio);
    EXPECT_STREQ(shading_name(Shading::relit), "relit");
    EXPECT_THROW(parse_shading("flat"), Error);
}

TEST(Renderer, SideViewSeesThePlusXHalf) {
    // Left half of the texture red (u < 0.5: the -x side), right half blue (+x side).
    const Mesh sphere = test::uv_sphere(1.0f, 24, 48);
    Image texture(64, 32, 3);
    for (int y = 0; y < 32; ++y) {
        for (int x = 0; x < 64; ++x)
            texture.at(x, y)[x < 32 ? 0 : 2] = 255;
    }
    Renderer renderer(flat_options(96));
    renderer.set_topology(sphere.triangles, sphere.uvs);
    renderer.set_texture(texture);
    const MatrixX3f normals = normals_of(sphere);
    const Framing framing = frame_meshes({&sphere.vertices});
    const auto count = [&](const View& view) {
        Image frame;
        renderer.render(sphere.vertices, normals, view, framing, frame);
        int red = 0, blue = 0;
        for (int y = 0; y < frame.height; ++y) {
            for (int x = 0; x < frame.width; ++x) {
                red += frame.at(x, y)[0] > 40 && frame.at(x, y)[2] < 20;
                blue += frame.at(x, y)[2] > 40 && frame.at(x, y)[0] < 20;
            }
        }
        return std::pair{red, blue};
    };
    const auto [front_red, front_blue] = count(front_view);
    EXPECT_NEAR(front_red, front_blue, 0.05 * (front_red + front_blue));
    const auto [side_red, side_blue] = count(side_view);
    EXPECT_GT(side_blue, 3 * side_red);  // 60 degrees: 5/6 of the visible disc is +x
    const auto [other_red, other_blue] = count(View{-60, 0});
    EXPECT_GT(other_red, 3 * other_blue);
}

TEST(Renderer, NearerSurfaceHidesTheFartherOneInEitherDrawOrder) {
    // Two quads, both filling the centre: one at z = +0.5 (red), one at z = -0.5 (green).
    Mesh near_quad = test::jittered_grid(2, 2, 0);
    Mesh both;
    both.vertices.resize(8, 3);
    both.uvs.resize(8, 2);
    both.vertices.topRows(4) = near_quad.vertices;
    both.vertices.bottomRows(4) = near_quad.vertices;
    both.vertices.topRows(4).col(2).setConstant(0.5f);
    both.vertices.bottomRows(4).col(2).setConstant(-0.5f);
    both.uvs.topRows(4).setConstant(0.25f);     // red texel
    both.uvs.bottomRows(4).setConstant(0.75f);  // green texel (right column, bottom row)
    Image texture(2, 2, 3);
    texture.at(0, 0)[0] = 255;
    texture.at(1, 1)[1] = 255;
    const MatrixX3f normals = MatrixX3f::Zero(8, 3).rowwise() + Eigen::RowVector3f(0, 0, 1);
    RenderOptions o = flat_options(64);
    o.mipmaps = false;
    Renderer renderer(o);
    renderer.set_texture(texture);
    for (const bool near_first : {true, false}) {
        MatrixX3i triangles(4, 3);
        const MatrixX3i far_tris = near_quad.triangles.array() + 4;
        triangles.topRows(2) = near_first ? near_quad.triangles : far_tris;
        triangles.bottomRows(2) = near_first ? far_tris : near_quad.triangles;
        renderer.set_topology(triangles, both.uvs);
        Image frame;
        renderer.render(both.vertices, normals, front_view, Framing{{0, 0, 0}, 2.0f}, frame);
        expect_colour(frame, 32, 32, 255, 0, 0);
    }
}

TEST(Renderer, TransparentFramesHaveAlphaOnlyOnTheFace) {
    const Mesh sphere = test::uv_sphere(1.0f, 16, 32);
    RenderOptions o = flat_options(64);
    o.transparent = true;
    Renderer renderer(o);
    renderer.set_topology(sphere.triangles, sphere.uvs);
    Image frame;
    renderer.render(sphere.vertices, normals_of(sphere), front_view,
                    frame_meshes({&sphere.vertices}), frame);
    ASSERT_EQ(frame.channels, 4);
    EXPECT_EQ(frame.at(1, 1)[3], 0);
    EXPECT_EQ(frame.at(32, 32)[3], 255);
    EXPECT_GT(frame.at(32, 32)[0], 240);  // straight alpha: full white, not dimmed
}

/// Number of pixels on the rim of a disc that are neither background nor fully lit.
int partial_pixels(int samples) {
    const Mesh sphere = test::uv_sphere(1.0f, 32, 64);
    RenderOptions o = flat_options(96);
    o.ambient = 1.0f;
    o.diffuse = 0.0f;  // flat white disc on black
    o.samples = samples;
    Renderer renderer(o);
    renderer.set_topology(sphere.triangles, sphere.uvs);
    Image frame;
    renderer.render(sphere.vertices, normals_of(sphere), front_view,
                    frame_meshes({&sphere.vertices}), frame);
    int partial = 0;
    for (std::size_t i = 0; i < frame.pixels.size(); i += 3) {
        partial += frame.pixels[i] > 10 && frame.pixels[i] < 245;
    }
    return partial;
}

TEST(Renderer, MultisamplingSmoothsEdges) {
    EXPECT_EQ(partial_pixels(1), 0);
    EXPECT_GT(partial_pixels(4), 100);  // the rim of a 91-pixel disc is ~285 pixels around
}

TEST(Renderer, ReusesTheCallersBufferAndChecksInputs) {
    const Mesh sphere = test::uv_sphere(1.0f, 8, 16);
    Renderer renderer(flat_options(32));
    EXPECT_NE(std::string(renderer.gl_renderer()), "");
    const std::string platform = renderer.egl_platform();
    EXPECT_TRUE(platform == "surfaceless" || platform == "device" || platform == "default")
        << platform;
    renderer.set_topology(sphere.triangles, sphere.uvs);
    const MatrixX3f normals = normals_of(sphere);
    const Framing framing = frame_meshes({&sphere.vertices});
    Image frame(32, 32, 3);
    const std::uint8_t* buffer = frame.pixels.data();
    renderer.render(sphere.vertices, normals, front_view, framing, frame);
    EXPECT_EQ(frame.pixels.data(), buffer);
    EXPECT_THROW(renderer.render(sphere.vertices.topRows(5), normals, front_view, framing, frame),
                 Error);
    EXPECT_THROW(renderer.set_texture(Image(4, 4, 2)), Error);
    EXPECT_THROW(renderer.set_texture(Image()), Error);
    MatrixX3i bad = sphere.triangles;
    bad(3, 1) = static_cast<int>(sphere.vertex_count());
    EXPECT_THROW(renderer.set_topology(bad, sphere.uvs), Error);
    RenderOptions wrong;
    wrong.samples = 99;
    EXPECT_THROW(Renderer{wrong}, Error);
}

/// Sets an environment variable for the scope of one test.
class ScopedEnv {
public:
    ScopedEnv(const char* name, const char* value) : name_(name) {
        if (const char* old = std::getenv(name))
            old_ = old;
        ::setenv(name, value, 1);
    }
    ~ScopedEnv() {
        if (old_.empty())
            ::unsetenv(name_);
        else
            ::setenv(name_, old_.c_str(), 1);
    }

private:
    const char* name_;
    std::string old_;
};

TEST(Renderer, NoEglPlatformIsAnErrorNotACrash) {
    ScopedEnv env("FACETWEEN_EGL_PLATFORM", "none");
    try {
        Renderer renderer;
        FAIL() << "a renderer was made with no EGL platform";
    } catch (const Error& e) {
        EXPECT_EQ(e.kind(), ErrorKind::internal);
        EXPECT_EQ(e.exit_code(), 1);
        const std::string message = e.what();
        EXPECT_NE(message.find("EGL"), std::string::npos) << message;
        EXPECT_EQ(message.find('\n'), std::string::npos) << message;
    }
}

TEST(Renderer, AnExplicitPlatformListIsFollowed) {
    ScopedEnv env("FACETWEEN_EGL_PLATFORM", "default,surfaceless");
    // No X or Wayland display here is fine: the default display fails, surfaceless is next.
    const Renderer renderer(flat_options(8));
    const std::string platform = renderer.egl_platform();
    EXPECT_TRUE(platform == "surfaceless" || platform == "default") << platform;
}

TEST(Renderer, UnknownEglPlatformNameIsAUsageError) {
    ScopedEnv env("FACETWEEN_EGL_PLATFORM", "surfaceless,wayland");
    try {
        Renderer renderer;
        FAIL() << "accepted an unknown platform name";
    } catch (const Error& e) {
        EXPECT_EQ(e.kind(), ErrorKind::usage);
        EXPECT_NE(std::string(e.what()).find("wayland"), std::string::npos) << e.what();
    }
}

TEST(Renderer, SeveralRenderersLiveSideBySide) {
    const Mesh quad = test::jittered_grid(2, 2, 0);
    const MatrixX3f normals = normals_of(quad);
    Renderer first(flat_options(32));
    Image frame_a, frame_b;
    {
        Renderer second(flat_options(32));
        second.set_topology(quad.triangles, quad.uvs);
        second.render(quad.vertices, normals, front_view, Framing{{0, 0, 0}, 2.0f}, frame_b);
    }
    first.set_topology(quad.triangles, quad.uvs);
    first.render(quad.vertices, normals, front_view, Framing{{0, 0, 0}, 2.0f}, frame_a);
    EXPECT_EQ(frame_a.pixels, frame_b.pixels);
    EXPECT_EQ(brightness(frame_a, 16, 16), 3 * 255);
}

/// How many threads of this process carry each name (/proc/self/task/*/comm).
std::map<std::string, int> thread_names() {
    std::map<std::string, int> names;
    for (const auto& task : std::filesystem::directory_iterator("/proc/self/task")) {
        std::string name;
        std::getline(std::ifstream(task.path() / "comm"), name);
        ++names[name];
    }
    return names;
}

TEST(Renderer, RejectedDisplaysLeaveNoDriverThreadsBehind) {
    // With the default order llvmpipe is found through the surfaceless platform and again
    // through the EGL device; the second display is tried and rejected, and must not keep a
    // second set of llvmpipe's rasteriser threads ("llvmpipe-0", ...) running.
    const Renderer renderer(flat_options(8));
    if (std::string(renderer.gl_renderer()).find("llvmpipe") == std::string::npos)
        GTEST_SKIP() << "renders on " << renderer.gl_renderer() << ", not llvmpipe";
    const Renderer another(flat_options(8));
    const auto names = thread_names();
    ASSERT_TRUE(names.count("llvmpipe-0")) << "no llvmpipe rasteriser thread found";
    for (const auto& [name, count] : names) {
        if (name.rfind("llvmpipe-", 0) == 0) {
            EXPECT_EQ(count, 1) << name << ": one set of rasteriser threads per display in use";
        }
    }
}

TEST(Renderer, RendersFromAnotherThreadThanTheOneThatMadeIt) {
    const Mesh quad = test::jittered_grid(2, 2, 0);
    const MatrixX3f normals = normals_of(quad);
    Renderer renderer(flat_options(32));
    renderer.set_topology(quad.triangles, quad.uvs);
    Image here, there;
    renderer.render(quad.vertices, normals, front_view, Framing{{0, 0, 0}, 2.0f}, here);
    std::string error;
    std::thread worker([&] {
        try {
            renderer.render(quad.vertices, normals, front_view, Framing{{0, 0, 0}, 2.0f}, there);
        } catch (const Error& e) {
            error = e.what();
        }
    });
    worker.join();
    EXPECT_EQ(error, "");
    EXPECT_EQ(here.pixels, there.pixels);
    // And back on this thread after the worker.
    Image again;
    renderer.render(quad.vertices, normals, front_view, Framing{{0, 0, 0}, 2.0f}, again);
    EXPECT_EQ(again.pixels, here.pixels);
}

}  // namespace
}  // namespace facetween::render
