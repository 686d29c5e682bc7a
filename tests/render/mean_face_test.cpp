// The SFM mean face rendered front and side with a UV checker texture (paper: Results). With
// FACETWEEN_TEST_OUTPUT set, the pictures are kept in that folder for looking at them.

#include <cstdlib>
#include <filesystem>

#include <gtest/gtest.h>

#include "facetween/core/normals.hpp"
#include "facetween/io/image_io.hpp"
#include "facetween/model/face_model.hpp"
#include "facetween/render/renderer.hpp"
#include "test_support.hpp"

namespace facetween::render {
namespace {

/// A UV checker: 8 x 8 squares, white and mid blue, with the top-left square red (the texture's
/// top-left corner, uv (0, 0)) and a thin dark grid.
Image uv_checker(int size) {
    Image image(size, size, 3);
    const int square = size / 8;
    for (int y = 0; y < size; ++y) {
        for (int x = 0; x < size; ++x) {
            std::uint8_t* p = image.at(x, y);
            const int cx = x / square, cy = y / square;
            const bool line = x % square < 2 || y % square < 2;
            if (line) {
                p[0] = p[1] = p[2] = 40;
            } else if (cx == 0 && cy == 0) {
                p[0] = 230, p[1] = 40, p[2] = 40;
            } else if ((cx + cy) % 2 == 0) {
                p[0] = p[1] = p[2] = 235;
            } else {
                p[0] = 70, p[1] = 120, p[2] = 200;
            }
        }
    }
    return image;
}

struct Coverage {
    int left = 0, right = 0;  // face pixels in the left / right half of the picture
    int total() const { return left + right; }
};

Coverage coverage(const Image& frame, const RenderOptions& o) {
    const auto bg = [&](int c) { return static_cast<int>(o.background[c] * 255.0f + 0.5f); };
    Coverage c;
    for (int y = 0; y < frame.height; ++y) {
        for (int x = 0; x < frame.width; ++x) {
            const std::uint8_t* p = frame.at(x, y);
            const bool background = std::abs(p[0] - bg(0)) < 3 && std::abs(p[1] - bg(1)) < 3 &&
                                    std::abs(p[2] - bg(2)) < 3;
            if (!background)
                (x < frame.width / 2 ? c.left : c.right) += 1;
        }
    }
    return c;
}

TEST(MeanFace, RendersFrontAndSideWithTheTextureOnTheFace) {
    const std::filesystem::path dir = test::model_dir();
    FACETWEEN_REQUIRE_DATA(dir / "sfm_shape_3448.bin");
    const model::FaceModel face = model::load_face_model(dir);
    const model::MorphableModel& m = face.model;
    const MatrixX3f vertices = Eigen::Map<const MatrixX3f>(m.mean.data(), m.vertex_count(), 3);
    MatrixX3f normals;
    compute_vertex_normals(vertices, m.triangles, normals);

    RenderOptions o;
    o.width = 256;
    o.height = 256;
    Renderer renderer(o);
    renderer.set_topology(m.triangles, m.uvs);
    renderer.set_texture(uv_checker(512));
    const Framing framing = frame_meshes({&vertices});
    Image front, side;
    renderer.render(vertices, normals, front_view, framing, front);
    renderer.render(vertices, normals, side_view, framing, side);

    if (const char* out = std::getenv("FACETWEEN_TEST_OUTPUT"); out && *out) {
        std::filesystem::create_directories(out);
        io::save_image(std::filesystem::path(out) / "mean_face_front.png", front);
        io::save_image(std::filesystem::path(out) / "mean_face_side.png", side);
    }

    // Front: the face fills a good part of the frame, symmetrically; the centre is face.
    const Coverage f = coverage(front, o);
    EXPECT_GT(f.total(), 0.25 * o.width * o.height);
    EXPECT_LT(f.total(), 0.80 * o.width * o.height);
    EXPECT_NEAR(f.left, f.right, 0.04 * f.total());
    // Side (camera towards the subject's left, +x): the silhouette is narrower and lopsided
    // towards the picture's left, where the face's front now is.
    const Coverage s = coverage(side, o);
    EXPECT_LT(s.total(), f.total());
    EXPECT_GT(s.total(), 0.4 * f.total());
    EXPECT_NE(std::abs(s.left - s.right), 0);
    // The checker reaches the picture: both checker colours appear on the front view.
    int white = 0, blue = 0;
    for (std::size_t i = 0; i < front.pixels.size(); i += 3) {
        const int r = front.pixels[i], g = front.pixels[i + 1], b = front.pixels[i + 2];
        white += r > 150 && std::abs(r - g) < 10 && std::abs(r - b) < 10;
        blue += b > r + 60 && b > 100;
    }
    EXPECT_GT(white, 0.1 * f.total());
    EXPECT_GT(blue, 0.1 * f.total());
}

}  // namespace
}  // namespace facetween::render
