#include "facetween/model/face_parts.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>

#include <Eigen/Geometry>

#include "facetween/core/error.hpp"
#include "facetween/core/polygon.hpp"
#include "facetween/model/mouth.hpp"

namespace facetween::model {
namespace {

using Vec2 = Eigen::Vector2f;
using Vec3 = Eigen::Vector3f;

constexpr float pi = 3.14159265f;

int mapped_vertex(const FaceModel& face, int ibug) {
    const LandmarkMapping& m = face.landmarks;
    for (std::size_t k = 0; k < m.landmark.size(); ++k) {
        if (m.landmark[k] == ibug - 1)
            return m.vertex[k];
    }
    fail(ErrorKind::model, "face parts: the model's landmark mapping has no vertex for ibug {}",
         ibug);
}

Vec2 xy(const MatrixX3f& v, int i) {
    return {v(i, 0), v(i, 1)};
}
Vec3 row(const MatrixX3f& v, int i) {
    return v.row(i).transpose();
}

/// An eye's frame in x-y: origin at lids[0], e towards lids[3] (length apart), n perpendicular
/// and up.
struct EyeFrame {
    Vec2 origin, e, n;
    float length = 1;
};

EyeFrame eye_frame(const EyeLayout& eye, const MatrixX3f& v) {
    EyeFrame f;
    f.origin = xy(v, eye.lids[0]);
    const Vec2 d = xy(v, eye.lids[3]) - f.origin;
    f.length = std::max(d.norm(), 1e-3f);
    f.e = d / f.length;
    f.n = Vec2(-f.e.y(), f.e.x());
    if (f.n.y() < 0)
        f.n = -f.n;
    return f;
}

/// A lid as two functions of s (along the corners' line): the height above that line and z,
/// through the corners and the lid's two points (cubic; straight pieces when the points'
/// positions along the line are out of order or too close).
struct LidCurve {
    std::array<float, 4> s{}, h{}, z{};
    bool cubic = true;

