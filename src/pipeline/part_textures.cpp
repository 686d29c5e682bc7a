// The parts' patches: the iris found in a photo, the eyeball unwrapped from it, the mouth's
// teeth, tongue and walls (pipeline/face_parts.hpp).

#include <algorithm>
#include <cmath>
#include <vector>

#include <Eigen/Geometry>

#include "facetween/core/polygon.hpp"
#include "facetween/model/face_parts.hpp"
#include "facetween/pipeline/face_parts.hpp"

namespace facetween::pipeline {
namespace {

using Vec2 = Eigen::Vector2f;
using Vec3 = Eigen::Vector3f;

constexpr float pi = 3.14159265f;

float luminance(const Vec3& c) {
    return 0.299f * c.x() + 0.587f * c.y() + 0.114f * c.z();
}

/// The photo's colour at (x, y) (pixel centres at integers), bilinear, clamped to the border.
Vec3 sample(const Image& photo, const Vec2& p) {
    const float x = std::clamp(p.x(), 0.0f, float(photo.width - 1));
    const float y = std::clamp(p.y(), 0.0f, float(photo.height - 1));
    const int x0 = std::min(int(x), photo.width - 2 < 0 ? 0 : photo.width - 2);
    const int y0 = std::min(int(y), photo.height - 2 < 0 ? 0 : photo.height - 2);
    const int x1 = std::min(x0 + 1, photo.width - 1), y1 = std::min(y0 + 1, photo.height - 1);
    const float fx = x - float(x0), fy = y - float(y0);
    const auto at = [&](int px, int py) {
        const int c = photo.channels;
        const std::uint8_t* q = &photo.pixels[(std::size_t(py) * photo.width + px) * c];
        return c >= 3 ? Vec3(q[0], q[1], q[2]) : Vec3(q[0], q[0], q[0]);
    };
    return (1 - fy) * ((1 - fx) * at(x0, y0) + fx * at(x1, y0)) +
           fy * ((1 - fx) * at(x0, y1) + fx * at(x1, y1));
}

std::vector<Vec2> landmark_polygon(const FaceLandmarks& landmarks, int first_ibug, int count) {
    std::vector<Vec2> polygon;
    for (int k = 0; k < count; ++k)
        polygon.push_back(landmarks.points[ibug(first_ibug + k)]);
    return polygon;
}

/// Whether colour `c` looks like a tooth beside lips of luminance `lip`: brighter, of low
/// saturation and not reddish.
bool tooth_like(const Vec3& c, float lip) {
    const float top = c.maxCoeff(), bottom = c.minCoeff();
    return luminance(c) > 1.1f * lip && top > 0 && (top - bottom) / top < 0.2f &&
           c.x() - c.y() < 0.1f * c.x();
}

void put(Image& image, int x, int y, const Vec3& c) {
    std::uint8_t* q = &image.pixels[(std::size_t(y) * image.width + x) * 3];
    for (int k = 0; k < 3; ++k)
        q[k] = std::uint8_t(std::clamp(std::lround(c[k]), 0L, 255L));
}

float smoothstep(float edge0, float edge1, float x) {
    const float t = std::clamp((x - edge0) / (edge1 - edge0), 0.0f, 1.0f);
    return t * t * (3 - 2 * t);
}

/// A small hash noise in [-1, 1] for texel (x, y).
float noise(int x, int y, int seed) {
    std::uint32_t h = std::uint32_t(x) * 73856093u ^ std::uint32_t(y) * 19349663u ^
                      std::uint32_t(seed) * 83492791u;
    h ^= h >> 13;
    h *= 0x5bd1e995u;
    h ^= h >> 15;
    return float(h & 0xffff) / 32767.5f - 1.0f;
}

/// Where a texel of the eyeball's patch lies on the ball: polar angle theta from the gaze axis
/// and azimuth phi (+x = 0, +y = pi / 2).
void eyeball_angles(int size, int x, int y, float& theta, float& phi) {
    const float dx = (float(x) + 0.5f) / float(size) - 0.5f;
    const float dy = 0.5f - (float(y) + 0.5f) / float(size);
    theta = std::hypot(dx, dy) / 0.5f * model::eyeball_patch_angle;
    phi = std::atan2(dy, dx);
}

float iris_angle() {
    return std::asin(model::iris_radius / model::eyeball_radius);
}

/// The generic eye's colour at (theta, phi).
Vec3 generic_eye(float theta, float phi) {
    const float r = theta / iris_angle();
    if (r < 0.38f)
        return {14, 11, 11};
    if (r < 1.0f) {
        const float streak = 0.85f + 0.15f * std::sin(23 * phi + 3 * std::sin(7 * phi));
        const float limbus = 1.0f - 0.45f * smoothstep(0.82f, 1.0f, r);
        const float collar = 1.0f + 0.25f * std::exp(-std::pow((r - 0.5f) / 0.08f, 2.0f));
        return Vec3(96, 70, 48) * (streak * limbus * collar);
    }
    const float rim = 1.0f - 0.3f * smoothstep(1.05f, 1.9f, theta);
    return Vec3(226, 218, 212) * rim;
}

}  // namespace

Iris find_iris(const Image& photo, const FaceLandmarks& landmarks, int eye) {
    const std::vector<Vec2> lids = landmark_polygon(landmarks, 37 + 6 * eye, 6);
    const float width = (lids[0] - lids[3]).norm();
    const float ratio =
        ((lids[1] - lids[5]).norm() + (lids[2] - lids[4]).norm()) / std::max(2 * width, 1e-3f);
    if (width < 10 || ratio < 0.2f || photo.empty())
        return {};
    const float radius = 0.2f * width;
    const float step = std::max(1.0f, width / 40.0f);
    std::vector<Vec2> disc;
    for (float dy = -radius; dy <= radius; dy += step) {
        for (float dx = -radius; dx <= radius; dx += step) {
            if (dx * dx + dy * dy <= radius * radius)
                disc.emplace_back(dx, dy);
        }
    }
    Vec2 low = lids[0], high = lids[0];
    for (const Vec2& p : lids)
        low = low.cwiseMin(p), high = high.cwiseMax(p);
    Iris best;
    float best_score = 1e30f;
    for (float cy = low.y(); cy <= high.y(); cy += step) {
        for (float cx = low.x(); cx <= high.x(); cx += step) {
            const Vec2 c(cx, cy);
            if (!inside_polygon(c, lids))
                continue;
            float sum = 0;
            std::size_t count = 0;
            for (const Vec2& d : disc) {
                if (inside_polygon(c + d, lids)) {
                    sum += luminance(sample(photo, c + d));
                    ++count;
                }
            }
            if (3 * count < disc.size())
                continue;
            const float score = sum / float(count);
            if (score < best_score)
                best_score = score, best = {true, c, radius};
        }
    }
    return best;
}

MouthLook look_at_mouth(const Image& photo, const FaceLandmarks& landmarks) {
    const std::vector<Vec2> inner = landmark_polygon(landmarks, 61, 8);
    const std::vector<Vec2> outer = landmark_polygon(landmarks, 49, 12);
    const float width = (landmarks.points[ibug(49)] - landmarks.points[ibug(55)]).norm();
    if (photo.empty() || width < 10)
        return {};
    Vec2 low = outer[0], high = outer[0];
    for (const Vec2& p : outer)
        low = low.cwiseMin(p), high = high.cwiseMax(p);
    std::vector<float> lips;
    std::vector<Vec3> opening;
    for (int y = int(low.y()); y <= int(high.y()); ++y) {
        for (int x = int(low.x()); x <= int(high.x()); ++x) {
            const Vec2 p{float(x), float(y)};
            const Vec3 c = sample(photo, p);
            if (polygon_signed_distance(p, inner) > 0.5f)
                opening.push_back(c);
            else if (polygon_signed_distance(p, outer) > 0.5f &&
                     polygon_signed_distance(p, inner) < -0.5f)
                lips.push_back(luminance(c));
        }
    }
    MouthLook look;
    if (lips.empty() || float(opening.size()) < 0.03f * width * width)
        return look;
    std::nth_element(lips.begin(), lips.begin() + std::ptrdiff_t(lips.size() / 2), lips.end());
    const float lip = lips[lips.size() / 2];
    std::array<std::vector<float>, 3> teeth;
    std::size_t dark = 0;
    look.lip_luminance = lip;
    for (const Vec3& c : opening) {
        if (luminance(c) < 0.6f * lip) {
            ++dark;
        } else if (tooth_like(c, lip)) {
            for (int k = 0; k < 3; ++k)
                teeth[std::size_t(k)].push_back(c[k]);
        }
    }
    look.open = float(dark + teeth[0].size()) / float(opening.size());
    if (teeth[0].size() < 10 || 10 * teeth[0].size() < opening.size())
        return look;
    Vec3 colour;
    for (int k = 0; k < 3; ++k) {
        std::vector<float>& v = teeth[std::size_t(k)];
        std::nth_element(v.begin(), v.begin() + std::ptrdiff_t(v.size() / 2), v.end());
        colour[k] = v[v.size() / 2];
    }
    look.teeth = colour;
    return look;
}

Image eye_patch(int size, const Image& photo, const FaceLandmarks& landmarks, int eye,
                const Iris& iris) {
    Image out(size, size, 3);
    const float iris_theta = iris_angle();
    if (!iris.found) {
        for (int y = 0; y < size; ++y) {
            for (int x = 0; x < size; ++x) {
                float theta = 0, phi = 0;
                eyeball_angles(size, x, y, theta, phi);
                put(out, x, y, generic_eye(theta, phi));
            }
        }
        return out;
    }
    const std::vector<Vec2> lids = landmark_polygon(landmarks, 37 + 6 * eye, 6);
    const std::size_t n = std::size_t(size) * size;
    std::vector<Vec3> seen(n, Vec3::Zero());
    std::vector<float> weight(n, 0.0f), theta_of(n, 0.0f), phi_of(n, 0.0f);
    constexpr int bins = 12;
    std::array<std::array<std::vector<float>, 3>, bins> ring_samples;
    std::vector<float> sclera_lum;
    std::vector<Vec3> sclera;
    for (int y = 0; y < size; ++y) {
        for (int x = 0; x < size; ++x) {
            const std::size_t i = std::size_t(y) * size + x;
            float theta = 0, phi = 0;
            eyeball_angles(size, x, y, theta, phi);
            theta_of[i] = theta, phi_of[i] = phi;
            if (theta > 0.48f * pi)
                continue;  // the side of the ball no photo shows
            const float radial = std::sin(theta) / std::sin(iris_theta) * iris.radius;
            const Vec2 q = iris.centre + radial * Vec2(std::cos(phi), -std::sin(phi));
            weight[i] = std::clamp(polygon_signed_distance(q, lids) / 1.5f, 0.0f, 1.0f);
            seen[i] = sample(photo, q);
            if (weight[i] < 0.5f)
                continue;
            if (theta < iris_theta) {
                const int bin = std::min(bins - 1, int(theta / iris_theta * bins));
                for (int c = 0; c < 3; ++c)
                    ring_samples[std::size_t(bin)][std::size_t(c)].push_back(seen[i][c]);
            } else if (theta > 1.2f * iris_theta && theta < 2.5f * iris_theta) {
                sclera.push_back(seen[i]);
                sclera_lum.push_back(luminance(seen[i]));
            }
        }
    }
    // The iris's median colour at each radius (missing radii from the nearest known one; a
    // highlight does not move a median), the sclera's brighter half: what fills the texels the
    // lids or a highlight hide.
    std::array<Vec3, bins> ring;
    for (int b = 0; b < bins; ++b) {
        int nearest = -1;
        for (int d = 0; d < bins && nearest < 0; ++d) {
            for (int c : {b - d, b + d}) {
                if (c >= 0 && c < bins && !ring_samples[std::size_t(c)][0].empty()) {
                    nearest = c;
                    break;
                }
            }
        }
        if (nearest < 0) {
            ring[std::size_t(b)] = generic_eye(iris_theta * (float(b) + 0.5f) / bins, 0);
            continue;
        }
        for (int c = 0; c < 3; ++c) {
            std::vector<float>& v = ring_samples[std::size_t(nearest)][std::size_t(c)];
            std::nth_element(v.begin(), v.begin() + std::ptrdiff_t(v.size() / 2), v.end());
            ring[std::size_t(b)][c] = v[v.size() / 2];
        }
    }
    Vec3 white(226, 218, 212);
    if (sclera.size() >= 10) {
        std::vector<float> order = sclera_lum;
        std::nth_element(order.begin(), order.begin() + std::ptrdiff_t(order.size() / 2),
                         order.end());
        const float median = order[order.size() / 2];
        Vec3 sum = Vec3::Zero();
        float count = 0;
        for (std::size_t k = 0; k < sclera.size(); ++k) {
            if (sclera_lum[k] >= median)
                sum += sclera[k], count += 1;  // the brighter half: not the lids' shadow
        }
        white = sum / std::max(count, 1.0f);
    }
    for (int y = 0; y < size; ++y) {
        for (int x = 0; x < size; ++x) {
            const std::size_t i = std::size_t(y) * size + x;
            const float theta = theta_of[i];
            Vec3 fill;
            if (theta < iris_theta) {
                fill = ring[std::size_t(std::min(bins - 1, int(theta / iris_theta * bins)))];
                if (luminance(seen[i]) > 1.25f * luminance(fill) + 12)
                    weight[i] = 0;  // a highlight: it would turn with the eye
            } else {
                fill = white * (1.0f - 0.3f * smoothstep(1.05f, 1.9f, theta));
            }
            put(out, x, y, weight[i] * seen[i] + (1 - weight[i]) * fill);
        }
    }
    return out;
}

void paint_photo_teeth(Image& patch, const model::PartMesh& teeth, const MatrixX3f& positions,
                       const Image& photo, const PhotoCamera& camera,
                       const FaceLandmarks& landmarks, const MouthLook& look,
                       const Eigen::Vector3f& to_albedo) {
    const std::vector<Vec2> inner = landmark_polygon(landmarks, 61, 8);
    const int size = patch.width;
    for (Eigen::Index f = 0; f < teeth.triangles.rows(); ++f) {
        std::array<Vec2, 3> uv;
        std::array<Vec3, 3> p;
        for (int k = 0; k < 3; ++k) {
            uv[std::size_t(k)] = teeth.uvs.row(teeth.triangles(f, k)).transpose() * float(size);
            p[std::size_t(k)] = positions.row(teeth.triangles(f, k)).transpose();
        }
        const float area =
            (uv[1] - uv[0]).x() * (uv[2] - uv[0]).y() - (uv[1] - uv[0]).y() * (uv[2] - uv[0]).x();
        if (std::abs(area) < 1e-6f)
            continue;
        // Only the crowns' front faces: they face the camera of a frontal photo.
        const Vec3 normal = (p[1] - p[0]).cross(p[2] - p[0]);
        if (normal.dot(camera.towards_camera(p[0])) <= 0)
            continue;
        const Vec2 low = uv[0].cwiseMin(uv[1]).cwiseMin(uv[2]);
        const Vec2 high = uv[0].cwiseMax(uv[1]).cwiseMax(uv[2]);
        for (int y = std::max(0, int(low.y())); y <= std::min(size - 1, int(high.y())); ++y) {
            for (int x = std::max(0, int(low.x())); x <= std::min(size - 1, int(high.x())); ++x) {
                const Vec2 q(float(x) + 0.5f, float(y) + 0.5f);
                const float w1 = ((q - uv[0]).x() * (uv[2] - uv[0]).y() -
                                  (q - uv[0]).y() * (uv[2] - uv[0]).x()) /
                                 area;
                const float w2 = ((uv[1] - uv[0]).x() * (q - uv[0]).y() -
                                  (uv[1] - uv[0]).y() * (q - uv[0]).x()) /
                                 area;
                if (w1 < 0 || w2 < 0 || w1 + w2 > 1)
                    continue;
                const Vec3 point = (1 - w1 - w2) * p[0] + w1 * p[1] + w2 * p[2];
                const Vec2 pixel = camera.project(point).head<2>();
                if (polygon_signed_distance(pixel, inner) < 1.0f)
                    continue;  // behind a lip in this photo
                // The photo's teeth, or its dark beyond them where the fitted teeth reach further
                // than the person's: the opening shows what the photo shows there.
                const Vec3 c = sample(photo, pixel);
                if (tooth_like(c, look.lip_luminance) || luminance(c) < 0.6f * look.lip_luminance)
                    put(patch, x, y, c.cwiseProduct(to_albedo));
            }
        }
    }
}

Image mouth_patch(int size, const std::optional<Eigen::Vector3f>& teeth) {
    Image out(size, size, 3);
    // A photo's teeth lie in the mouth's shade, which the renderer adds again: their hue is
    // kept, brought to the brightness of clean teeth.
    Vec3 crown(232, 224, 204);
    if (teeth && teeth->maxCoeff() > 1)
        crown = *teeth * (235.0f / teeth->maxCoeff());
    const Vec3 gum(188, 102, 104), edge(172, 176, 184);
    const std::array<std::vector<float>, 2> bounds{model::tooth_boundaries(true),
                                                   model::tooth_boundaries(false)};
    const auto paint_teeth = [&](const Rect& rect, const std::vector<float>& boundaries) {
        const int x0 = int(rect.left * size), y0 = int(rect.top * size);
        const int w = std::max(1, int(rect.width * size)), h = std::max(1, int(rect.height * size));
        for (int y = 0; y < h; ++y) {
            for (int x = 0; x < w; ++x) {
                const float u = (float(x) + 0.5f) / float(w), v = (float(y) + 0.5f) / float(h);
                const auto it = std::upper_bound(boundaries.begin(), boundaries.end(), u);
                const float right = it == boundaries.end() ? 1.0f : *it;
                const float left = it == boundaries.begin() ? 0.0f : *(it - 1);
                const float local = (u - left) / std::max(right - left, 1e-4f);
                // A narrow shadow between crowns, each crown a little brighter in its middle.
                const float side = std::min(local, 1 - local);
                const float gap = (1.0f - 0.25f * std::exp(-std::pow(side / 0.04f, 2.0f))) *
                                  (0.94f + 0.06f * std::sin(pi * local));
                Vec3 c;
                if (v < 0.6f) {  // the front, from the gum to the biting edge
                    const float f = v / 0.6f;
                    const float gum_line = 0.32f - 0.1f * std::sin(pi * local);
                    if (f < gum_line) {
                        c = gum * (0.9f + 0.1f * f / gum_line);
                    } else {
                        c = crown.cwiseProduct(Vec3(0.97f, 0.95f, 0.9f)) +
                            (1 - f) * Vec3(0, -4, -10);
                        c += 0.45f * smoothstep(0.86f, 1.0f, f) * (edge - c);
                        // Rounded corners at the biting edge: the mouth's dark shows there.
                        const float corner =
                            smoothstep(0.9f, 1.0f, f) * smoothstep(0.1f, 0.0f, side);
                        c = c * gap + corner * (Vec3(40, 16, 18) - c * gap);
                    }
                } else if (v < 0.7f) {
                    c = 0.9f * crown * gap;
                } else {
                    c = (v > 0.9f ? 0.7f * gum : 0.62f * crown) * gap;
                }
                c += Vec3::Constant(3.0f * noise(x, y, 1));
                put(out, x0 + x, y0 + y, c);
            }
        }
    };
    paint_teeth(model::MouthPatch::upper_teeth, bounds[0]);
    paint_teeth(model::MouthPatch::lower_teeth, bounds[1]);
    const auto region = [&](const Rect& rect, auto colour) {
        const int x0 = int(rect.left * size), y0 = int(rect.top * size);
        const int w = std::max(1, int(rect.width * size)), h = std::max(1, int(rect.height * size));
        for (int y = 0; y < h && y0 + y < size; ++y) {
            for (int x = 0; x < w && x0 + x < size; ++x)
                put(out, x0 + x, y0 + y,
                    colour((float(x) + 0.5f) / float(w), (float(y) + 0.5f) / float(h), x, y));
        }
    };
    region(model::MouthPatch::tongue, [](float u, float v, int x, int y) {
        const float rho = std::min(1.0f, 2.0f * std::hypot(u - 0.5f, v - 0.5f));
        const float groove = 1.0f - 0.15f * std::exp(-std::pow((u - 0.5f) / 0.05f, 2.0f));
        const float side = 1.0f - 0.25f * smoothstep(0.6f, 1.0f, rho);
        return Vec3(Vec3(186, 96, 102) * (groove * side) + Vec3::Constant(2 * noise(x, y, 2)));
    });
    // The walls are smooth: seen edge-on from the front, texel noise would stretch into streaks.
    region(model::MouthPatch::cavity, [](float, float v, int, int) {
        const Vec3 lips(172, 86, 88), wall(118, 46, 52), deep(44, 15, 18), back(12, 4, 5);
        Vec3 c = v < 0.3f    ? lips + (v / 0.3f) * (wall - lips)
                 : v < 0.75f ? wall + ((v - 0.3f) / 0.45f) * (deep - wall)
                             : deep + ((v - 0.75f) / 0.25f) * (back - deep);
        return c;
    });
    return out;
}

}  // namespace facetween::pipeline
