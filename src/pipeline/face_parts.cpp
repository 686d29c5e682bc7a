// The eyes and the mouth's interior put into a pair's scene (pipeline/face_parts.hpp).

#include "facetween/pipeline/face_parts.hpp"

#include <algorithm>
#include <cmath>
#include <vector>

#include <fmt/format.h>

#include "facetween/model/face_parts.hpp"

namespace facetween::pipeline {
namespace {

using Vec2 = Eigen::Vector2f;
using Vec3 = Eigen::Vector3f;

float smoothstep(float edge0, float edge1, float x) {
    const float t = std::clamp((x - edge0) / (edge1 - edge0), 0.0f, 1.0f);
    return t * t * (3 - 2 * t);
}

/// The side of the largest square in the top-left (mirrored: top-right) corner of the texture
/// that no triangle covers, less a margin of 4 texels, at most 16 % of the texture's size.
int free_corner(const texture::UvRaster& raster, bool right) {
    const int size = raster.size;
    const auto covered = [&](int x, int y) {
        const int column = right ? size - 1 - x : x;
        return raster.covers(std::size_t(y) * std::size_t(size) + std::size_t(column));
    };
    int side = 0;
    while (side < size) {
        bool clear = true;
        for (int k = 0; k <= side && clear; ++k)
            clear = !covered(side, k) && !covered(k, side);
        if (!clear)
            break;
        ++side;
    }
    return std::min(side - 4, int(0.16 * size));
}

/// Where the ray through `pixel` of photo `fit`'s camera meets the eyeball, as a gaze
/// direction (model space); nothing when it misses.
std::optional<Vec3> gaze_through(const fit::PhotoFit& fit, const Vec2& pixel, const Vec3& centre) {
    const PhotoCamera& camera = fit.camera;
    Vec3 origin, away;
    camera.pixel_ray(pixel, origin, away);
    const Vec3 towards = -away;  // to the camera, model space
    const Vec3 d = origin - centre;
    const float b = d.dot(towards),
                c = d.squaredNorm() - model::eyeball_radius * model::eyeball_radius;
    const float disc = b * b - c;
    if (disc < 0)
        return std::nullopt;
    const Vec3 hit = origin + (-b + std::sqrt(disc)) * towards;  // the side facing the camera
    Vec3 gaze = (hit - centre).normalized();
    // No further than 35 degrees from straight ahead: a wild iris fit must not roll the eye.
    const float limit = std::cos(0.61f);
    if (gaze.z() < limit) {
        Vec2 side = gaze.head<2>();
        side = side.norm() > 1e-6f ? Vec2(side.normalized()) : Vec2(0, 0);
        gaze << std::sqrt(1 - limit * limit) * side, limit;
    }
    return gaze;
}

/// The gain per channel from the albedo to the texture around uv landmarks [first, last] of
/// the scene (the median of their ratio over the landmarks' box): what lights the patch.
Vec3 light_gain(const Image& texture, const Image& albedo, const std::vector<Vec2>& uv, int first,
                int last) {
    if (albedo.empty())
        return Vec3::Ones();
    Vec2 low = uv[std::size_t(first)], high = low;
    for (int k = first; k <= last; ++k)
        low = low.cwiseMin(uv[std::size_t(k)]), high = high.cwiseMax(uv[std::size_t(k)]);
    std::array<std::vector<float>, 3> ratio;
    const int size = texture.width;
    for (int y = std::max(0, int(low.y() * size)); y <= std::min(size - 1, int(high.y() * size));
         ++y) {
        for (int x = std::max(0, int(low.x() * size));
             x <= std::min(size - 1, int(high.x() * size)); ++x) {
            const std::size_t i = (std::size_t(y) * size + x) * 3;
            for (int c = 0; c < 3; ++c) {
                if (albedo.pixels[i + c] >= 8)
                    ratio[std::size_t(c)].push_back(float(texture.pixels[i + c]) /
                                                    float(albedo.pixels[i + c]));
            }
        }
    }
    Vec3 gain = Vec3::Ones();
    for (int c = 0; c < 3; ++c) {
        std::vector<float>& r = ratio[std::size_t(c)];
        if (r.empty())
            continue;
        std::nth_element(r.begin(), r.begin() + std::ptrdiff_t(r.size() / 2), r.end());
        gain[c] = std::clamp(r[r.size() / 2], 0.05f, 4.0f);
    }
    return gain;
}

/// light_gain of both textures around uv landmarks [first, last] (ones without albedos).
std::array<Vec3, 2> light_gains(const io::Scene& scene, int first, int last) {
    return {light_gain(scene.texture_a, scene.albedo_a, scene.uv_landmarks_a, first, last),
            light_gain(scene.texture_b, scene.albedo_b, scene.uv_landmarks_b, first, last)};
}

/// Copies `patch` (in the scale of `from`, e.g. an albedo) scaled by `gain` into `texture` at
/// texel (x0, y0).
void paste(Image& texture, const Image& patch, int x0, const Vec3& gain) {
    for (int y = 0; y < patch.height; ++y) {
        for (int x = 0; x < patch.width; ++x) {
            const std::uint8_t* p = &patch.pixels[(std::size_t(y) * patch.width + x) * 3];
            std::uint8_t* q = &texture.pixels[(std::size_t(y) * texture.width + x0 + x) * 3];
            for (int c = 0; c < 3; ++c)
                q[c] = std::uint8_t(std::clamp(std::lround(p[c] * gain[c]), 0L, 255L));
        }
    }
}

/// Whether `image` is grey: every 97th pixel's channels within 2 of each other.
bool is_grey(const Image& image) {
    for (std::size_t i = 0; i + 2 < image.pixels.size(); i += 3 * 97) {
        const auto [low, high] =
            std::minmax({image.pixels[i], image.pixels[i + 1], image.pixels[i + 2]});
        if (high - low > 2)
            return false;
    }
    return true;
}

/// `patch` in grey (its luminance in every channel) when the textures are grey (grey photos).
Image matching(Image patch, const Image& texture) {
    if (!is_grey(texture))
        return patch;
    for (std::size_t i = 0; i + 2 < patch.pixels.size(); i += 3) {
        const std::uint8_t* p = &patch.pixels[i];
        const auto y = std::uint8_t(std::lround(0.299 * p[0] + 0.587 * p[1] + 0.114 * p[2]));
        patch.pixels[i] = patch.pixels[i + 1] = patch.pixels[i + 2] = y;
    }
    return patch;
}

/// `patch` (an albedo, times `to_albedo`) at texel column x0 of the top row: into each texture in
/// its own light (`gains`), into each albedo as it is.
void paste_patch(io::Scene& scene, const Image& patch, int x0, const Vec3& to_albedo,
                 const std::array<Vec3, 2>& gains) {
    paste(scene.texture_a, patch, x0, to_albedo.cwiseProduct(gains[0]));
    paste(scene.texture_b, patch, x0, to_albedo.cwiseProduct(gains[1]));
    if (scene.has_albedo()) {
        paste(scene.albedo_a, patch, x0, to_albedo);
        paste(scene.albedo_b, patch, x0, to_albedo);
    }
}

/// Appends `part`, its uvs mapped into `patch`, to the scene's rows.
void append(io::Scene& scene, const model::PartMesh& part, const Rect& patch) {
    io::ScenePart p;
    p.name = part.name;
    p.first_vertex = scene.a.rows();
    p.vertex_count = part.a.rows();
    p.first_triangle = scene.triangles.rows();
    p.triangle_count = part.triangles.rows();
    p.patch = patch;
    const Eigen::Index v0 = p.first_vertex, f0 = p.first_triangle;
    scene.a.conservativeResize(v0 + p.vertex_count, 3);
    scene.b.conservativeResize(v0 + p.vertex_count, 3);
    scene.uvs.conservativeResize(v0 + p.vertex_count, 2);
    scene.a.bottomRows(p.vertex_count) = part.a;
    scene.b.bottomRows(p.vertex_count) = part.b;
    for (Eigen::Index i = 0; i < p.vertex_count; ++i) {
        const int skin = part.skin_uv.empty() ? -1 : part.skin_uv[std::size_t(i)];
        if (skin >= 0) {
            scene.uvs.row(v0 + i) = scene.uvs.row(skin);
        } else {
            scene.uvs(v0 + i, 0) = patch.left + part.uvs(i, 0) * patch.width;
            scene.uvs(v0 + i, 1) = patch.top + part.uvs(i, 1) * patch.height;
        }
    }
    scene.triangles.conservativeResize(f0 + p.triangle_count, 3);
    scene.triangles.bottomRows(p.triangle_count) = part.triangles.array() + int(v0);
    scene.parts.push_back(std::move(p));
}

/// The eyes: the openings cut and shaped at each end, the balls placed and turned to each
/// photo's gaze. Returns the photo and eye whose iris the patch is unwrapped from, and that
/// iris (photo -1 and no iris: none).
struct EyeSource {
    int photo = -1, eye = 0;
    Iris iris;
};
EyeSource add_eyes(const model::PartsLayout& layout, PairResult& pair, const Rect& patch) {
    io::Scene& scene = pair.scene;
    std::vector<bool> cut(std::size_t(scene.triangles.rows()), false);
    for (const model::EyeLayout& eye : layout.eyes) {
        for (int f : eye.removed)
            cut[std::size_t(f)] = true;
    }
    MatrixX3i skin(scene.triangles.rows(), 3);
    Eigen::Index kept = 0;
    for (Eigen::Index f = 0; f < scene.triangles.rows(); ++f) {
        if (!cut[std::size_t(f)])
            skin.row(kept++) = scene.triangles.row(f);
    }
    skin.conservativeResize(kept, 3);
    scene.triangles = skin;

    EyeSource source;
    std::vector<model::PartMesh> balls;
    for (int e = 0; e < 2; ++e) {
        const model::EyeLayout& eye = layout.eyes[std::size_t(e)];
        const std::array<float, 2> open{model::eye_openness(eye, scene.a),
                                        model::eye_openness(eye, scene.b)};
        model::shape_opening(eye, open[0], scene.a);
        model::shape_opening(eye, open[1], scene.b);
        const Vec3 centre = model::eyeball_centre(eye, scene.a, scene.b, scene.triangles);
        std::array<std::optional<Vec3>, 2> gaze;
        for (int i = 0; i < 2; ++i) {
            const PhotoResult& p = pair.photos[std::size_t(i)];
            const Iris iris =
                open[std::size_t(i)] > 0.5f ? find_iris(p.photo, p.landmarks, e) : Iris{};
            if (!iris.found)
                continue;
            gaze[std::size_t(i)] = gaze_through(p.fit, iris.centre, centre);
            if (iris.radius > source.iris.radius)
                source = {i, e, iris};
        }
        model::EyeInput input;
        for (std::size_t i = 0; i < 2; ++i) {
            if (gaze[i])
                input.gaze[i] = *gaze[i];
            else if (gaze[1 - i])
                input.gaze[i] = *gaze[1 - i];
            PhotoParts& seen = pair.photos[i].parts;
            seen.eye_openness[std::size_t(e)] = open[i];
            seen.iris_found[std::size_t(e)] = gaze[i].has_value();
            seen.gaze[std::size_t(e)] = input.gaze[i];
        }
        for (model::PartMesh& part :
             model::build_eye(eye, centre, input, scene.a, scene.b, e == 0 ? "right" : "left"))
            balls.push_back(std::move(part));
    }
    for (const model::PartMesh& ball : balls)
        append(scene, ball, patch);
    return source;
}

}  // namespace

void add_face_parts(Resources& resources, PairResult& pair) {
    const PrepareOptions& options = pair.options;
    if (!options.eyes && !options.mouth)
        return;
    const std::optional<model::PartsLayout>& layout = resources.parts_layout();
    io::Scene& scene = pair.scene;
    const int size = scene.texture_a.width;
    const texture::UvRaster& raster = resources.uv_raster(size);
    const int side = std::min(free_corner(raster, false), free_corner(raster, true));
    if (!layout || side < size / 16) {
        pair.warnings.push_back(
            !layout ? "the model's landmarks lack the eyes' or the mouth's points: no eyes or "
                      "mouth interior"
                    : "the texture has no free corner for the eyes' and the mouth's textures: "
                      "no eyes or mouth interior");
        return;
    }
    const float s = float(side) / float(size);
    const Rect eye_rect{0, 0, s, s}, mouth_rect{1 - s, 0, s, s};
    if (options.eyes) {
        const EyeSource source = add_eyes(*layout, pair, eye_rect);
        // The patch in the light of the photo it comes from, then in each texture's own.
        const std::array<Vec3, 2> gain = light_gains(scene, 36, 47);
        const PhotoResult& photo = pair.photos[std::size_t(std::max(source.photo, 0))];
        const Image patch =
            matching(eye_patch(side, photo.photo, photo.landmarks, source.eye, source.iris),
                     scene.texture_a);
        // A generic eye is an albedo; one from a photo carries that photo's light.
        const Vec3 to_albedo =
            source.iris.found ? Vec3(gain[std::size_t(source.photo)].cwiseInverse()) : Vec3::Ones();
        paste_patch(scene, patch, 0, to_albedo, gain);
    }
    if (options.mouth) {
        const model::FaceModel& face = resources.face_model();
        const Mesh neutral = face.model.instance(pair.photos[0].identity, {});
        // The lips meet where a photo shows none of the mouth's inside.
        std::array<MouthLook, 2> look;
        for (int i = 0; i < 2; ++i) {
            const PhotoResult& p = pair.photos[std::size_t(i)];
            look[std::size_t(i)] = look_at_mouth(p.photo, p.landmarks);
            pair.photos[std::size_t(i)].parts.mouth_open = look[std::size_t(i)].open;
            pair.photos[std::size_t(i)].parts.teeth = look[std::size_t(i)].teeth.has_value();
        }
        model::shape_mouth_opening(layout->mouth, smoothstep(0.15f, 0.4f, look[0].open), scene.a);
        model::shape_mouth_opening(layout->mouth, smoothstep(0.15f, 0.4f, look[1].open), scene.b);
        const std::vector<model::PartMesh> mouth =
            model::build_mouth(layout->mouth, neutral.vertices, scene.a, scene.b);
        for (const model::PartMesh& part : mouth)
            append(scene, part, mouth_rect);
        const std::array<Vec3, 2> gain = light_gains(scene, 48, 67);
        // The teeth's colour from a photo that shows them, in albedo terms, and where it shows
        // them, its teeth themselves.
        int teeth_photo = -1;
        for (int i = 0; i < 2 && teeth_photo < 0; ++i)
            teeth_photo = look[std::size_t(i)].teeth ? i : -1;
        std::optional<Vec3> teeth;
        if (teeth_photo >= 0)
            teeth = Vec3(look[std::size_t(teeth_photo)].teeth->cwiseQuotient(
                gain[std::size_t(teeth_photo)]));
        Image painted = mouth_patch(side, teeth);
        if (teeth_photo >= 0) {
            const PhotoResult& p = pair.photos[std::size_t(teeth_photo)];
            for (const model::PartMesh& part : mouth) {
                if (part.name == "teeth_upper" || part.name == "teeth_lower")
                    paint_photo_teeth(painted, part, teeth_photo == 0 ? part.a : part.b, p.photo,
                                      p.fit.camera, p.landmarks, look[std::size_t(teeth_photo)],
                                      gain[std::size_t(teeth_photo)].cwiseInverse());
            }
        }
        paste_patch(scene, matching(std::move(painted), scene.texture_a), size - side, Vec3::Ones(),
                    gain);
    }
}

}  // namespace facetween::pipeline