    float at(const std::array<float, 4>& y, float t) const {
        if (!cubic) {
            int k = 0;
            while (k < 2 && t > s[std::size_t(k) + 1])
                ++k;
            const float w =
                std::clamp((t - s[std::size_t(k)]) /
                               std::max(s[std::size_t(k) + 1] - s[std::size_t(k)], 1e-6f),
                           0.0f, 1.0f);
            return y[std::size_t(k)] + w * (y[std::size_t(k) + 1] - y[std::size_t(k)]);
        }
        float sum = 0;
        for (std::size_t i = 0; i < 4; ++i) {
            float l = 1;
            for (std::size_t j = 0; j < 4; ++j) {
                if (j != i)
                    l *= (t - s[j]) / (s[i] - s[j]);
            }
            sum += y[i] * l;
        }
        return sum;
    }
};

LidCurve lid_curve(const EyeFrame& f, const MatrixX3f& v, const std::array<int, 4>& points) {
    LidCurve c;
    for (std::size_t k = 0; k < 4; ++k) {
        const Vec2 p = xy(v, points[k]) - f.origin;
        c.s[k] = p.dot(f.e) / f.length;
        c.h[k] = p.dot(f.n);
        c.z[k] = v(points[k], 2);
    }
    c.s[0] = 0, c.h[0] = 0, c.s[3] = 1, c.h[3] = 0;  // the corners define the line
    for (std::size_t k = 0; k < 3; ++k)
        c.cubic = c.cubic && c.s[k + 1] - c.s[k] > 0.08f;
    if (!c.cubic) {
        for (std::size_t k = 1; k < 4; ++k)
            c.s[k] = std::max(c.s[k], c.s[k - 1]);
    }
    return c;
}

std::array<int, 4> upper_points(const EyeLayout& eye) {
    return {eye.lids[0], eye.lids[1], eye.lids[2], eye.lids[3]};
}
std::array<int, 4> lower_points(const EyeLayout& eye) {
    return {eye.lids[0], eye.lids[5], eye.lids[4], eye.lids[3]};
}

EyeLayout eye_layout(const FaceModel& face, const MatrixX3f& mean, int first_ibug) {
    EyeLayout eye;
    for (int k = 0; k < 6; ++k)
        eye.lids[std::size_t(k)] = mapped_vertex(face, first_ibug + k);
    std::vector<Vec2> polygon;
    for (int v : eye.lids)
        polygon.push_back(xy(mean, v));
    const MatrixX3i& triangles = face.model.triangles;
    for (Eigen::Index f = 0; f < triangles.rows(); ++f) {
        Vec2 centroid = Vec2::Zero();
        for (int k = 0; k < 3; ++k)
            centroid += xy(mean, triangles(f, k)) / 3.0f;
        // Only the front of the head: the polygon is the lids seen from +z.
        const float z =
            (mean(triangles(f, 0), 2) + mean(triangles(f, 1), 2) + mean(triangles(f, 2), 2)) / 3.0f;
        if (z > mean(eye.lids[0], 2) - 15.0f && inside_polygon(centroid, polygon))
            eye.removed.push_back(int(f));
    }
    MatrixX3i cut(Eigen::Index(eye.removed.size()), 3);
    for (std::size_t i = 0; i < eye.removed.size(); ++i)
        cut.row(Eigen::Index(i)) = triangles.row(eye.removed[i]);
    const std::vector<std::vector<int>> loops = boundary_loops(cut);
    if (loops.size() != 1)
        fail(ErrorKind::model,
             "face parts: the model triangles inside the lids of ibug {}-{} "
             "make {} holes, expected one",
             first_ibug, first_ibug + 5, loops.size());
    eye.loop = loops[0];
    const EyeFrame frame = eye_frame(eye, mean);
    const LidCurve up = lid_curve(frame, mean, upper_points(eye));
    const LidCurve low = lid_curve(frame, mean, lower_points(eye));
    for (int v : eye.loop) {
        const Vec2 p = xy(mean, v) - frame.origin;
        const float s = std::clamp(p.dot(frame.e) / frame.length, 0.0f, 1.0f);
        eye.s.push_back(s);
        eye.upper.push_back(p.dot(frame.n) >= 0.5f * (up.at(up.h, s) + low.at(low.h, s)));
    }
    return eye;
}

float smoothstep(float edge0, float edge1, float x) {
    const float t = std::clamp((x - edge0) / (edge1 - edge0), 0.0f, 1.0f);
    return t * t * (3 - 2 * t);
}

/// A rotation about the x axis through `hinge` by `angle` (radians, +y towards +z).
Vec3 turn_about_hinge(const Vec3& p, const Vec3& hinge, float angle) {
    const float c = std::cos(angle), s = std::sin(angle);
    const float dy = p.y() - hinge.y(), dz = p.z() - hinge.z();
    return {p.x(), hinge.y() + c * dy - s * dz, hinge.z() + s * dy + c * dz};
}

/// Appends a grid's quads (rows k, columns j; `index(j, k)` the vertex) as triangles.
template <typename Index>
void add_quads(std::vector<Eigen::Vector3i>& out, int columns, int rows, bool closed, Index index) {
    const int spans = closed ? columns : columns - 1;
    for (int k = 0; k + 1 < rows; ++k) {
        for (int j = 0; j < spans; ++j) {
            const int j1 = (j + 1) % columns;
            const int a = index(j, k), b = index(j, k + 1), c = index(j1, k + 1), d = index(j1, k);
            out.emplace_back(a, b, c);
            out.emplace_back(a, c, d);
        }
    }
}

/// A growing part mesh.
struct Builder {
    std::vector<Vec3> a, b;
    std::vector<Vec2> uv;
    std::vector<int> skin_uv;
    std::vector<Eigen::Vector3i> triangles;

    int add(const Vec3& pa, const Vec3& pb, const Vec2& texel, int skin = -1) {
        a.push_back(pa);
        b.push_back(pb);
        uv.push_back(texel);
        skin_uv.push_back(skin);
        return int(a.size()) - 1;
    }

