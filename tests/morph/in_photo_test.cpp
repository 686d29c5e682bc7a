// The face in its photo (morph/in_photo.hpp) on a synthetic photo: a disc "face" on a striped
// background, the face's render a disc of its own.

#include <cmath>
#include <cstdlib>
#include <cstring>

#include <gtest/gtest.h>

#include "facetween/core/error.hpp"
#include "facetween/morph/in_photo.hpp"

namespace facetween::morph {
namespace {

using Vec3 = Eigen::Vector3f;

constexpr int size = 200;
constexpr float cx = 100, cy = 100, radius = 40;

/// Diagonal stripes: every pixel differs from its neighbours, so any warp shows.
void background(int x, int y, std::uint8_t* p) {
    p[0] = std::uint8_t(60 + (x * 7 + y * 3) % 120);
    p[1] = std::uint8_t(80 + (x * 2 + y * 5) % 100);
    p[2] = std::uint8_t(90 + (x + y * 11) % 90);
}

/// Skin with a gentle pattern.
void skin(int x, int y, std::uint8_t* p, int red_offset = 0) {
    p[0] = std::uint8_t(190 + red_offset + (x + y) % 7);
    p[1] = std::uint8_t(140 + (x * 3) % 5);
    p[2] = std::uint8_t(120 + (y * 3) % 5);
}

/// Inside the face: a disc whose lower half reaches `drop` pixels further down.
bool inside(float x, float y, float drop) {
    const float dy = y > cy ? (y - cy) * radius / (radius + drop) : y - cy;
    return (x - cx) * (x - cx) + dy * dy <= radius * radius;
}

Image photo_with_face(bool hair = false) {
    Image photo(size, size, 3);
    for (int y = 0; y < size; ++y)
        for (int x = 0; x < size; ++x) {
            std::uint8_t* p = photo.at(x, y);
            if (inside(float(x), float(y), 0))
                skin(x, y, p);
            else
                background(x, y, p);
            // Hair over the forehead, from outside the face into it.
            if (hair && y >= 52 && y < 72 && x >= 80 && x < 120)
                p[0] = p[1] = p[2] = 30;
            // A dark "eye" in the middle of the face, which the render lacks too.
            if (hair && std::hypot(x - 85.0, y - 95.0) < 5)
                p[0] = p[1] = p[2] = 40;
        }
    return photo;
}

/// The face's render: the disc (lower half dropped by `drop`), a little redder than the photo.
Image render_face(float drop) {
    Image face(size, size, 4, 0);
    for (int y = 0; y < size; ++y)
        for (int x = 0; x < size; ++x)
            if (inside(float(x), float(y), drop)) {
                std::uint8_t* p = face.at(x, y);
                skin(x, y, p, 12);
                p[3] = 255;
            }
    return face;
}

/// The face's "vertices": its outline and a grid inside (a dome: the middle nearest the
/// camera), projected; the lower half dropped. Each grid point also has a hidden twin behind it
/// (the back of the head), which must not drive the warp.
ProjectedPoints points_of_face(float drop) {
    ProjectedPoints points;
    for (int k = 0; k < 256; ++k) {
        const float a = float(k) * 2.0f * 3.14159265f / 256.0f;
        points.emplace_back(cx + radius * std::cos(a), cy + radius * std::sin(a), 0.0f);
    }
    for (int y = -36; y <= 36; y += 3)
        for (int x = -36; x <= 36; x += 3)
            if (x * x + y * y < 34 * 34) {
                const float z = std::sqrt(radius * radius - float(x * x + y * y));
                points.emplace_back(cx + float(x), cy + float(y), z);
                points.emplace_back(cx + float(x) + 1.0f, cy + float(y), -z);
            }
    for (std::size_t i = 0; i < points.size(); ++i) {
        Vec3& p = points[i];
        // The hidden twins move the other way: were they control points, the warp would tear.
        const float move = p.z() < 0 ? -1.0f : 1.0f;
        if (p.y() > cy)
            p.y() = cy + (p.y() - cy) * (radius + move * drop) / radius;
    }
    return points;
}

TEST(InPhoto, AtTheBaseTheFrameIsThePhoto) {
    const Image photo = photo_with_face();
    const InPhotoComposite composite(photo, render_face(0), points_of_face(0));
    EXPECT_GE(composite.control().size(), 40u + 40u);
    for (const int i : composite.control())
        EXPECT_GE(points_of_face(0)[std::size_t(i)].z(), 0.0f) << "a hidden point drives the warp";
    Image out;
    composite.frame(render_face(0), points_of_face(0), out);
    ASSERT_EQ(out.width, size);
    ASSERT_EQ(out.channels, 3);
    EXPECT_EQ(out.pixels, photo.pixels);
}

TEST(InPhoto, TheChinDragsTheNeckAndTheRoomStaysStill) {
    const Image photo = photo_with_face();
    const InPhotoComposite composite(photo, render_face(0), points_of_face(0));
    const float drop = 8;
    Image out;
    composite.frame(render_face(drop), points_of_face(drop), out);
    const Rect region = composite.changed_region(points_of_face(drop));
    // Only around the face: the ring is 1.7 x the outline's distance from the centre.
    EXPECT_GT(region.left, cx - 1.7f * radius - 4);
    EXPECT_LT(region.right(), cx + 1.7f * radius + 4);
    EXPECT_LT(region.bottom(), cy + 1.7f * (radius + drop) + 4);
    long changed_outside = 0;
    for (int y = 0; y < size; ++y)
        for (int x = 0; x < size; ++x) {
            const bool in_region =
                x >= region.left && x < region.right() && y >= region.top && y < region.bottom();
            if (!in_region && std::memcmp(out.at(x, y), photo.at(x, y), 3) != 0)
                ++changed_outside;
        }
    EXPECT_EQ(changed_outside, 0);
    // Just below the moved chin the frame shows what was just below the chin in the photo (the
    // neck moved down with it), not what the photo has there.
    const int x = int(cx);
    const int below = int(cy + radius + drop) + 3;
    double moved = 0, still = 0;
    for (int c = 0; c < 3; ++c) {
        moved += std::abs(int(out.at(x, below)[c]) - int(photo.at(x, below - int(drop))[c]));
        still += std::abs(int(out.at(x, below)[c]) - int(photo.at(x, below)[c]));
    }
    EXPECT_LT(moved, still);
    // The dropped chin is the render's: skin where the photo has background.
    const int chin = int(cy + radius + drop) - 4;
    EXPECT_GT(out.at(x, chin)[0], 180);
    EXPECT_TRUE(!inside(float(x), float(chin), 0));
}

TEST(InPhoto, HairOverTheForeheadStaysInFront) {
    const Image photo = photo_with_face(true);
    const InPhotoComposite composite(photo, render_face(0), points_of_face(0));
    const Image& occlusion = composite.occlusion();
    // The band from outside into the face is kept; the dark spot in the middle is the face's own.
    EXPECT_GT(occlusion.at(100, 66)[0], 200);
    EXPECT_LT(occlusion.at(85, 95)[0], 10);
    Image out;
    composite.frame(render_face(4), points_of_face(4), out);
    EXPECT_LT(out.at(100, 66)[0], 60);  // hair
    EXPECT_LT(out.at(85, 95)[0], 60);   // the face's own detail, carried by the photo
}

TEST(InPhoto, BadInputIsRefused) {
    const Image photo = photo_with_face();
    const auto refused = [](auto&& call) {
        try {
            call();
        } catch (const Error& e) {
            return e.kind() == ErrorKind::usage;
        }
        return false;
    };
    EXPECT_TRUE(refused([&] { InPhotoComposite(photo, Image(size, size, 3), points_of_face(0)); }));
    EXPECT_TRUE(
        refused([&] { InPhotoComposite(photo, Image(size, size, 4, 0), points_of_face(0)); }));
    EXPECT_TRUE(refused([&] { InPhotoComposite(photo, render_face(0), {}); }));
    ProjectedPoints far = {{1, 1, 0}, {2, 1, 0}, {1, 2, 0}};
    EXPECT_TRUE(refused([&] { InPhotoComposite(photo, render_face(0), far); }));
    InPhotoOptions options;
    options.ring = 1.0f;
    EXPECT_TRUE(
        refused([&] { InPhotoComposite(photo, render_face(0), points_of_face(0), options); }));
    const InPhotoComposite composite(photo, render_face(0), points_of_face(0));
    Image out;
    EXPECT_TRUE(refused([&] { composite.frame(render_face(0), far, out); }));
    EXPECT_TRUE(refused([&] { composite.frame(Image(10, 10, 4), points_of_face(0), out); }));
}

}  // namespace
}  // namespace facetween::morph
