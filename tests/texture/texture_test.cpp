// Synthetic round trips for the texture module: a textured hemisphere is "photographed" through a
// known camera (exact ray casting), its texture extracted, fused and compared with the truth.

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numbers>
#include <random>
#include <utility>

#include <gtest/gtest.h>
#include <Eigen/Geometry>

#include "facetween/core/error.hpp"
#include "facetween/texture/extract.hpp"
#include "facetween/texture/fuse.hpp"
#include "facetween/texture/light.hpp"
#include "facetween/texture/quality.hpp"
#include "facetween/texture/uv_raster.hpp"

namespace facetween::texture {
namespace {

constexpr float uv_radius = 0.45f;  // the hemisphere's uv disk
constexpr int texture_size = 256;

/// A hemisphere z >= 0 of radius 1 (a stand-in for a face: convex, facing +z), polar grid with a
/// centre vertex, symmetric in x; uv = (0.5 + 0.45 x, 0.5 - 0.45 y).
Mesh hemisphere(int rings = 24, int segments = 48) {
    Mesh mesh;
    const int n = 1 + rings * segments;
    mesh.vertices.resize(n, 3);
    mesh.uvs.resize(n, 2);
    mesh.vertices.row(0) << 0, 0, 1;
    for (int r = 1; r <= rings; ++r) {
        const double polar = 0.5 * std::numbers::pi * r / rings;
        for (int s = 0; s < segments; ++s) {
            const double azimuth = 2 * std::numbers::pi * s / segments;
            const int i = 1 + (r - 1) * segments + s;
            mesh.vertices.row(i) << static_cast<float>(std::sin(polar) * std::cos(azimuth)),
                static_cast<float>(std::sin(polar) * std::sin(azimuth)),
                static_cast<float>(std::cos(polar));
        }
    }
    for (int i = 0; i < n; ++i)
        mesh.uvs.row(i) << 0.5f + uv_radius * mesh.vertices(i, 0),
            0.5f - uv_radius * mesh.vertices(i, 1);
    std::vector<Eigen::Vector3i> tris;
    for (int s = 0; s < segments; ++s)
        tris.emplace_back(0, 1 + s, 1 + (s + 1) % segments);
    for (int r = 1; r < rings; ++r)
        for (int s = 0; s < segments; ++s) {
            const int a = 1 + (r - 1) * segments + s,
                      b = 1 + (r - 1) * segments + (s + 1) % segments;
            const int c = a + segments, d = b + segments;
            tris.emplace_back(a, c, d);
            tris.emplace_back(a, d, b);
        }
    mesh.triangles.resize(static_cast<Eigen::Index>(tris.size()), 3);
    for (std::size_t f = 0; f < tris.size(); ++f)
        mesh.triangles.row(static_cast<Eigen::Index>(f)) = tris[f].transpose();
    return mesh;
}

/// Colour of the surface at uv; `symmetric` makes it depend on |u - 0.5| only.
Eigen::Vector3f surface_colour(Eigen::Vector2f uv, bool symmetric = false) {
    const float u = symmetric ? std::abs(uv.x() - 0.5f) : uv.x() - 0.5f, v = uv.y();
    return {128 + 90 * std::sin(u * 40.0f) * std::cos(v * 30.0f),
            128 + 90 * std::cos(u * 25.0f + v * 20.0f), 60 + 120 * v};
}

const Eigen::Vector3f background(0, 255, 0);

PhotoCamera camera_with_yaw(float yaw_degrees, float scale = 150,
                            Eigen::Vector2f centre = {200, 200}) {
    PhotoCamera camera;
    const float yaw = yaw_degrees * std::numbers::pi_v<float> / 180;
    camera.rotation = Eigen::AngleAxisf(yaw, Eigen::Vector3f::UnitY()).toRotationMatrix();
    camera.scale = scale;
    camera.translation = centre;
    return camera;
}

/// A skin-like albedo (sRGB) with detail of several scales, for the light tests.
Eigen::Vector3f skin_albedo(Eigen::Vector2f uv) {
    const float u = uv.x() - 0.5f, v = uv.y();
    return {190 + 30 * std::sin(u * 40.0f) * std::cos(v * 30.0f),
            140 + 25 * std::cos(u * 25.0f + v * 20.0f), 115 + 25 * v};
}

/// Ray-casts the exact hemisphere (front side only) into a width x height photo. With `light`,
/// the surface is skin_albedo lit by it (linear albedo x shading at the camera-frame normal).
Image photograph(const PhotoCamera& camera, bool symmetric = false, int width = 400,
                 int height = 400, const ShLight* light = nullptr,
                 const Eigen::Vector3f& backdrop = background) {
    Image photo(width, height);
    for (int py = 0; py < height; ++py)
        for (int px = 0; px < width; ++px) {
            const float xc = (px - camera.translation.x()) / camera.scale;
            const float yc = -(py - camera.translation.y()) / camera.scale;
            Eigen::Vector3f colour = backdrop;
            const float r2 = 1 - xc * xc - yc * yc;
            if (r2 >= 0) {
                const Eigen::Vector3f m =
                    camera.rotation.transpose() * Eigen::Vector3f(xc, yc, std::sqrt(r2));
                const Eigen::Vector2f uv(0.5f + uv_radius * m.x(), 0.5f - uv_radius * m.y());
                if (m.z() >= 0 && light) {
                    const Eigen::Vector3f shading =
                        light->shade(Eigen::Vector3f(xc, yc, std::sqrt(r2))).cwiseMax(0.0f);
                    const Eigen::Vector3f a = skin_albedo(uv);
                    for (int c = 0; c < 3; ++c)
                        colour[c] = linear_to_srgb(
                            srgb_to_linear(static_cast<std::uint8_t>(std::lround(a[c]))) *
                            shading[c]);
                } else if (m.z() >= 0) {
                    colour = surface_colour(uv, symmetric);
                }
            }
            for (int c = 0; c < 3; ++c)
                photo.at(px, py)[c] = static_cast<std::uint8_t>(std::lround(colour[c]));
        }
    return photo;
}

Eigen::Vector2f texel_uv(int x, int y, int size) {
    return {(x + 0.5f) / size, (y + 0.5f) / size};
}

struct Comparison {
    double mean_error = 0;  // grey levels, over the compared texels
    int compared = 0;
    int green = 0;  // texels that look like the background
};

Comparison compare(const Image& texture, const std::vector<float>* confidence, float min_confidence,
                   const UvRaster& raster, bool symmetric = false) {
    Comparison result;
    for (int y = 0; y < raster.size; ++y)
        for (int x = 0; x < raster.size; ++x) {
            const std::size_t i = static_cast<std::size_t>(y) * raster.size + x;
            if (!raster.covers(i))
                continue;
            if (confidence && (*confidence)[i] <= min_confidence)
                continue;
            const Eigen::Vector3f truth = surface_colour(texel_uv(x, y, raster.size), symmetric);
            const std::uint8_t* c = texture.at(x, y);
            double e = 0;
            for (int k = 0; k < 3; ++k)
                e += std::abs(c[k] - truth[k]);
            result.mean_error += e / 3;
            ++result.compared;
            result.green +=
                c[1] > 200 && c[0] < 60 && c[2] < 60 && (truth[1] < 150 || truth[0] > 100);
        }
    if (result.compared)
        result.mean_error /= result.compared;
    return result;
}

/// The SH light of a distant light from `direction` (unit, camera frame) of `intensity`, plus a
/// uniform `ambient`, through the Lambertian convolution (A0 = pi, A1 = 2 pi / 3, A2 = pi / 4).
ShLight directional_light(const Eigen::Vector3f& direction, const Eigen::Vector3f& intensity,
                          float ambient) {
    ShLight light = ShLight::ambient(ambient);
    const auto y = ShLight::basis(direction);
    const float band[ShLight::count] = {
        std::numbers::pi_v<float>,         2 * std::numbers::pi_v<float> / 3,
        2 * std::numbers::pi_v<float> / 3, 2 * std::numbers::pi_v<float> / 3,
        std::numbers::pi_v<float> / 4,     std::numbers::pi_v<float> / 4,
        std::numbers::pi_v<float> / 4,     std::numbers::pi_v<float> / 4,
        std::numbers::pi_v<float> / 4};
    for (int k = 0; k < ShLight::count; ++k)
        light.coefficients.row(k) += band[k] * y[k] * intensity.transpose();
    return light;
}

double angle_degrees(const Eigen::Vector3f& a, const Eigen::Vector3f& b) {
    return std::acos(std::clamp(a.normalized().dot(b.normalized()), -1.0f, 1.0f)) * 180 /
           std::numbers::pi;
}

TEST(Light, SphericalHarmonicsAndSrgbBasics) {
    for (int v = 0; v < 256; ++v)
        ASSERT_EQ(linear_to_srgb(srgb_to_linear(static_cast<std::uint8_t>(v))), v);
    EXPECT_EQ(linear_to_srgb(-1), 0);
    EXPECT_EQ(linear_to_srgb(2), 255);
    EXPECT_EQ(linear_to_srgb(std::numeric_limits<float>::quiet_NaN()), 0);
    const ShLight flat = ShLight::ambient(0.7f);
    EXPECT_NEAR(flat.shade(Eigen::Vector3f(0.6f, 0, 0.8f)).x(), 0.7f, 1e-5f);
    EXPECT_NEAR(flat.directionality(), 0.0f, 1e-6f);
    const Eigen::Vector3f d = Eigen::Vector3f(-0.5f, 0.4f, 0.77f).normalized();
    const ShLight key = directional_light(d, Eigen::Vector3f::Constant(1.0f), 0.0f);
    EXPECT_LT(angle_degrees(key.direction(), d), 0.5);
    // The convolved light is close to max(0, n . d) on the lit side.
    EXPECT_NEAR(key.shade(d).x(), 1.0f, 0.1f);
    EXPECT_NEAR(key.shade(-d).x(), 0.0f, 0.1f);
}

/// A hemisphere of skin_albedo photographed under a known light, at yaw 0 and 30 degrees: the
/// light is recovered (direction, directionality, the coefficients relative to the ambient band)
/// and the albedo to within 4 grey levels after one gain per channel.
TEST(Light, RecoversAKnownLightAndAlbedo) {
    const Mesh mesh = hemisphere(48, 96);
    const UvRaster raster = build_uv_raster(mesh, texture_size);
    const Eigen::Vector3f d = Eigen::Vector3f(-0.55f, 0.35f, 0.76f).normalized();
    const ShLight truth = directional_light(d, {0.75f, 0.7f, 0.65f}, 0.25f);
    for (const float yaw : {0.0f, 30.0f}) {
        SCOPED_TRACE(testing::Message() << "yaw " << yaw);
        const PhotoCamera camera = camera_with_yaw(yaw);
        ExtractOptions extract;
        extract.size = texture_size;
        const ExtractedTexture t = extract_texture(photograph(camera, false, 400, 400, &truth),
                                                   mesh, camera, raster, extract);
        const MatrixX3f normals = camera_normals(mesh, camera);
        const LightEstimate e = estimate_light(t, normals, mesh, camera, raster);
        const ShadingMap shading = shading_map(e, normals, mesh, raster);
        EXPECT_GT(e.samples, 2000);
        // The shading over the normals the photo sees, up to one scale (the split of brightness
        // between light and albedo is free): relative RMS error.
        double sgg = 0, sgt = 0, stt = 0;
        for (Eigen::Index v = 0; v < normals.rows(); ++v) {
            const Eigen::Vector3f n = normals.row(v).transpose();
            if (n.z() < 0.3f)
                continue;
            const double g = e.light.shade(n).x(), w = truth.shade(n).x();
            sgg += g * g;
            sgt += g * w;
            stt += w * w;
        }
        const double shading_error = std::sqrt(std::max(0.0, 1 - sgt * sgt / (sgg * stt)));
        EXPECT_LT(shading_error, 0.04) << "relative RMS of the shading";
        std::fprintf(stderr, "yaw %.0f: shading error %.4f, direction %.2f degrees\n", yaw,
                     shading_error, angle_degrees(e.light.direction(), truth.direction()));
        EXPECT_LT(angle_degrees(e.light.direction(), truth.direction()), 10.0);
        const ExtractedTexture albedo = remove_light(t, shading, raster);
        // One gain per channel (the split of brightness between light and albedo is free).
        ExtractedTexture reference;
        reference.color = Image(texture_size, texture_size);
        reference.confidence.assign(t.confidence.size(), 0.0f);
        for (int y = 0; y < texture_size; ++y)
            for (int x = 0; x < texture_size; ++x) {
                const std::size_t i = static_cast<std::size_t>(y) * texture_size + x;
                if (!raster.covers(i))
                    continue;
                const Eigen::Vector3f a = skin_albedo(texel_uv(x, y, texture_size));
                for (int c = 0; c < 3; ++c)
                    reference.color.at(x, y)[c] = static_cast<std::uint8_t>(std::lround(a[c]));
                reference.confidence[i] = 1;
            }
        const Eigen::Vector3f gain = match_albedo(reference, albedo, raster, 0.4f);
        const ExtractedTexture matched = remove_light(t, shading, raster, {}, gain);
        double error = 0;
        int compared = 0;
        for (std::size_t i = 0; i < matched.confidence.size(); ++i) {
            if (matched.confidence[i] < 0.4f)
                continue;
            for (int c = 0; c < 3; ++c)
                error += std::abs(int(matched.color.pixels[3 * i + c]) -
                                  int(reference.color.pixels[3 * i + c]));
            compared += 3;
        }
        ASSERT_GT(compared, 3000);
        EXPECT_LT(error / compared, 4.0) << "grey levels";
        std::fprintf(stderr, "yaw %.0f: albedo error %.2f grey levels\n", yaw, error / compared);
        // The inverse: the albedo under the light it was taken in is the photo's texture.
        const Image relit = apply_light(albedo.color, shading, raster);
        double back = 0;
        int n = 0;
        for (std::size_t i = 0; i < albedo.confidence.size(); ++i)
            if (albedo.confidence[i] >= 0.4f)
                for (int c = 0; c < 3; ++c, ++n)
                    back += std::abs(int(relit.pixels[3 * i + c]) - int(t.color.pixels[3 * i + c]));
        EXPECT_LT(back / n, 1.0) << "grey levels";
    }
}

/// A square of ground with a pyramid standing on it, lit from +x at 45 degrees: the ground
/// behind the pyramid (its shadow, reaching one height beyond the apex) is dark, the ground beside
/// and in front of it and the pyramid's lit face are lit; a convex hemisphere casts no shadow on
/// itself.
TEST(Light, VisibilityFindsTheShadowAShapeCasts) {
    Mesh ground;
    constexpr int n = 41;  // n x n vertices over [-2, 2]^2, the middle ones raised to a pyramid
    ground.vertices.resize(n * n, 3);
    for (int y = 0; y < n; ++y)
        for (int x = 0; x < n; ++x) {
            const float px = -2 + 4.0f * x / (n - 1), py = -2 + 4.0f * y / (n - 1);
            const float height = std::max(0.0f, 0.5f - std::max(std::abs(px), std::abs(py)));
            ground.vertices.row(y * n + x) << px, py, 2 * height;  // 1 unit tall at the centre
        }
    ground.triangles.resize(2 * (n - 1) * (n - 1), 3);
    for (int y = 0, f = 0; y + 1 < n; ++y)
        for (int x = 0; x + 1 < n; ++x) {
            const int i = y * n + x;
            ground.triangles.row(f++) << i, i + 1, i + n;
            ground.triangles.row(f++) << i + 1, i + n + 1, i + n;
        }
    const Eigen::Vector3f light = Eigen::Vector3f(1, 0, 1).normalized();
    const std::vector<float> v = light_visibility(ground, PhotoCamera{}, light);
    const auto at = [&](float px, float py) {
        const int x = int(std::lround((px + 2) * (n - 1) / 4)),
                  y = int(std::lround((py + 2) * (n - 1) / 4));
        return v[std::size_t(y * n + x)];
    };
    EXPECT_LT(at(-0.8f, 0), 0.5f) << "the shadow behind the pyramid";
    EXPECT_LT(at(-0.9f, 0), 0.5f);
    EXPECT_GT(at(-1.3f, 0), 0.5f) << "beyond the shadow's end (the apex's, at -1)";
    EXPECT_GT(at(-0.8f, 1.2f), 0.5f) << "beside it";
    EXPECT_GT(at(1.2f, 0), 0.5f) << "in front of it";
    EXPECT_GT(at(0.3f, 0), 0.5f) << "its lit face";

    const Mesh dome = hemisphere();
    const std::vector<float> lit =
        light_visibility(dome, PhotoCamera{}, Eigen::Vector3f(-0.6f, 0.3f, 0.74f).normalized());
    const Eigen::Vector3f towards = Eigen::Vector3f(-0.6f, 0.3f, 0.74f).normalized();
    for (Eigen::Index i = 0; i < dome.vertices.rows(); ++i) {
        if (dome.vertices.row(i).dot(towards) > 0.3f) {
            ASSERT_GT(lit[std::size_t(i)], 0.99f) << "vertex " << i;
        }
    }
}

/// The automatic transfer: a photo is estimated read as sRGB; the linear reading is asked for
/// only when a light comes from the side (choose_transfer looks at it only then).
TEST(Light, TheLinearReadingIsAskedForALightFromTheSide) {
    const Mesh mesh = hemisphere(48, 96);
    const UvRaster raster = build_uv_raster(mesh, texture_size);
    const PhotoCamera camera = camera_with_yaw(0);
    ExtractOptions extract;
    extract.size = texture_size;
    const MatrixX3f normals = camera_normals(mesh, camera);
    LightOptions srgb, linear;
    srgb.transfer = Transfer::srgb;
    linear.transfer = Transfer::linear;
    std::vector<LightEstimate> estimates;
    for (const Eigen::Vector3f& d : {Eigen::Vector3f(-0.3f, 0.2f, 0.93f).normalized(),
                                     Eigen::Vector3f(-0.85f, 0.1f, 0.5f).normalized()}) {
        const ShLight truth = directional_light(d, {0.75f, 0.7f, 0.65f}, 0.25f);
        const ExtractedTexture t = extract_texture(photograph(camera, false, 400, 400, &truth),
                                                   mesh, camera, raster, extract);
        const LightEstimate e = estimate_light(t, normals, mesh, camera, raster);
        const bool side = d.z() < 0.7f;
        SCOPED_TRACE(testing::Message() << "light z " << d.z());
        EXPECT_EQ(light_from_side(e), side);
        EXPECT_EQ(e.transfer, Transfer::srgb);
        EXPECT_EQ(e.explained, estimate_light(t, normals, mesh, camera, raster, srgb).explained);
        const LightEstimate as_linear = estimate_light(t, normals, mesh, camera, raster, linear);
        EXPECT_EQ(as_linear.transfer, Transfer::linear);
        EXPECT_GE(as_linear.explained, 0.0);
        EXPECT_LE(as_linear.explained, 1.0);
        estimates.push_back(e);
    }
    EXPECT_FALSE(linear_reading_needed(estimates[0], estimates[0]));
    EXPECT_TRUE(linear_reading_needed(estimates[0], estimates[1]));
    EXPECT_TRUE(linear_reading_needed(estimates[1], estimates[0]));
}

TEST(Light, ChooseTransferNeedsASideLightAndAClearGain) {
    const auto estimate = [](const Eigen::Vector3f& d, double explained) {
        LightEstimate e;
        e.light = directional_light(d.normalized(), Eigen::Vector3f::Constant(1.0f), 0.1f);
        e.explained = explained;
        return e;
    };
    const auto choose = [&](const Eigen::Vector3f& da, double srgb_a, double linear_a,
                            const Eigen::Vector3f& db, double srgb_b, double linear_b) {
        return choose_transfer(estimate(da, srgb_a), estimate(db, srgb_b), estimate(da, linear_a),
                               estimate(db, linear_b));
    };
    const Eigen::Vector3f side(-0.9f, 0, 0.45f), front(0.1f, 0.3f, 0.95f);
    EXPECT_EQ(choose(side, 0.7, 0.8, front, 0.6, 0.7), Transfer::linear);
    EXPECT_EQ(choose(front, 0.6, 0.7, side, 0.7, 0.8), Transfer::linear);
    EXPECT_EQ(choose(side, 0.7, 0.72, side, 0.6, 0.62), Transfer::srgb)
        << "a gain within the margin";
    EXPECT_EQ(choose(front, 0.1, 0.3, front, 0.1, 0.3), Transfer::srgb) << "frontal lights";
    EXPECT_EQ(choose(side, 0.7, 0.6, side, 0.6, 0.65), Transfer::srgb) << "a loss as linear";
    EXPECT_EQ(parse_transfer("linear"), Transfer::linear);
    EXPECT_STREQ(transfer_name(Transfer::automatic), "auto");
    EXPECT_THROW(parse_transfer("gamma"), Error);
}

TEST(Light, RefusesTooFewSamplesAndBadOptions) {
    const Mesh mesh = hemisphere();
    const UvRaster raster = build_uv_raster(mesh, texture_size);
    ExtractedTexture unseen;
    unseen.color = Image(texture_size, texture_size);
    unseen.confidence.assign(std::size_t(texture_size) * texture_size, 0.0f);
    const MatrixX3f normals = camera_normals(mesh, camera_with_yaw(0));
    EXPECT_THROW(estimate_light(unseen, normals, mesh, camera_with_yaw(0), raster), Error);
    LightOptions bad;
    bad.iterations = 50;
    EXPECT_THROW(bad.validate(), Error);
    ExtractedTexture small = unseen;
    small.color = Image(8, 8);
    EXPECT_THROW(estimate_light(small, normals, mesh, camera_with_yaw(0), raster), Error);
}

/// The fill measure on a texture whose right half no photo saw: skin-like noise there as on the
/// left reads as neither streaked nor smoothed; the same noise stretched into rows (what a photo
/// seen edge-on gives) is streaked; a smooth fill has no detail.
TEST(FillQuality, TellsStreaksAndSmearFromSkin) {
    const Mesh mesh = hemisphere(48, 96);
    const int size = 512;
    const UvRaster raster = build_uv_raster(mesh, size);
    std::vector<float> seen(std::size_t(size) * size);
    for (int y = 0; y < size; ++y)
        for (int x = 0; x < size; ++x)
            seen[std::size_t(y) * size + x] = x < size / 2 ? 1.0f : 0.0f;
    std::mt19937 random(7);
    std::uniform_int_distribution<int> grain(-12, 12);
    std::vector<int> noise(std::size_t(size) * size);
    std::vector<int> rows(static_cast<std::size_t>(size));
    for (int& v : noise)
        v = grain(random);
    for (int& v : rows)
        v = grain(random);
    const auto texture = [&](int kind) {  // 0 skin everywhere, 1 streaks, 2 smooth on the right
        Image image(size, size, 3, 0);
        for (int y = 0; y < size; ++y)
            for (int x = 0; x < size; ++x) {
                const int right = x >= size / 2;
                const int v = !right || kind == 0 ? noise[std::size_t(y) * size + x]
                              : kind == 1         ? rows[std::size_t(y)]
                                                  : 0;
                std::fill_n(image.at(x, y), 3, static_cast<std::uint8_t>(150 + v));
            }
        return image;
    };
    const FillQuality skin = measure_fill(texture(0), seen, raster);
    const FillQuality streaks = measure_fill(texture(1), seen, raster);
    const FillQuality smooth = measure_fill(texture(2), seen, raster);
    EXPECT_GT(skin.filled_tiles, 20);
    EXPECT_GT(skin.seen_tiles, 20);
    EXPECT_LT(skin.streak_ratio, 1.3);
    EXPECT_NEAR(skin.detail_ratio, 1.0, 0.2);
    EXPECT_GT(streaks.streak_ratio, 5.0);
    EXPECT_LT(smooth.detail_ratio, 0.05);
    EXPECT_THROW(measure_fill(Image(8, 8, 3, 0), seen, raster), Error);
}

TEST(UvRaster, CoversTheUvDiskWithConsistentBarycentrics) {
    const Mesh mesh = hemisphere();
    const UvRaster raster = build_uv_raster(mesh, texture_size);
    const double disk = std::numbers::pi * std::pow(uv_radius * texture_size, 2);
    EXPECT_NEAR(raster.face_texels / disk, 1.0, 0.02);
    double worst = 0;
    for (int y = 0; y < texture_size; ++y)
        for (int x = 0; x < texture_size; ++x) {
            const std::size_t i = static_cast<std::size_t>(y) * texture_size + x;
            if (!raster.covers(i))
                continue;
            Eigen::Vector2f uv = Eigen::Vector2f::Zero();
            for (int k = 0; k < 3; ++k)
                uv += raster.bary[3 * i + k] *
                      mesh.uvs.row(mesh.triangles(raster.triangle[i], k)).transpose();
            worst =
                std::max<double>(worst, (uv - texel_uv(x, y, texture_size)).norm() * texture_size);
        }
    EXPECT_LT(worst, 1e-2) << "texels";
    EXPECT_THROW(build_uv_raster(mesh, 8), Error);
    Mesh no_uvs = mesh;
    no_uvs.uvs.resize(0, 2);
    EXPECT_THROW(build_uv_raster(no_uvs, 256), Error);
}

TEST(ExtractTexture, FrontalPhotoRoundTrip) {
    const Mesh mesh = hemisphere();
    const UvRaster raster = build_uv_raster(mesh, texture_size);
    const PhotoCamera camera = camera_with_yaw(0);
    ExtractOptions options;
    options.size = texture_size;
    const ExtractedTexture t = extract_texture(photograph(camera), mesh, camera, raster, options);
    const Comparison confident = compare(t.color, &t.confidence, 0.3f, raster);
    EXPECT_GT(confident.compared, 0.8 * raster.face_texels);
    EXPECT_LT(confident.mean_error, 3.0);
    const Comparison seen = compare(t.color, &t.confidence, 0.0f, raster);
    EXPECT_EQ(seen.green, 0) << "background inside the face";
    for (std::size_t i = 0; i < t.confidence.size(); ++i)
        if (!raster.covers(i)) {
            ASSERT_EQ(t.confidence[i], 0.0f);
        }
}

TEST(ExtractTexture, TurnedAwaySideIsNotSeenAndConfidenceIsTheViewCosine) {
    const Mesh mesh = hemisphere();
    const UvRaster raster = build_uv_raster(mesh, texture_size);
    const PhotoCamera camera = camera_with_yaw(40);
    ExtractOptions options;
    options.size = texture_size;
    const ExtractedTexture t = extract_texture(photograph(camera), mesh, camera, raster, options);
    const Eigen::Vector3f towards_camera = camera.rotation.row(2).transpose();
    int wrong_side_seen = 0, checked = 0;
    double cosine_error = 0;
    for (int y = 0; y < texture_size; ++y)
        for (int x = 0; x < texture_size; ++x) {
            const std::size_t i = static_cast<std::size_t>(y) * texture_size + x;
            if (!raster.covers(i))
                continue;
            const Eigen::Vector2f uv = texel_uv(x, y, texture_size);
            const float mx = (uv.x() - 0.5f) / uv_radius, my = (0.5f - uv.y()) / uv_radius;
            const float mz = std::sqrt(std::max(0.0f, 1 - mx * mx - my * my));
            const float cosine = Eigen::Vector3f(mx, my, mz).dot(towards_camera);
            if (cosine < -0.05f)
                wrong_side_seen += t.confidence[i] > 0;
            if (cosine > 0.5f) {  // well inside the silhouette: no fade
                cosine_error += std::abs(t.confidence[i] - cosine);
                ++checked;
            }
        }
    EXPECT_EQ(wrong_side_seen, 0);
    ASSERT_GT(checked, 1000);
    EXPECT_LT(cosine_error / checked, 0.03);
    const Comparison confident = compare(t.color, &t.confidence, 0.3f, raster);
    EXPECT_LT(confident.mean_error, 3.5);
    EXPECT_EQ(compare(t.color, &t.confidence, 0.0f, raster).green, 0);
}

TEST(ExtractTexture, HiddenSurfaceIsRejectedByTheDepthBuffer) {
    // Two squares facing +z: a small one at z = 1 in front of a big one at z = 0. Each has its
    // own uv rectangle. Seen from the front, the part of the big square behind the small one must
    // get confidence 0.
    Mesh mesh;
    mesh.vertices.resize(8, 3);
    mesh.vertices << -1, -1, 0, 1, -1, 0, 1, 1, 0, -1, 1, 0,  // back
        -0.5f, -0.5f, 1, 0.5f, -0.5f, 1, 0.5f, 0.5f, 1, -0.5f, 0.5f, 1;
    mesh.uvs.resize(8, 2);
    mesh.uvs << 0.05f, 0.95f, 0.45f, 0.95f, 0.45f, 0.05f, 0.05f, 0.05f,  // back: left half
        0.55f, 0.95f, 0.95f, 0.95f, 0.95f, 0.05f, 0.55f, 0.05f;          // front: right half
    mesh.triangles.resize(4, 3);
    mesh.triangles << 0, 1, 2, 0, 2, 3, 4, 5, 6, 4, 6, 7;
    const PhotoCamera camera = camera_with_yaw(0, 100);
    Image photo(400, 400, 3, 0);
    for (int y = 0; y < 400; ++y)
        for (int x = 0; x < 400; ++x) {
            const float mx = (x - 200) / 100.0f, my = -(y - 200) / 100.0f;
            std::uint8_t* c = photo.at(x, y);
            if (std::abs(mx) <= 0.5f && std::abs(my) <= 0.5f) {
                c[0] = 255;  // front: red
            } else if (std::abs(mx) <= 1 && std::abs(my) <= 1) {
                c[2] = 255;  // back: blue
            }
        }
    const UvRaster raster = build_uv_raster(mesh, texture_size);
    ExtractOptions options;
    options.size = texture_size;
    const ExtractedTexture t = extract_texture(photo, mesh, camera, raster, options);
    int hidden_seen = 0, hidden = 0, front_red = 0, front = 0;
    for (int y = 0; y < texture_size; ++y)
        for (int x = 0; x < texture_size; ++x) {
            const std::size_t i = static_cast<std::size_t>(y) * texture_size + x;
            if (!raster.covers(i))
                continue;
            const Eigen::Vector2f uv = texel_uv(x, y, texture_size);
            if (uv.x() < 0.5f) {
                const float mx = (uv.x() - 0.25f) / 0.2f, my = (0.5f - uv.y()) / 0.45f;
                if (std::abs(mx) < 0.45f && std::abs(my) < 0.45f) {
                    ++hidden;
                    hidden_seen += t.confidence[i] > 0;
                }
            } else if (t.confidence[i] > 0.5f) {
                ++front;
                front_red += t.color.at(x, y)[0] > 250 && t.color.at(x, y)[2] < 5;
            }
        }
    ASSERT_GT(hidden, 1000);
    EXPECT_EQ(hidden_seen, 0);
    ASSERT_GT(front, 1000);
    EXPECT_EQ(front_red, front);
}

TEST(ExtractTexture, TightCropLeavesWhatIsCutOffUnseen) {
    // The hemisphere's box is 300 x 300 pixels, the photo 260 high: its top and bottom are cut
    // off (as a tight face crop cuts off forehead and chin), but most of it is in the photo.
    const Mesh mesh = hemisphere();
    const UvRaster raster = build_uv_raster(mesh, texture_size);
    const PhotoCamera camera = camera_with_yaw(0, 150, {200, 130});
    ExtractOptions options;
    options.size = texture_size;
    const ExtractedTexture t =
        extract_texture(photograph(camera, false, 400, 260), mesh, camera, raster, options);
    int cut_off = 0, cut_off_seen = 0;
    for (int y = 0; y < texture_size; ++y)
        for (int x = 0; x < texture_size; ++x) {
            const std::size_t i = static_cast<std::size_t>(y) * texture_size + x;
            // The surface's y (model units) under this texel; it is out of the photo beyond
            // +-130 / 150 = +-0.87.
            const float surface_y = (0.5f - texel_uv(x, y, texture_size).y()) / uv_radius;
            if (raster.covers(i) && std::abs(surface_y) > 0.9f) {
                ++cut_off;
                cut_off_seen += t.confidence[i] > 0;
            }
        }
    ASSERT_GT(cut_off, 100);
    EXPECT_EQ(cut_off_seen, 0);
    const Comparison confident = compare(t.color, &t.confidence, 0.3f, raster);
    EXPECT_GT(confident.compared, 0.6 * raster.face_texels);
    EXPECT_LT(confident.mean_error, 3.0);
    EXPECT_EQ(compare(t.color, &t.confidence, 0.0f, raster).green, 0) << "background in the face";
}

TEST(ExtractTexture, AHoleInsideTheOutlineIsNoSilhouette) {
    // The hemisphere with its front cap cut out (like the gap between open lips): the texels
    // round the hole keep the confidence they have without any fade, those at the outline fade.
    const Mesh full = hemisphere();
    Mesh mesh = full;
    std::vector<Eigen::Vector3i> kept;
    for (Eigen::Index f = 0; f < full.triangles.rows(); ++f) {
        float z = 0;
        for (int k = 0; k < 3; ++k)
            z += full.vertices(full.triangles(f, k), 2) / 3;
        if (z < 0.97f)  // the cap within about 14 degrees of the pole goes
            kept.push_back(full.triangles.row(f).transpose());
    }
    ASSERT_LT(kept.size(), static_cast<std::size_t>(full.triangles.rows()));
    mesh.triangles.resize(static_cast<Eigen::Index>(kept.size()), 3);
    for (std::size_t f = 0; f < kept.size(); ++f)
        mesh.triangles.row(static_cast<Eigen::Index>(f)) = kept[f].transpose();
    const UvRaster raster = build_uv_raster(mesh, texture_size);
    const PhotoCamera camera = camera_with_yaw(0);
    const Image photo = photograph(camera);
    ExtractOptions options, no_fade;
    options.size = no_fade.size = texture_size;
    no_fade.silhouette_fade = 0;
    const ExtractedTexture t = extract_texture(photo, mesh, camera, raster, options);
    const ExtractedTexture u = extract_texture(photo, mesh, camera, raster, no_fade);
    int near_hole = 0, faded = 0, rim = 0, rim_faded = 0;
    for (int y = 0; y < texture_size; ++y)
        for (int x = 0; x < texture_size; ++x) {
            const std::size_t i = static_cast<std::size_t>(y) * texture_size + x;
            if (!raster.covers(i) || u.confidence[i] <= 0)
                continue;
            const float r = (texel_uv(x, y, texture_size) - Eigen::Vector2f(0.5f, 0.5f)).norm() /
                            uv_radius;  // sin of the polar angle
            if (r < 0.4f) {
                ++near_hole;
                faded += t.confidence[i] < u.confidence[i] - 1e-4f;
            } else if (r > 0.97f) {
                ++rim;
                rim_faded += t.confidence[i] < u.confidence[i] - 1e-4f;
            }
        }
    ASSERT_GT(near_hole, 100);
    EXPECT_EQ(faded, 0);
    ASSERT_GT(rim, 100);
    EXPECT_GT(rim_faded, rim / 2);
}

/// Texels of `t` that some confidence lets in and that show much of a green backdrop (green above
/// red by more than 20 levels: skin_albedo's green is at most 5 above its red, 45 below on
/// average; a mix with (140, 255, 170) passes 20 from about 40 % of it at the skin's mean
/// colour), and their summed confidence.
std::pair<int, double> backdrop_texels(const ExtractedTexture& t) {
    int count = 0;
    double weight = 0;
    for (int y = 0; y < t.color.height; ++y)
        for (int x = 0; x < t.color.width; ++x) {
            const float c = t.confidence[static_cast<std::size_t>(y) * t.color.width + x];
            const std::uint8_t* p = t.color.at(x, y);
            if (c > 0 && p[1] - p[0] > 20) {
                ++count;
                weight += c;
            }
        }
    return {count, weight};
}

double total_confidence(const ExtractedTexture& t) {
    double sum = 0;
    for (float c : t.confidence)
        sum += c;
    return sum;
}

TEST(ExtractTexture, AFitWiderThanTheFaceTakesNoBackdrop) {
    // A skin-coloured hemisphere before a bright green backdrop, and a "fit" 5 % wider than it
    // (7.5 pixels at the outline, as a jaw fitted past the real one): its outline texels sample
    // the backdrop, which the backdrop test must keep out; on the exact fit it must keep the
    // skin.
    const Mesh exact = hemisphere();
    Mesh wide = exact;
    wide.vertices.leftCols(2) *= 1.05f;
    const UvRaster raster = build_uv_raster(exact, texture_size);
    const PhotoCamera camera = camera_with_yaw(0);
    const ShLight light = ShLight::ambient(0.8f);
    const Image photo = photograph(camera, false, 400, 400, &light, {140, 255, 170});
    ExtractOptions options, untested;
    options.size = untested.size = texture_size;
    untested.backdrop_test = false;

    const auto [seen_without, weight_without] =
        backdrop_texels(extract_texture(photo, wide, camera, raster, untested));
    ASSERT_GT(seen_without, 200) << "the wide fit should let the backdrop in without the test";
    const ExtractedTexture tested = extract_texture(photo, wide, camera, raster, options);
    const auto [seen, weight] = backdrop_texels(tested);
    EXPECT_LT(seen, seen_without / 50) << seen << " texels look like the backdrop";
    EXPECT_LT(weight, 0.01 * weight_without);
    // What is left of the wide fit is the skin inside the outline, nearly all of it.
    const Comparison kept = compare(tested.color, &tested.confidence, 0.5f, raster);
    EXPECT_EQ(kept.green, 0);

    const ExtractedTexture plain = extract_texture(photo, exact, camera, raster, untested);
    const ExtractedTexture checked = extract_texture(photo, exact, camera, raster, options);
    EXPECT_GT(total_confidence(checked), 0.98 * total_confidence(plain))
        << "the test took skin away from an exact fit";
    EXPECT_EQ(backdrop_texels(checked).first, 0);
}

TEST(ExtractTexture, RefusesBadRequests) {
    const Mesh mesh = hemisphere();
    const UvRaster raster = build_uv_raster(mesh, texture_size);
    const Image photo = photograph(camera_with_yaw(0));
    ExtractOptions options;
    options.size = 128;
    EXPECT_THROW(options.validate(), Error);
    options.size = 8192;
    EXPECT_THROW(options.validate(), Error);
    options.size = 512;  // valid, but not the raster's size
    EXPECT_THROW(extract_texture(photo, mesh, camera_with_yaw(0), raster, options), Error);
    options.size = texture_size;
    try {
        extract_texture(photo, mesh, camera_with_yaw(0, 150, {900, 200}), raster, options);
        ADD_FAILURE() << "a fit outside the photo was accepted";
    } catch (const Error& e) {
        EXPECT_EQ(e.kind(), ErrorKind::input);
        EXPECT_NE(std::string(e.what()).find("outside"), std::string::npos) << e.what();
    }
    try {
        extract_texture(photo, mesh, camera_with_yaw(0, 1000), raster, options);
        ADD_FAILURE() << "a face box larger than the photo was accepted";
    } catch (const Error& e) {
        EXPECT_EQ(e.kind(), ErrorKind::input);
        EXPECT_NE(std::string(e.what()).find("smaller than"), std::string::npos) << e.what();
    }
    EXPECT_THROW(extract_texture(Image(), mesh, camera_with_yaw(0), raster, options), Error);
    Mesh other = mesh;
    other.triangles.conservativeResize(mesh.triangles.rows() - 1, 3);
    EXPECT_THROW(extract_texture(photo, other, camera_with_yaw(0), raster, options), Error);
}

TEST(SymmetryMap, MirrorsTheHemisphere) {
    const Mesh mesh = hemisphere();
    const std::vector<int> mirror = build_symmetry_map(mesh);
    ASSERT_EQ(mirror.size(), static_cast<std::size_t>(mesh.vertices.rows()));
    for (Eigen::Index i = 0; i < mesh.vertices.rows(); ++i) {
        const int m = mirror[static_cast<std::size_t>(i)];
        EXPECT_EQ(mirror[static_cast<std::size_t>(m)], i);
        EXPECT_NEAR(mesh.vertices(m, 0), -mesh.vertices(i, 0), 1e-5);
        EXPECT_NEAR(mesh.vertices(m, 1), mesh.vertices(i, 1), 1e-5);
    }
    EXPECT_THROW(build_symmetry_map(Mesh{}), Error);
}

TEST(FuseTextures, TwoSideViewsFillEachOther) {
    const Mesh mesh = hemisphere();
    const UvRaster raster = build_uv_raster(mesh, texture_size);
    ExtractOptions options;
    options.size = texture_size;
    const PhotoCamera left = camera_with_yaw(-45), right = camera_with_yaw(45);
    const ExtractedTexture a = extract_texture(photograph(left), mesh, left, raster, options);
    const ExtractedTexture b = extract_texture(photograph(right), mesh, right, raster, options);
    const FusedTextures fused = fuse_textures(a, b, raster, build_symmetry_map(mesh), mesh);
    EXPECT_GT(fused.coverage_a, 0.9);
    EXPECT_GT(fused.coverage_b, 0.9);
    for (const Image* t : {&fused.a, &fused.b}) {
        const Comparison all = compare(*t, nullptr, 0, raster);
        EXPECT_LT(all.mean_error, 4.0);
        EXPECT_EQ(all.green, 0);
    }
}

TEST(FuseTextures, WeakSamplesThatDisagreeWithTheirSurroundingsAreDropped) {
    // A frontal view of the left/right symmetric surface whose weakly seen rim shows something
    // else on the right (as a backdrop, hair or an ear next to the face outline would): white.
    const Mesh mesh = hemisphere();
    const UvRaster raster = build_uv_raster(mesh, texture_size);
    ExtractOptions options;
    options.size = texture_size;
    const PhotoCamera camera = camera_with_yaw(0);
    ExtractedTexture a = extract_texture(photograph(camera, true), mesh, camera, raster, options);
    const FuseOptions defaults;
    std::vector<std::size_t> painted;
    for (int y = 0; y < texture_size; ++y)
        for (int x = texture_size / 2 + 1; x < texture_size; ++x) {
            const std::size_t i = static_cast<std::size_t>(y) * texture_size + x;
            const float c = a.confidence[i];
            if (raster.covers(i) && c > 0 && c < 0.8f * defaults.full_confidence) {
                std::fill_n(a.color.pixels.data() + 3 * i, 3, std::uint8_t(255));
                painted.push_back(i);
            }
        }
    ASSERT_GT(painted.size(), 200u);
    FuseOptions off;
    off.outlier_difference = 0;
    const std::vector<int> symmetry = build_symmetry_map(mesh);
    const FusedTextures kept = fuse_textures(a, a, raster, symmetry, mesh, off);
    const FusedTextures dropped = fuse_textures(a, a, raster, symmetry, mesh, defaults);
    const auto white_share = [&](const Image& t) {
        int white = 0;
        for (std::size_t i : painted)
            white +=
                t.pixels[3 * i] > 200 && t.pixels[3 * i + 1] > 200 && t.pixels[3 * i + 2] > 200;
        return double(white) / double(painted.size());
    };
    const auto error = [&](const Image& t) {
        double sum = 0;
        for (std::size_t i : painted) {
            const int x = int(i % texture_size), y = int(i / texture_size);
            const Eigen::Vector3f truth = surface_colour(texel_uv(x, y, texture_size), true);
            for (int c = 0; c < 3; ++c)
                sum += std::abs(t.pixels[3 * i + c] - truth[c]) / 3.0;
        }
        return sum / double(painted.size());
    };
    std::printf("painted rim: white %.3f kept, %.3f dropped; error %.1f kept, %.1f dropped\n",
                white_share(kept.a), white_share(dropped.a), error(kept.a), error(dropped.a));
    EXPECT_GT(white_share(kept.a), 0.2);
    EXPECT_LT(white_share(dropped.a), 0.02);
    EXPECT_LT(error(dropped.a), 0.5 * error(kept.a));
    // The dropped samples no longer count as taken from the photo.
    EXPECT_LT(dropped.coverage_a, kept.coverage_a);
    EXPECT_NEAR(
        dropped.coverage_a,
        [&] {
            double sum = 0;
            for (float w : photo_weight(a, a, raster, defaults))
                sum += w;
            return sum / double(raster.face_texels);
        }(),
        1e-6);
    FuseOptions bad;
    bad.outlier_difference = -1;
    EXPECT_THROW(fuse_textures(a, a, raster, symmetry, mesh, bad), Error);
}

class FuseHoleFill : public ::testing::TestWithParam<HoleFill> {};

TEST_P(FuseHoleFill, MirrorAndInpaintingFillWhatNoPhotoSaw) {
    // Both photos from the same side: the far side comes from the mirror (the surface colour is
    // left/right symmetric here), the rim that no view reaches from the hole filling.
    FuseOptions fill;
    fill.hole_fill = GetParam();
    const Mesh mesh = hemisphere();
    const UvRaster raster = build_uv_raster(mesh, texture_size);
    ExtractOptions options;
    options.size = texture_size;
    const PhotoCamera camera = camera_with_yaw(50);
    const ExtractedTexture a =
        extract_texture(photograph(camera, true), mesh, camera, raster, options);
    const FusedTextures fused = fuse_textures(a, a, raster, build_symmetry_map(mesh), mesh, fill);
    EXPECT_LT(fused.coverage_a, 0.85);    // a real part of the face was synthesised
    EXPECT_GT(fused.inpainted_a, 0.002);  // the rim no view reaches
    EXPECT_GT(fused.coverage_a, 0.4);
    const Comparison all = compare(fused.a, nullptr, 0, raster, true);
    EXPECT_LT(all.mean_error, 6.0);
    EXPECT_EQ(all.green, 0);
    // Nothing black is left, inside or outside the face.
    int black = 0;
    for (std::size_t i = 0; i < fused.a.pixels.size(); i += 3)
        black += fused.a.pixels[i] < 5 && fused.a.pixels[i + 1] < 5 && fused.a.pixels[i + 2] < 5;
    EXPECT_EQ(black, 0);
    FuseOptions bad;
    bad.full_confidence = 0;
    EXPECT_THROW(fuse_textures(a, a, raster, build_symmetry_map(mesh), mesh, bad), Error);
    EXPECT_THROW(fuse_textures(a, a, raster, {1, 2, 3}, mesh), Error);
    // No seam where the pull-push fill meets the seen texels: neighbouring face texels differ
    // little more than the surface colour itself does (its steepest step is about 14 grey
    // levels per texel). Telea inpainting leaves steps of 45 here.
    int worst = 0;
    for (int y = 1; y < texture_size; ++y)
        for (int x = 1; x < texture_size; ++x) {
            const std::size_t i = static_cast<std::size_t>(y) * texture_size + x;
            if (!raster.covers(i) || !raster.covers(i - 1) || !raster.covers(i - texture_size))
                continue;
            for (int c = 0; c < 3; ++c)
                worst = std::max({worst, std::abs(fused.a.at(x, y)[c] - fused.a.at(x - 1, y)[c]),
                                  std::abs(fused.a.at(x, y)[c] - fused.a.at(x, y - 1)[c])});
        }
    std::printf("largest step between neighbouring face texels: %d\n", worst);
    if (GetParam() == HoleFill::pull_push) {
        EXPECT_LT(worst, 24);
    }
}

INSTANTIATE_TEST_SUITE_P(Methods, FuseHoleFill,
                         ::testing::Values(HoleFill::pull_push, HoleFill::telea),
                         [](const auto& info) {
                             return info.param == HoleFill::pull_push ? "PullPush" : "Telea";
                         });

TEST(FuseTextures, OddSizeIsFilledEverywhere) {
    // The pull-push pyramid halves an odd size to (size + 1) / 2: nothing may stay unfilled.
    constexpr int size = 301;
    const Mesh mesh = hemisphere();
    const UvRaster raster = build_uv_raster(mesh, size);
    ExtractOptions options;
    options.size = size;
    const PhotoCamera camera = camera_with_yaw(50);
    const ExtractedTexture a =
        extract_texture(photograph(camera, true), mesh, camera, raster, options);
    const FusedTextures fused = fuse_textures(a, a, raster, build_symmetry_map(mesh), mesh);
    EXPECT_LT(compare(fused.a, nullptr, 0, raster, true).mean_error, 6.0);
    int black = 0;
    for (std::size_t i = 0; i < fused.a.pixels.size(); i += 3)
        black += fused.a.pixels[i] < 5 && fused.a.pixels[i + 1] < 5 && fused.a.pixels[i + 2] < 5;
    EXPECT_EQ(black, 0);
}

TEST(LandmarksInUv, RecoversTheUvOfProjectedSurfacePoints) {
    const Mesh mesh = hemisphere();
    const PhotoCamera camera = camera_with_yaw(20);
    FaceLandmarks landmarks;
    std::vector<Eigen::Vector2f> truth;
    for (std::size_t k = 0; k < landmark_count; ++k) {
        // Surface points of the mesh: barycentric points of front-facing triangles.
        const Eigen::Index f = static_cast<Eigen::Index>(
            (k * 37) % static_cast<std::size_t>(mesh.triangles.rows() / 2));
        const Eigen::Vector3f w(0.2f, 0.3f, 0.5f);
        Eigen::Vector3f point = Eigen::Vector3f::Zero();
        Eigen::Vector2f uv = Eigen::Vector2f::Zero();
        for (int c = 0; c < 3; ++c) {
            point += w[c] * mesh.vertices.row(mesh.triangles(f, c)).transpose();
            uv += w[c] * mesh.uvs.row(mesh.triangles(f, c)).transpose();
        }
        landmarks.points[k] = camera.project(point).head<2>();
        truth.push_back(uv);
    }
    const std::vector<Eigen::Vector2f> uvs = landmarks_in_uv(landmarks, mesh, camera);
    ASSERT_EQ(uvs.size(), landmark_count);
    for (std::size_t k = 0; k < landmark_count; ++k) {
        EXPECT_LT((uvs[k] - truth[k]).norm(), 1e-4) << k;
    }
    // A landmark off the mesh takes the nearest point of the outline.
    landmarks.points[0] = camera.project(Eigen::Vector3f(0, 1.5f, 0)).head<2>();
    const std::vector<Eigen::Vector2f> off = landmarks_in_uv(landmarks, mesh, camera);
    EXPECT_LT(off[0].y(), 0.5f - 0.9f * uv_radius);
}

}  // namespace
}  // namespace facetween::texture