    PartMesh finish(const std::string& name) const {
        PartMesh part;
        part.name = name;
        const auto n = Eigen::Index(a.size());
        part.a.resize(n, 3);
        part.b.resize(n, 3);
        part.uvs.resize(n, 2);
        for (Eigen::Index i = 0; i < n; ++i) {
            part.a.row(i) = a[std::size_t(i)].transpose();
            part.b.row(i) = b[std::size_t(i)].transpose();
            part.uvs.row(i) = uv[std::size_t(i)].transpose();
        }
        part.skin_uv = skin_uv;
        part.triangles.resize(Eigen::Index(triangles.size()), 3);
        for (std::size_t i = 0; i < triangles.size(); ++i)
            part.triangles.row(Eigen::Index(i)) = triangles[i].transpose();
        return part;
    }
};

/// (u, v) in [0, 1]^2 of rect `r`, kept 2 % inside its border (so filtering and mipmaps read
/// the piece's own texels, not its neighbour's).
Vec2 in_rect(const Rect& r, float u, float v) {
    return {r.left + (0.02f + 0.96f * u) * r.width, r.top + (0.02f + 0.96f * v) * r.height};
}

}  // namespace

PartsLayout parts_layout(const FaceModel& face) {
    const MorphableModel& m = face.model;
    const MatrixX3f mean = Eigen::Map<const MatrixX3f>(m.mean.data(), m.vertex_count(), 3);
    PartsLayout layout;
    layout.eyes[0] = eye_layout(face, mean, 37);
    layout.eyes[1] = eye_layout(face, mean, 43);
    MouthLayout& mouth = layout.mouth;
    mouth.corner_right = mapped_vertex(face, 49);
    mouth.corner_left = mapped_vertex(face, 55);
    mouth.upper_lip = mapped_vertex(face, 63);
    mouth.lower_lip = mapped_vertex(face, 67);
    mouth.chin = mapped_vertex(face, 9);
    const Vec3 centre = 0.5f * (row(mean, mouth.upper_lip) + row(mean, mouth.lower_lip));
    mouth.loop = hole_loop(mean, m.triangles, centre);
    if (mouth.loop.empty())
        fail(ErrorKind::model, "face parts: the model has no mouth slit between the lips");
    // The loop runs counter-clockwise: from the right corner (least x) along the lower lip to
    // the left corner, then back along the upper lip.
    const std::size_t n = mouth.loop.size();
    std::size_t right = 0, left = 0;
    for (std::size_t i = 0; i < n; ++i) {
        if (mean(mouth.loop[i], 0) < mean(mouth.loop[right], 0))
            right = i;
        if (mean(mouth.loop[i], 0) > mean(mouth.loop[left], 0))
            left = i;
    }
    mouth.upper.assign(n, false);
    for (std::size_t i = left; i != right; i = (i + 1) % n)
        mouth.upper[i] = true;
    return layout;
}

float eye_openness(const EyeLayout& eye, const MatrixX3f& v) {
    const auto d = [&](int i, int j) {
        return (xy(v, eye.lids[std::size_t(i)]) - xy(v, eye.lids[std::size_t(j)])).norm();
    };
    const float ratio = (d(1, 5) + d(2, 4)) / std::max(2.0f * d(0, 3), 1e-3f);
    return smoothstep(0.17f, 0.25f, ratio);
}

Eigen::Vector3f eyeball_centre(const EyeLayout& eye, const MatrixX3f& a, const MatrixX3f& b,
                               const MatrixX3i& triangles) {
    Vec3 c = Vec3::Zero();
    for (const MatrixX3f* v : {&a, &b}) {
        for (std::size_t k = 0; k < 6; ++k)
            c.head<2>() += xy(*v, eye.lids[k]) / 12.0f;
        for (std::size_t k : {1, 2, 4, 5})
            c.z() += (*v)(eye.lids[k], 2) / 8.0f;
    }
    std::vector<bool> drawn(std::size_t(a.rows()), false);
    for (Eigen::Index f = 0; f < triangles.rows(); ++f) {
        for (int k = 0; k < 3; ++k)
            drawn[std::size_t(triangles(f, k))] = true;
    }
    const float r = eyeball_radius + 0.3f;
    for (int pass = 0; pass < 8; ++pass) {
        bool moved = false;
        for (Eigen::Index v = 0; v < a.rows(); ++v) {
            if (!drawn[std::size_t(v)])
                continue;
            for (int k = 0; k <= 10; ++k) {
                const Vec3 p =
                    row(a, int(v)) + float(k) / 10.0f * (row(b, int(v)) - row(a, int(v)));
                const float d2 = (p.head<2>() - c.head<2>()).squaredNorm();
                if (d2 >= r * r || p.z() < c.z())
                    continue;  // beside the ball, or behind its centre
                const float limit = p.z() - std::sqrt(r * r - d2);
                if (limit < c.z() - 1e-4f)
                    c.z() = limit, moved = true;
            }
        }
        if (!moved)
            break;
    }
    return c;
}

void shape_opening(const EyeLayout& eye, float openness, MatrixX3f& vertices) {
    const EyeFrame frame = eye_frame(eye, vertices);
    const LidCurve up = lid_curve(frame, vertices, upper_points(eye));
    const LidCurve low = lid_curve(frame, vertices, lower_points(eye));
    for (std::size_t i = 0; i < eye.loop.size(); ++i) {
        const float s = eye.s[i];
        const float hu = up.at(up.h, s), hl = low.at(low.h, s);
        const float zu = up.at(up.z, s), zl = low.at(low.z, s);
        const float hm = 0.5f * (hu + hl), zm = 0.5f * (zu + zl);
        const float h = hm + openness * ((eye.upper[i] ? hu : hl) - hm);
        const float z = zm + openness * ((eye.upper[i] ? zu : zl) - zm);
        const Vec2 p = frame.origin + frame.e * (s * frame.length) + frame.n * h;
        vertices.row(eye.loop[i]) << p.x(), p.y(), z;
    }
}

void shape_mouth_opening(const MouthLayout& mouth, float openness, MatrixX3f& vertices) {
    if (openness >= 1)
        return;
    const std::size_t n = mouth.loop.size();
    // The other lip's point at x: along that lip's vertices (sorted by x at this end).
    std::array<std::vector<Vec3>, 2> lips;
    for (std::size_t i = 0; i < n; ++i)
        lips[mouth.upper[i] ? 1 : 0].push_back(row(vertices, mouth.loop[i]));
    for (auto& lip : lips)
        std::sort(lip.begin(), lip.end(),
                  [](const Vec3& p, const Vec3& q) { return p.x() < q.x(); });
    const auto along = [](const std::vector<Vec3>& lip, float x) {
        if (x <= lip.front().x())
            return lip.front();
        if (x >= lip.back().x())
            return lip.back();
        std::size_t k = 1;
        while (lip[k].x() < x)
            ++k;
        const float w = (x - lip[k - 1].x()) / std::max(lip[k].x() - lip[k - 1].x(), 1e-6f);
        return Vec3(lip[k - 1] + w * (lip[k] - lip[k - 1]));
    };
    if (lips[0].empty() || lips[1].empty())
        return;
    std::vector<Vec3> moved(n);
    for (std::size_t i = 0; i < n; ++i) {
        const Vec3 p = row(vertices, mouth.loop[i]);
        const Vec3 middle = 0.5f * (p + along(lips[mouth.upper[i] ? 0 : 1], p.x()));
        moved[i] = middle + openness * (p - middle);
    }
    for (std::size_t i = 0; i < n; ++i)
        vertices.row(mouth.loop[i]) = moved[i].transpose();
}

std::array<PartMesh, 2> build_eye(const EyeLayout& eye, const Eigen::Vector3f& centre,
                                  const EyeInput& input, const MatrixX3f& a, const MatrixX3f& b,
                                  const std::string& side) {
    constexpr int rings = 10, segments = 20;
    Builder mesh;
    std::array<Eigen::Matrix3f, 2> turn;
    for (std::size_t e = 0; e < 2; ++e) {
        const Vec3 g = input.gaze[e].normalized();
        turn[e] = Eigen::Quaternionf::FromTwoVectors(Vec3::UnitZ(), g).toRotationMatrix();
    }
    const auto place = [&](const Vec3& unit, std::size_t e) {
        return Vec3(centre + eyeball_radius * (turn[e] * unit));
    };
    const int pole = mesh.add(place(Vec3::UnitZ(), 0), place(Vec3::UnitZ(), 1), {0.5f, 0.5f});
    const auto ring_vertex = [&](int j, int k) { return pole + 1 + k * segments + j; };
    for (int k = 1; k <= rings; ++k) {
        const float theta = eyeball_patch_angle * float(k) / rings;
        for (int j = 0; j < segments; ++j) {
            const float phi = 2.0f * pi * float(j) / segments;
            const Vec3 unit(std::sin(theta) * std::cos(phi), std::sin(theta) * std::sin(phi),
                            std::cos(theta));
            const float rho = 0.5f * theta / eyeball_patch_angle;
            mesh.add(place(unit, 0), place(unit, 1),
                     {0.5f + rho * std::cos(phi), 0.5f - rho * std::sin(phi)});
        }
    }
    for (int j = 0; j < segments; ++j)
        mesh.triangles.emplace_back(pole, ring_vertex(j, 0), ring_vertex((j + 1) % segments, 0));
    add_quads(mesh.triangles, segments, rings, true,
              [&](int j, int k) { return ring_vertex(j, k); });

    // The lids' margin: from the opening into the ball, so that no gap shows beside it.
    Builder margin;
    const int n = int(eye.loop.size());
    const auto inward = [&](const Vec3& p) {
        const Vec3 d = p - centre;
        return Vec3(centre + d * (0.8f * eyeball_radius / std::max(d.norm(), 1e-3f)));
    };
    for (int v : eye.loop)
        margin.add(row(a, v), row(b, v), {0, 0}, v);
    for (int v : eye.loop)
        margin.add(inward(row(a, v)), inward(row(b, v)), {0, 0}, v);
    add_quads(margin.triangles, n, 2, true, [&](int j, int k) { return k * n + j; });
    return {mesh.finish("eye_" + side), margin.finish("lids_" + side)};
}

std::vector<float> tooth_boundaries(bool upper) {
    // Crown widths (mm) from the middle outwards: incisors, canine, premolars, molar.
    const std::vector<float> upper_widths{8.5f, 6.5f, 7.5f, 7.0f, 6.5f, 10.0f};
    const std::vector<float> lower_widths{5.5f, 6.0f, 7.0f, 7.0f, 7.0f, 11.0f};
    const std::vector<float>& w = upper ? upper_widths : lower_widths;
    const float half = std::accumulate(w.begin(), w.end(), 0.0f);
    std::vector<float> out;
    float at = -half;
    for (auto it = w.rbegin(); it != w.rend(); ++it)
        out.push_back(((at += *it) + half) / (2 * half));
    for (float width : w)
        out.push_back(((at += width) + half) / (2 * half));
    return out;
}

namespace {

/// The mouth's frame on the neutral shape: o between the inner lips, the mouth's width, the
/// front of the upper incisors and the dental arch's depth at x.
struct MouthFrame {
    Vec3 o;
    float width = 50;
    float incisors = 0;  ///< z of the upper incisors' front
    Vec3 hinge;

    /// The arch is about 8 mm deep at the canines (x = 0.36 width) and 25 at the molars.
    float arch_z(float x, float back) const {
        const float q = x / (0.36f * width);
        return incisors - back - (8.0f * q * q + 2.0f * q * q * q * q);
    }
    /// d arch_z / dx.
    float arch_slope(float x) const {
        const float q = x / (0.36f * width);
        return -(16.0f * q + 8.0f * q * q * q) / (0.36f * width);
    }
};

/// The frame of `neutral`'s lips, with the incisors 6 behind the lips' middle, or further back
/// where a lip of `a` or `b` (a smile draws the lower lip back) would come within 4 of the
/// upper arch's front at its x.
MouthFrame mouth_frame(const MouthLayout& mouth, const MatrixX3f& neutral, const MatrixX3f& a,
                       const MatrixX3f& b) {
    MouthFrame f;
    f.o = 0.5f * (row(neutral, mouth.upper_lip) + row(neutral, mouth.lower_lip));
    f.width =
        std::max(std::abs(neutral(mouth.corner_left, 0) - neutral(mouth.corner_right, 0)), 20.0f);
    f.incisors = f.o.z() - 6.0f;
    f.hinge = f.o + Vec3(0, 30.0f, -80.0f);
    const float front = f.incisors;
    for (const MatrixX3f* end : {&a, &b}) {
        for (int v : mouth.loop) {
            const float x = (*end)(v, 0) - f.o.x();
            if (std::abs(x) > 0.45f * f.width)
                continue;  // the corners lie beside the arch's front
            // arch_z(x) = incisors - depth(x) must stay 3 behind the lip there.
            const float depth = front - f.arch_z(x, 0);
            f.incisors = std::min(f.incisors, (*end)(v, 2) - 4.0f + depth);
        }
    }
    return f;
}

/// The jaw's angle at one end: the chin of `end` against the neutral chin, about the hinge.
float jaw_angle(const MouthLayout& mouth, const MouthFrame& f, const MatrixX3f& neutral,
                const MatrixX3f& end) {
    const Vec3 n = row(neutral, mouth.chin) - f.hinge, e = row(end, mouth.chin) - f.hinge;
    const float angle = std::atan2(n.y() * e.z() - n.z() * e.y(), n.y() * e.y() + n.z() * e.z());
    return std::clamp(angle, -0.05f, 0.5f);
}

/// The teeth of one arch: a band along the arch, its front, biting edge and back.
void add_teeth(Builder& mesh, const MouthFrame& f, bool upper, const std::array<float, 2>& jaw) {
    constexpr int columns = 33;
    const float half = (upper ? 0.5f : 0.47f) * f.width;
    const float back = upper ? 0.0f : 1.5f;
    // Columns evenly spaced along the arch's length.
    std::vector<float> xs(1, -half), length(1, 0.0f);
    constexpr int fine = 400;
    for (int i = 1; i <= fine; ++i) {
        const float x = -half + 2 * half * float(i) / fine;
        const float dz = f.arch_z(x, back) - f.arch_z(xs.back(), back);
        length.push_back(length.back() + std::hypot(x - xs.back(), dz));
        xs.push_back(x);
    }
    const float gum = upper ? f.o.y() + 9.5f : f.o.y() - 8.0f;
    const float edge = upper ? f.o.y() - 0.8f : f.o.y() + 0.6f;
    const Rect& rect = upper ? MouthPatch::upper_teeth : MouthPatch::lower_teeth;
    const int first = int(mesh.a.size());
    for (int j = 0; j < columns; ++j) {
        const float u = float(j) / (columns - 1);
        const auto it = std::lower_bound(length.begin(), length.end(), u * length.back());
        const float x = xs[std::size_t(std::min<std::ptrdiff_t>(it - length.begin(), fine))];
        const float z = f.arch_z(x, back);
        // Inwards: across the arch's tangent, towards the back.
        const float slope = f.arch_slope(x);
        Vec2 inward(slope, -1.0f);  // (dx, dz) perpendicular to (1, slope), pointing back
        inward.normalize();
        const float thickness = 2.5f + 4.5f * (x / half) * (x / half);
        const Vec3 front_gum(f.o.x() + x, gum, z), front_edge(f.o.x() + x, edge, z);
        const Vec3 in(thickness * inward.x(), 0, thickness * inward.y());
        std::array<Vec3, 4> section{front_gum, front_edge, front_edge + in, front_gum + in};
        std::array<float, 4> v{0.0f, 0.6f, 0.7f, 1.0f};
        if (!upper) {
            std::reverse(section.begin(), section.end());
            std::reverse(v.begin(), v.end());
        }
        for (std::size_t k = 0; k < 4; ++k) {
            const Vec3 pa = upper ? section[k] : turn_about_hinge(section[k], f.hinge, jaw[0]);
            const Vec3 pb = upper ? section[k] : turn_about_hinge(section[k], f.hinge, jaw[1]);
            mesh.add(pa, pb, in_rect(rect, u, v[k]));
        }
    }
    add_quads(mesh.triangles, columns, 4, false, [&](int j, int k) { return first + j * 4 + k; });
}

/// The tongue: a low dome on the floor of the mouth, turned with the jaw.
void add_tongue(Builder& mesh, const MouthFrame& f, const std::array<float, 2>& jaw) {
    constexpr int rings = 4, segments = 16;
    const Vec3 centre(f.o.x(), f.o.y() - 5.0f, f.incisors - 17.0f);
    const float ax = 0.3f * f.width, az = 11.0f, height = 5.0f;
    const auto place = [&](float rho, float phi) {
        const Vec3 p = centre + Vec3(ax * rho * std::cos(phi), height * (1 - rho * rho),
                                     az * rho * std::sin(phi));
        return std::array<Vec3, 2>{turn_about_hinge(p, f.hinge, jaw[0]),
                                   turn_about_hinge(p, f.hinge, jaw[1])};
    };
    const Rect& rect = MouthPatch::tongue;
    const auto top = place(0, 0);
    const int pole = mesh.add(top[0], top[1], in_rect(rect, 0.5f, 0.5f));
    for (int k = 1; k <= rings; ++k) {
        const float rho = float(k) / rings;
        for (int j = 0; j < segments; ++j) {
            const float phi = 2.0f * pi * float(j) / segments;
            const auto p = place(rho, phi);
            mesh.add(p[0], p[1],
                     in_rect(rect, 0.5f + 0.5f * rho * std::cos(phi),
                             0.5f - 0.5f * rho * std::sin(phi)));
        }
    }
    // Seen from above (+y) the rings run clockwise, so the triangles are listed the other way.
    const auto at = [&](int j, int k) { return k == 0 ? pole : pole + 1 + (k - 1) * segments + j; };
    for (int j = 0; j < segments; ++j)
        mesh.triangles.emplace_back(pole, at((j + 1) % segments, 1), at(j, 1));
    for (int k = 1; k < rings; ++k) {
        for (int j = 0; j < segments; ++j) {
            const int j1 = (j + 1) % segments;
            mesh.triangles.emplace_back(at(j, k), at(j1, k + 1), at(j, k + 1));
            mesh.triangles.emplace_back(at(j, k), at(j1, k), at(j1, k + 1));
        }
    }
}

/// The cavity: from the lips' opening a short tube that follows the lips, then two rings
/// around the teeth (the upper half fixed to the head, the lower turned with the jaw), and a
/// dark back wall.
void add_cavity(Builder& mesh, const MouthLayout& mouth, const MouthFrame& f,
                const MatrixX3f& neutral, const MatrixX3f& a, const MatrixX3f& b,
                const std::array<float, 2>& jaw) {
    const int n = int(mouth.loop.size());
    const Rect& rect = MouthPatch::cavity;
    const std::array<const MatrixX3f*, 2> ends{&a, &b};
    const int first = int(mesh.a.size());
    std::array<Vec3, 2> centroid{Vec3::Zero(), Vec3::Zero()};
    for (std::size_t e = 0; e < 2; ++e) {
        for (int v : mouth.loop)
            centroid[e] += row(*ends[e], v) / float(n);
    }
    // The walls darken with depth alone (v); u is one column, so no quad spans the patch where
    // the loop closes (a coarse mipmap level would show there as a bright seam).
    const std::array<float, 5> ring_v{0.0f, 0.15f, 0.4f, 0.75f, 1.0f};
    for (int k = 0; k < 2; ++k) {
        for (int i = 0; i < n; ++i) {
            std::array<Vec3, 2> p;
            for (std::size_t e = 0; e < 2; ++e) {
                p[e] = row(*ends[e], mouth.loop[std::size_t(i)]);
                if (k == 1) {
                    p[e] = centroid[e] + 0.97f * (p[e] - centroid[e]);
                    p[e].z() -= 1.5f;
                }
            }
            mesh.add(p[0], p[1], in_rect(rect, 0.5f, ring_v[std::size_t(k)]));
        }
    }
    // Each loop vertex keeps its place across the mouth (x as a share of the lips' half width
    // on `neutral`) and its lip (the upper ones above, the lower below) on a squarish cross
    // section, |x / w|^4 + |y / h|^4 = 1, that holds the teeth's band: the walls run straight
    // back from the lips.
    float lips_half = 1e-3f;
    for (int v : mouth.loop)
        lips_half = std::max(lips_half, std::abs(neutral(v, 0) - f.o.x()));
    for (int k = 2; k < 4; ++k) {
        const float half = (k == 2 ? 0.6f : 0.58f) * f.width;
        for (int i = 0; i < n; ++i) {
            const int v = mouth.loop[std::size_t(i)];
            const float share = std::clamp((neutral(v, 0) - f.o.x()) / lips_half, -1.0f, 1.0f);
            const float x = half * share;
            const float across =
                std::pow(std::max(0.0f, 1 - std::pow(std::abs(share), 4.0f)), 0.25f);
            const bool upper = mouth.upper[std::size_t(i)];
            const float y = upper ? 14.0f * across : -13.0f * across;
            const float s = upper ? across : -across;
            const float z = k == 2
                                ? f.arch_z(std::clamp(x, -0.5f * f.width, 0.5f * f.width), 0) + 1.5f
                                : f.incisors - 30.0f;
            const Vec3 p(f.o.x() + x, f.o.y() + y, z);
            const float w = std::clamp(-s / 0.25f, 0.0f, 1.0f);  // how much the jaw moves it
            const Vec3 pa = p + w * (turn_about_hinge(p, f.hinge, jaw[0]) - p);
            const Vec3 pb = p + w * (turn_about_hinge(p, f.hinge, jaw[1]) - p);
            mesh.add(pa, pb, in_rect(rect, 0.5f, ring_v[std::size_t(k)]));
        }
    }
    add_quads(mesh.triangles, n, 4, true, [&](int j, int k) { return first + k * n + j; });
    const Vec3 wall(f.o.x(), f.o.y() - 1.0f, f.incisors - 36.0f);
    const int back =
        mesh.add(turn_about_hinge(wall, f.hinge, 0.5f * jaw[0]),
                 turn_about_hinge(wall, f.hinge, 0.5f * jaw[1]), in_rect(rect, 0.5f, 1.0f));
    for (int i = 0; i < n; ++i)
        mesh.triangles.emplace_back(first + 3 * n + i, back, first + 3 * n + (i + 1) % n);
}

}  // namespace

std::vector<PartMesh> build_mouth(const MouthLayout& mouth, const MatrixX3f& neutral,
                                  const MatrixX3f& a, const MatrixX3f& b) {
    const MouthFrame f = mouth_frame(mouth, neutral, a, b);
    const std::array<float, 2> jaw{jaw_angle(mouth, f, neutral, a),
                                   jaw_angle(mouth, f, neutral, b)};
    std::array<Builder, 4> pieces;
    add_cavity(pieces[0], mouth, f, neutral, a, b, jaw);
    add_teeth(pieces[1], f, true, jaw);
    add_teeth(pieces[2], f, false, jaw);
    add_tongue(pieces[3], f, jaw);
    return {pieces[0].finish("mouth"), pieces[1].finish("teeth_upper"),
            pieces[2].finish("teeth_lower"), pieces[3].finish("tongue")};
}

}  // namespace facetween::model
