#include "facetween/texture/light.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numbers>
#include <optional>
#include <utility>

#include <emmintrin.h>

#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "facetween/core/error.hpp"
#include "facetween/core/normals.hpp"
#include "order_stats.hpp"
#include "raster_util.hpp"

namespace facetween::texture {
namespace {

constexpr int min_samples = 500;
/// The light's direction is refined with its cast shadows (refine_with_shadows) when at least
/// this fraction of the samples lies in them: a light from the side. Under a frontal light the
/// nose's shadow is a sliver, and the estimate stays as fast as it was.
constexpr double shadow_search_min_fraction = 0.02;
/// How far off the shading's direction refine_with_shadows looks. Measured on the Yale lighting
/// pairs and the webcam pairs: the best of rings at 4 and 8 degrees was always at 4, and a
/// further ring of 2 degrees around it changed the albedos' agreement by 0.002.
constexpr float shadow_search_deg = 4;
/// The cells across light_visibility's depth map (about a millimetre each on a face).
constexpr int visibility_cells = 256;
/// The estimate samples every texel_step-th texel in x and y: about 13 000 samples at 1024 x
/// 1024, plenty for a light of three parameters, and a few milliseconds.
int texel_step(int size) {
    return std::max(1, size / 140);
}

void check_mesh(const MatrixX3f& normals, const Mesh& fitted, const UvRaster& raster) {
    if (normals.rows() != fitted.vertices.rows() ||
        fitted.triangles.rows() != raster.triangle_count ||
        fitted.vertices.rows() != raster.vertex_count)
        fail(ErrorKind::usage, "light: mesh, normals and UV raster disagree in size");
}

void check_sizes(const ExtractedTexture& texture, const MatrixX3f& normals, const Mesh& fitted,
                 const UvRaster& raster) {
    const std::size_t texels = static_cast<std::size_t>(raster.size) * raster.size;
    if (texture.color.width != raster.size || texture.color.height != raster.size ||
        texture.color.channels != 3 || texture.confidence.size() != texels)
        fail(ErrorKind::usage, "light: the texture is not {0} x {0} RGB with a confidence",
             raster.size);
    check_mesh(normals, fitted, raster);
}

/// The raster's barycentric blend at face texel i of a per-vertex quantity (#V rows of n, row
/// major: normals, or the shading map's shading and visibility) over the vertices of the
/// texel's triangle.
template <int n>
Eigen::Matrix<float, n, 1> blend_at_texel(
    const UvRaster& raster, const MatrixX3i& triangles,
    const Eigen::Matrix<float, Eigen::Dynamic, n, Eigen::RowMajor>& per_vertex, std::size_t i) {
    static_assert(MatrixX3i::IsRowMajor);
    const int* t = triangles.data() + 3 * static_cast<std::size_t>(raster.triangle[i]);
    const float* b = &raster.bary[3 * i];
    const float* p0 = per_vertex.data() + n * static_cast<std::size_t>(t[0]);
    const float* p1 = per_vertex.data() + n * static_cast<std::size_t>(t[1]);
    const float* p2 = per_vertex.data() + n * static_cast<std::size_t>(t[2]);
    Eigen::Matrix<float, n, 1> out;
    for (int k = 0; k < n; ++k)
        out[k] = b[0] * p0[k] + b[1] * p1[k] + b[2] * p2[k];
    return out;
}

/// The same blend of a per-vertex scalar.
float blend_at_texel(const UvRaster& raster, const MatrixX3i& triangles,
                     const std::vector<float>& per_vertex, std::size_t i) {
    const int f = raster.triangle[i];
    const float* b = &raster.bary[3 * i];
    return b[0] * per_vertex[std::size_t(triangles(f, 0))] +
           b[1] * per_vertex[std::size_t(triangles(f, 1))] +
           b[2] * per_vertex[std::size_t(triangles(f, 2))];
}

/// n made unit length; +z (towards the camera) for a zero normal.
Eigen::Vector3f unit_or_z(const Eigen::Vector3f& n) {
    const float length = n.norm();
    return length > 1e-12f ? Eigen::Vector3f(n / length) : Eigen::Vector3f::UnitZ();
}

/// The unit normal of the surface at face texel i: the blend of the vertex normals.
Eigen::Vector3f texel_normal(const UvRaster& raster, const MatrixX3i& triangles,
                             const MatrixX3f& normals, std::size_t i) {
    return unit_or_z(blend_at_texel(raster, triangles, normals, i));
}

/// The 256 linear values of a photo's codes under `transfer` (automatic reads as sRGB).
const float* decode_table(Transfer transfer, const SrgbTables& srgb) {
    static const std::array<float, 256> linear = [] {
        std::array<float, 256> table{};
        for (int v = 0; v < 256; ++v)
            table[std::size_t(v)] = v * (1.0f / 255);
        return table;
    }();
    return transfer == Transfer::linear ? linear.data() : srgb.to_linear;
}

/// A photo's value in linear light under `transfer` (automatic reads as sRGB).
inline float photo_decode(std::uint8_t v, Transfer transfer, const SrgbTables& srgb) {
    return decode_table(transfer, srgb)[v];
}
inline std::uint8_t photo_encode(float v, Transfer transfer, const SrgbTables& srgb) {
    return transfer == Transfer::linear
               ? static_cast<std::uint8_t>(std::clamp(v * 255 + 0.5f, 0.0f, 255.0f))
               : srgb.encode(v);
}
/// The colour at c through a decode table (SrgbTables::to_linear or decode_table's) in lanes 0-2,
/// times `scale` per lane and `factor`, in that order.
__m128 decode_rgb(const float* decode, const std::uint8_t* c, __m128 scale, float factor) {
    return _mm_mul_ps(_mm_mul_ps(_mm_setr_ps(decode[c[0]], decode[c[1]], decode[c[2]], 0), scale),
                      _mm_set1_ps(factor));
}
/// SrgbTables::encode of lanes 0-2 of `v` (lane 3 unused) into out[0..2]: the same codes, with
/// one square root for the three.
void encode_rgb(__m128 v, const SrgbTables& srgb, std::uint8_t* out) {
    // encode's "nothing above 0 -> code 0": maxps gives its second operand for a NaN, and the
    // table's first entry is code 0.
    v = _mm_min_ps(_mm_max_ps(v, _mm_setzero_ps()), _mm_set1_ps(1.0f));
    const __m128 index =
        _mm_add_ps(_mm_mul_ps(_mm_sqrt_ps(v), _mm_set1_ps(float(SrgbTables::encode_steps))),
                   _mm_set1_ps(0.5f));
    alignas(16) std::int32_t i[4];
    _mm_store_si128(reinterpret_cast<__m128i*>(i), _mm_cvttps_epi32(index));
    out[0] = srgb.to_srgb[i[0]];
    out[1] = srgb.to_srgb[i[1]];
    out[2] = srgb.to_srgb[i[2]];
}

Eigen::Vector3f photo_linear(const std::uint8_t* c, Transfer transfer,
                             const SrgbTables& srgb = srgb_tables()) {
    return {photo_decode(c[0], transfer, srgb), photo_decode(c[1], transfer, srgb),
            photo_decode(c[2], transfer, srgb)};
}

/// An sRGB colour (an albedo) in linear light.
Eigen::Vector3f linear_colour(const std::uint8_t* c, const SrgbTables& srgb = srgb_tables()) {
    return photo_linear(c, Transfer::srgb, srgb);
}

float luminance(const Eigen::Vector3f& c) {
    return 0.2126f * c.x() + 0.7152f * c.y() + 0.0722f * c.z();
}

/// The samples of the estimate: one row of basis values per texel, its linear luminance and the
/// photo's confidence in it.
struct Samples {
    Eigen::Matrix<float, Eigen::Dynamic, ShLight::count> basis;
    Eigen::VectorXf luminance, confidence;
    std::vector<std::size_t> texels;
};

/// The samples' linear luminance, the photo read with `transfer`.
void read_luminance(Samples& s, const ExtractedTexture& texture, Transfer transfer) {
    s.luminance.resize(static_cast<Eigen::Index>(s.texels.size()));
    for (std::size_t k = 0; k < s.texels.size(); ++k)
        s.luminance[Eigen::Index(k)] =
            luminance(photo_linear(&texture.color.pixels[3 * s.texels[k]], transfer));
}

Samples gather(const ExtractedTexture& texture, const MatrixX3f& normals, const Mesh& fitted,
               const UvRaster& raster, float min_confidence, Transfer transfer) {
    std::vector<std::size_t> texels;
    const int step = texel_step(raster.size);
    for (int y = step / 2; y < raster.size; y += step)
        for (int x = step / 2; x < raster.size; x += step) {
            const std::size_t i = static_cast<std::size_t>(y) * raster.size + x;
            if (raster.covers(i) && texture.confidence[i] >= min_confidence)
                texels.push_back(i);
        }
    Samples s;
    const auto n = static_cast<Eigen::Index>(texels.size());
    s.texels = texels;
    s.basis.resize(n, ShLight::count);
    s.luminance.resize(n);
    s.confidence.resize(n);
    for (Eigen::Index k = 0; k < n; ++k) {
        const std::size_t i = texels[std::size_t(k)];
        s.basis.row(k) = ShLight::basis(texel_normal(raster, fitted.triangles, normals, i));
        s.confidence[k] = texture.confidence[i];
    }
    read_luminance(s, texture, transfer);
    return s;
}

using Vector9d = Eigen::Matrix<double, ShLight::count, 1>;
using Matrix9d = Eigen::Matrix<double, ShLight::count, ShLight::count>;

/// The weighted normal equations of the luminance in the SH basis.
struct Moments {
    Matrix9d ata = Matrix9d::Zero();
    Vector9d atb = Vector9d::Zero();
};

Moments moments(const Samples& s, const Eigen::VectorXf& w) {
    const Eigen::Matrix<float, Eigen::Dynamic, ShLight::count> weighted =
        s.basis.array().colwise() * w.array();
    Moments m;
    m.ata = (weighted.transpose() * s.basis).cast<double>();
    m.atb = (weighted.transpose() * s.luminance).cast<double>();
    return m;
}

/// The SH coefficients of the irradiance of a distant light from unit direction d on a
/// Lambertian surface: the clamped cosine max(0, n . d) through bands 0..2 (A0 = pi,
/// A1 = 2 pi / 3, A2 = pi / 4, Ramamoorthi and Hanrahan).
Vector9d directional(const Eigen::Vector3f& d) {
    constexpr double pi = 3.14159265358979323846;
    const Eigen::Matrix<float, ShLight::count, 1> y = ShLight::basis(d);
    Vector9d w;
    for (int k = 0; k < ShLight::count; ++k)
        w[k] = (k == 0 ? pi : k < 4 ? 2 * pi / 3 : pi / 4) * y[k];
    return w;
}

/// The best physical light for the moments: a uniform ambient a >= 0 plus one distant light of
/// strength b >= 0 from a direction searched over 2048 directions of the camera's half sphere (each
/// a 2 x 2 least-squares problem on the moments, so the search is cheap). A fit of nine free
/// coefficients to half a sphere of normals can explain a fall-off towards the silhouette with
/// a negative ambient; this one cannot, and the final fit is held near it.
struct PhysicalLight {
    Vector9d ambient = Vector9d::Zero(), direct = Vector9d::Zero();  // their sum is the light
    Eigen::Vector3f direction = Eigen::Vector3f::UnitZ();
    Vector9d sum() const { return ambient + direct; }
};

/// The SH coefficients of a uniform light of shading 1.
Vector9d unit_ambient() {
    Vector9d ambient = Vector9d::Zero();
    ambient[0] = 1 / 0.282095;
    return ambient;
}

/// The least-squares a, b >= 0 of a x + b y for the 2 x 2 normal equations (gaa, gab, gbb;
/// ha, hb).
std::pair<double, double> nonnegative_pair(double gaa, double gab, double gbb, double ha,
                                           double hb) {
    const double det = gaa * gbb - gab * gab;
    double a = det > 0 ? (gbb * ha - gab * hb) / det : 0,
           b = det > 0 ? (gaa * hb - gab * ha) / det : 0;
    if (a < 0) {
        a = 0;
        b = gbb > 0 ? std::max(0.0, hb / gbb) : 0;
    } else if (b < 0) {
        b = 0;
        a = gaa > 0 ? std::max(0.0, ha / gaa) : 0;
    }
    return {a, b};
}

/// A distant light's direction and its irradiance coefficients (directional).
struct Direction {
    Eigen::Vector3f d;
    Vector9d w;
};

/// The 2048 directions of physical_light's search, spread evenly (a golden-angle spiral) over
/// the camera's half sphere (z >= 0: a light from behind lights none of what the photo sees,
/// and its band-limited form would only fit the silhouette's fall-off). Made once.
const std::vector<Direction>& search_directions() {
    static const std::vector<Direction> table = [] {
        constexpr int count = 2048;
        const double golden = 3.14159265358979323846 * (3 - std::sqrt(5.0));
        std::vector<Direction> directions(count);
        for (int i = 0; i < count; ++i) {
            const double z = 1 - (i + 0.5) / count, r = std::sqrt(1 - z * z);
            Direction& e = directions[std::size_t(i)];
            e.d = Eigen::Vector3f(float(r * std::cos(golden * i)), float(r * std::sin(golden * i)),
                                  float(z));
            e.w = directional(e.d);
        }
        return directions;
    }();
    return table;
}

PhysicalLight physical_light(const Moments& m) {
    const Vector9d ambient = unit_ambient();
    const double gaa = ambient.dot(m.ata * ambient), ha = ambient.dot(m.atb);
    PhysicalLight best;
    best.ambient = ambient * std::max(0.0, ha / gaa);
    double best_cost = best.ambient.dot(m.ata * best.ambient) - 2 * best.ambient.dot(m.atb);
    const Direction* chosen = nullptr;
    double chosen_a = 0, chosen_b = 0;
    for (const Direction& e : search_directions()) {
        const Vector9d mw = m.ata * e.w;
        const double gab = ambient.dot(mw), gbb = e.w.dot(mw), hb = e.w.dot(m.atb);
        const auto [a, b] = nonnegative_pair(gaa, gab, gbb, ha, hb);
        // The cost c' A c - 2 c' h of c = a ambient + b w, from the 2 x 2 terms.
        const double cost = a * a * gaa + 2 * a * b * gab + b * b * gbb - 2 * (a * ha + b * hb);
        if (cost < best_cost) {
            best_cost = cost;
            chosen = &e;
            chosen_a = a;
            chosen_b = b;
        }
    }
    if (chosen != nullptr) {
        best.ambient = chosen_a * ambient;
        best.direct = chosen_b * chosen->w;
        best.direction = chosen->d;
    }
    return best;
}

/// The residual's robust scale: 1.4826 x the median absolute residual.
double robust_scale(const Eigen::VectorXf& residual) {
    // Of at most 8192 evenly spread residuals: the scale, not the fit, and a fifth of the work.
    const Eigen::Index stride = std::max<Eigen::Index>(1, residual.size() / 8192);
    std::vector<float> magnitude;
    magnitude.reserve(static_cast<std::size_t>(residual.size() / stride + 1));
    for (Eigen::Index k = 0; k < residual.size(); k += stride)
        magnitude.push_back(std::abs(residual[k]));
    return 1.4826 * detail::nonnegative_median(magnitude);
}

/// Runs `body(y)` for every texel row, in parallel bands.
template <typename Body>
void for_rows(int size, Body&& body) {
    cv::parallel_for_(cv::Range(0, size), [&](const cv::Range& range) {
        for (int y = range.start; y < range.end; ++y)
            body(y);
    });
}

/// A robust fit: solve(weights) gives a light, shade(light) its shading at every sample; the
/// weights start at the confidences and are reweighted `iterations` times (Cauchy weights at
/// 2.385 x the residual's robust scale: shadows the light cannot explain and highlights fall
/// off alike).
struct Fit {
    PhysicalLight light;
    Eigen::VectorXf residual;
    double scale = 0;
};

template <typename Solve, typename Shade>
Fit reweighted(const Samples& s, int iterations, Solve&& solve, Shade&& shade) {
    Fit fit;
    Eigen::VectorXf weight = s.confidence;
    fit.light = solve(weight);
    for (int round = 0; round <= iterations; ++round) {
        fit.residual = s.luminance - shade(fit.light);
        fit.scale = std::max(robust_scale(fit.residual), 1e-4);
        if (round == iterations)
            break;
        const float k = static_cast<float>(1 / (2.385 * fit.scale));
        weight = s.confidence.array() / (1 + (fit.residual.array() * k).square());
        fit.light = solve(weight);
    }
    return fit;
}

}  // namespace

const char* transfer_name(Transfer transfer) noexcept {
    switch (transfer) {
        case Transfer::srgb:
            return "srgb";
        case Transfer::linear:
            return "linear";
        default:
            return "auto";
    }
}

Transfer parse_transfer(const std::string& name) {
    for (const Transfer t : {Transfer::automatic, Transfer::srgb, Transfer::linear})
        if (name == transfer_name(t))
            return t;
    fail(ErrorKind::usage, "transfer {}: expected auto, srgb or linear", name);
}

bool linear_reading_needed(const LightEstimate& srgb_a, const LightEstimate& srgb_b) noexcept {
    return light_from_side(srgb_a) || light_from_side(srgb_b);
}

Transfer choose_transfer(const LightEstimate& srgb_a, const LightEstimate& srgb_b,
                         const LightEstimate& linear_a, const LightEstimate& linear_b) noexcept {
    // Only a light well to the side spans the shading range that tells the curves apart.
    if (!linear_reading_needed(srgb_a, srgb_b))
        return Transfer::srgb;
    const double gain =
        linear_a.explained + linear_b.explained - srgb_a.explained - srgb_b.explained;
    return gain > linear_transfer_margin ? Transfer::linear : Transfer::srgb;
}

void LightOptions::validate() const {
    if (!(min_confidence >= 0.05f && min_confidence <= 1.0f))
        fail(ErrorKind::usage, "light min_confidence {}: expected 0.05..1", min_confidence);
    if (iterations < 0 || iterations > 20)
        fail(ErrorKind::usage, "light iterations {}: expected 0..20", iterations);
    if (!(shadow_floor >= 0.01f && shadow_floor <= 1.0f))
        fail(ErrorKind::usage, "light shadow_floor {}: expected 0.01..1", shadow_floor);
}

MatrixX3f camera_normals(const Mesh& fitted, const PhotoCamera& camera) {
    MatrixX3f normals;
    compute_vertex_normals(fitted.vertices, fitted.triangles, normals);
    return (normals * camera.rotation.transpose()).rowwise().normalized();
}

namespace {

/// Two unit vectors across `d` (unit): with it the frame (u, w, d) of a light from d.
std::pair<Eigen::Vector3f, Eigen::Vector3f> across(const Eigen::Vector3f& d) {
    const Eigen::Vector3f u =
        d.cross(std::abs(d.x()) < 0.9f ? Eigen::Vector3f::UnitX() : Eigen::Vector3f::UnitY())
            .normalized();
    return {u, d.cross(u)};
}

/// light_visibility with the camera-frame vertex normals at hand.
std::vector<float> visibility_on_grid(const Mesh& fitted, const PhotoCamera& camera,
                                      const MatrixX3f& normals, const Eigen::Vector3f& direction) {
    const Eigen::Index n = fitted.vertices.rows();
    const Eigen::Vector3f d = direction.normalized();
    const auto [u, w] = across(d);
    // The light's frame: (u, w) across the beam, depth along it (larger = nearer the light).
    Eigen::Matrix3f light_from_model;
    light_from_model.row(0) = u.transpose() * camera.rotation;
    light_from_model.row(1) = w.transpose() * camera.rotation;
    light_from_model.row(2) = d.transpose() * camera.rotation;
    const MatrixX3f q = fitted.vertices * light_from_model.transpose();
    if (n == 0 || !q.allFinite())
        return std::vector<float>(static_cast<std::size_t>(n), 1.0f);
    constexpr int cells = visibility_cells, margin = 2;
    const Eigen::Vector2f lo = q.leftCols<2>().colwise().minCoeff().transpose();
    const Eigen::Vector2f hi = q.leftCols<2>().colwise().maxCoeff().transpose();
    const float cell = std::max({hi.x() - lo.x(), hi.y() - lo.y(), 1e-6f}) / (cells - 2 * margin);
    const auto grid = [&](Eigen::Index v) {
        return Eigen::Vector2f((q(v, 0) - lo.x()) / cell + margin,
                               (q(v, 1) - lo.y()) / cell + margin);
    };
    std::vector<float> depth(std::size_t(cells) * cells, -std::numeric_limits<float>::infinity());
    for (Eigen::Index f = 0; f < fitted.triangles.rows(); ++f) {
        const int i0 = fitted.triangles(f, 0), i1 = fitted.triangles(f, 1),
                  i2 = fitted.triangles(f, 2);
        detail::max_depth_triangle(grid(i0), grid(i1), grid(i2), q(i0, 2), q(i1, 2), q(i2, 2), 0, 0,
                                   cells - 1, cells - 1, depth.data(), cells);
    }
    std::vector<float> visibility(static_cast<std::size_t>(n));
    for (Eigen::Index v = 0; v < n; ++v) {
        // A surface's own depth changes by up to tan(angle to the light) per cell: the bias
        // grows with it, so a lit slope does not shadow itself.
        const float cosine = std::max(0.2f, normals.row(v).dot(d));
        const float bias = cell * (1.5f + 2.0f * std::sqrt(1 - cosine * cosine) / cosine);
        const Eigen::Vector2f g = grid(v);
        const int cx = static_cast<int>(std::lround(g.x())),
                  cy = static_cast<int>(std::lround(g.y()));
        int lit = 0;
        for (int dy = -1; dy <= 1; ++dy)
            for (int dx = -1; dx <= 1; ++dx) {
                const int x = std::clamp(cx + dx, 0, cells - 1),
                          y = std::clamp(cy + dy, 0, cells - 1);
                lit += q(v, 2) + bias >= depth[std::size_t(y) * cells + x];
            }
        visibility[static_cast<std::size_t>(v)] = lit / 9.0f;
    }
    return visibility;
}

}  // namespace

std::vector<float> light_visibility(const Mesh& fitted, const PhotoCamera& camera,
                                    const Eigen::Vector3f& direction) {
    return visibility_on_grid(fitted, camera, camera_normals(fitted, camera), direction);
}

namespace {

/// The shadows the face casts under a distant light from `direction`: per vertex, per sample,
/// and the light's unit shading at each sample with them.
struct Shadows {
    Eigen::Vector3f direction;
    std::vector<float> visibility;  ///< per vertex
    Eigen::VectorXf sample_visibility;
    Vector9d unit_direct;
    Eigen::VectorXf direct;  ///< sample visibility x the unit light's shading
};

/// The fraction of the samples in the shadows (visibility below a half).
double shadowed_fraction(const Shadows& shadows) {
    return (shadows.sample_visibility.array() < 0.5f).cast<double>().mean();
}

Shadows cast_shadows(const Samples& s, const Mesh& fitted, const PhotoCamera& camera,
                     const MatrixX3f& normals, const UvRaster& raster,
                     const Eigen::Vector3f& direction) {
    const Eigen::Index n = s.basis.rows();
    Shadows out;
    out.direction = direction;
    out.visibility = visibility_on_grid(fitted, camera, normals, direction);
    out.sample_visibility.resize(n);
    for (Eigen::Index k = 0; k < n; ++k)
        out.sample_visibility[k] =
            blend_at_texel(raster, fitted.triangles, out.visibility, s.texels[std::size_t(k)]);
    out.unit_direct = directional(direction);
    out.direct = out.sample_visibility.cwiseProduct(s.basis * out.unit_direct.cast<float>());
    return out;
}

/// The strengths of the ambient and of the distant light refitted robustly with its shadows
/// (stage 2 of fit_light), in `iterations` reweighting rounds.
Fit fit_with_shadows(const Samples& s, const Shadows& shadows, int iterations) {
    const Eigen::Index n = s.basis.rows();
    const Eigen::VectorXf& direct = shadows.direct;
    const Vector9d& unit_direct = shadows.unit_direct;
    return reweighted(
        s, iterations,
        [&](const Eigen::VectorXf& weight) {
            const Eigen::VectorXd wd = weight.cast<double>(), y = direct.cast<double>(),
                                  l = s.luminance.cast<double>();
            const auto [a, b] = nonnegative_pair(wd.sum(), wd.dot(y), wd.dot(y.cwiseProduct(y)),
                                                 wd.dot(l), wd.dot(y.cwiseProduct(l)));
            PhysicalLight light;
            light.ambient = a * unit_ambient();
            light.direct = b * unit_direct;
            light.direction = shadows.direction;
            return light;
        },
        [&](const PhysicalLight& light) -> Eigen::VectorXf {
            return Eigen::VectorXf::Constant(n, float(light.ambient[0] * 0.282095)) +
                   direct * float(light.direct.norm() / unit_direct.norm());
        });
}

/// The robust cost of a fit's residual at a fixed scale (Cauchy, as the reweighting's), so
/// that fits to different shadows compare.
double cauchy_cost(const Samples& s, const Eigen::VectorXf& residual, double scale) {
    const double k = 1 / (2.385 * scale);
    double cost = 0;
    for (Eigen::Index i = 0; i < residual.size(); ++i)
        cost += s.confidence[i] * std::log1p(std::pow(residual[i] * k, 2));
    return cost;
}

/// A light's fit with its shadows.
struct ShadowFit {
    Fit fit;
    Shadows shadows;
};

/// The light's direction refined together with the shadows it casts: their shape depends on
/// the direction far more than the shading does (a light a few degrees nearer the face's plane
/// lengthens the nose's shadow across the cheek), so when the face casts shadows on itself the
/// eight directions shadow_search_deg around the shading's best are tried and the one whose
/// shadows explain the photo best (the smallest robust cost at the first fit's scale) is kept.
/// The candidates are ranked by fits of two reweighting rounds (they rank as the full fits do
/// on the shared photos; a depth map of half the cells did not), and the one kept is fitted in
/// full.
ShadowFit refine_with_shadows(const Samples& s, const Mesh& fitted, const PhotoCamera& camera,
                              const MatrixX3f& normals, const UvRaster& raster,
                              const LightOptions& options, const Eigen::Vector3f& direction,
                              double scale) {
    ShadowFit centre;
    centre.shadows = cast_shadows(s, fitted, camera, normals, raster, direction);
    centre.fit = fit_with_shadows(s, centre.shadows, options.iterations);
    if (shadowed_fraction(centre.shadows) < shadow_search_min_fraction)
        return centre;
    const int ranking_iterations = std::min(options.iterations, 2);
    const auto ranking_cost = [&](const Shadows& shadows) {
        return cauchy_cost(s, fit_with_shadows(s, shadows, ranking_iterations).residual, scale);
    };
    const double centre_cost = ranking_cost(centre.shadows);
    const auto [u, w] = across(direction);
    const float off = shadow_search_deg * std::numbers::pi_v<float> / 180;
    // The candidates side by side, each its own depth map and fit (on the pool's threads when
    // they are free: the pipeline estimates both photos at once, and OpenCV runs a loop called
    // while another runs on its caller's thread), the winner chosen in their order.
    std::array<std::optional<Shadows>, 8> candidates;
    std::array<double, 8> costs;
    costs.fill(std::numeric_limits<double>::infinity());
    cv::parallel_for_(cv::Range(0, 8), [&](const cv::Range& range) {
        for (int k = range.start; k < range.end; ++k) {
            const float around = k * std::numbers::pi_v<float> / 4;
            const Eigen::Vector3f d =
                (std::cos(off) * direction +
                 std::sin(off) * (std::cos(around) * u + std::sin(around) * w))
                    .normalized();
            if (d.z() <= 0)
                continue;  // behind the face: it lights none of what the photo sees
            candidates[k] = cast_shadows(s, fitted, camera, normals, raster, d);
            costs[k] = ranking_cost(*candidates[k]);
        }
    });
    std::optional<Shadows> best;  // a candidate better than the centre
    double best_cost = centre_cost;
    for (int k = 0; k < 8; ++k)
        if (costs[k] < best_cost) {
            best_cost = costs[k];
            best = std::move(candidates[k]);
        }
    if (!best)
        return centre;
    ShadowFit refined;
    refined.fit = fit_with_shadows(s, *best, options.iterations);
    refined.shadows = std::move(*best);
    return refined;
}

/// estimate_light's fit to gathered samples (their luminance read with `transfer`).
LightEstimate fit_light(const Samples& s, const MatrixX3f& normals, const Mesh& fitted,
                        const PhotoCamera& camera, const UvRaster& raster,
                        const LightOptions& options, Transfer transfer) {
    // 1. Direction and strengths with every surface facing the light lit.
    Fit fit = reweighted(
        s, options.iterations,
        [&](const Eigen::VectorXf& weight) { return physical_light(moments(s, weight)); },
        [&](const PhysicalLight& light) -> Eigen::VectorXf {
            return s.basis * light.sum().cast<float>();
        });
    // 2. The strengths again with the shadows the face casts under that light, the direction
    // refined with them.
    LightEstimate estimate;
    if (options.cast_shadows && fit.light.direct.squaredNorm() > 0) {
        ShadowFit refined = refine_with_shadows(s, fitted, camera, normals, raster, options,
                                                fit.light.direction, fit.scale);
        estimate.visibility = std::move(refined.shadows.visibility);
        estimate.shadowed = shadowed_fraction(refined.shadows);
        fit = std::move(refined.fit);
    }
    const Eigen::Index n = s.basis.rows();
    estimate.transfer = transfer;
    estimate.samples = static_cast<int>(n);
    estimate.residual = fit.scale;
    const double mean = s.luminance.cast<double>().mean();
    const double variance = (s.luminance.cast<double>().array() - mean).square().mean();
    const double unexplained = fit.residual.cast<double>().squaredNorm() / double(n);
    estimate.explained = variance > 0 ? std::max(0.0, 1 - unexplained / variance) : 0.0;
    // One shape for the three channels (the luminance's, far less confounded with the albedo's
    // colour pattern than three fits), scaled so that its bright level is 1: the light is grey
    // and the albedo keeps the photo's colour (match_albedo then brings photo B's to photo A's).
    const Eigen::VectorXf shading = s.luminance - fit.residual;
    const float bright = detail::percentile(
        std::vector<float>(shading.data(), shading.data() + shading.size()), 0.95);
    if (!(bright > 1e-6f))
        fail(ErrorKind::input, "light: the photo's face is black");
    for (int ch = 0; ch < 3; ++ch) {
        estimate.light.coefficients.col(ch) = (fit.light.sum() / bright).cast<float>();
        estimate.direct.coefficients.col(ch) = (fit.light.direct / bright).cast<float>();
    }
    return estimate;
}

}  // namespace

namespace {

/// The well-seen texels of a photo, or Error(input) when there are too few.
Samples gather_enough(const ExtractedTexture& texture, const MatrixX3f& normals, const Mesh& fitted,
                      const UvRaster& raster, const LightOptions& options, Transfer transfer) {
    options.validate();
    check_sizes(texture, normals, fitted, raster);
    Samples s = gather(texture, normals, fitted, raster, options.min_confidence, transfer);
    const auto n = static_cast<Eigen::Index>(s.texels.size());
    if (n < min_samples)
        fail(ErrorKind::input,
             "light: only {} texels are seen well enough to estimate the light (at least {})", n,
             min_samples);
    return s;
}

}  // namespace

bool light_from_side(const LightEstimate& estimate) noexcept {
    const float side = std::cos(static_cast<float>(linear_transfer_min_angle_deg) *
                                std::numbers::pi_v<float> / 180);
    return estimate.light.direction().z() <= side;
}

LightEstimate estimate_light(const ExtractedTexture& texture, const MatrixX3f& normals,
                             const Mesh& fitted, const PhotoCamera& camera, const UvRaster& raster,
                             const LightOptions& options) {
    const Transfer transfer =
        options.transfer == Transfer::linear ? Transfer::linear : Transfer::srgb;
    const Samples s = gather_enough(texture, normals, fitted, raster, options, transfer);
    return fit_light(s, normals, fitted, camera, raster, options, transfer);
}

ShadingMap shading_map(const LightEstimate& estimate, const MatrixX3f& normals, const Mesh& fitted,
                       const UvRaster& raster, const LightOptions& options) {
    options.validate();
    check_mesh(normals, fitted, raster);
    const bool shadows = !estimate.visibility.empty();
    if (shadows && estimate.visibility.size() != std::size_t(fitted.vertices.rows()))
        fail(ErrorKind::usage, "light: {} visibilities for {} vertices", estimate.visibility.size(),
             fitted.vertices.rows());
    // The lights' luminance (estimate_light's are grey): the ambient is band 0 alone.
    const Eigen::Vector3f weights(0.2126f, 0.7152f, 0.0722f);
    const Eigen::Matrix<float, ShLight::count, 1> direct = estimate.direct.coefficients * weights;
    const float ambient = 0.282095f * (estimate.light.coefficients * weights - direct)[0];
    const Eigen::Matrix<float, ShLight::count, 1> all = estimate.light.coefficients * weights;
    const std::size_t texels = static_cast<std::size_t>(raster.size) * raster.size;
    ShadingMap map;
    map.shading.assign(texels, 0.0f);
    if (shadows)
        map.visibility.assign(texels, 1.0f);
    const float floor = options.shadow_floor;
    // The shading at each vertex (its normal, its visibility), blended per texel: second-order
    // SH is smooth over a triangle, and one evaluation per vertex instead of per texel made the
    // map 2.7 x faster with the Yale albedos' agreement unchanged (docs/BENCHMARKS.md). Each
    // vertex's shading and visibility side by side, so a texel reads its triangle's once.
    const Eigen::Index vertices = fitted.vertices.rows();
    Eigen::Matrix<float, Eigen::Dynamic, 2, Eigen::RowMajor> vertex(vertices, 2);
    for (Eigen::Index v = 0; v < vertices; ++v) {
        const Eigen::Matrix<float, ShLight::count, 1> basis =
            ShLight::basis(unit_or_z(normals.row(v).transpose()));
        const float visible = shadows ? estimate.visibility[std::size_t(v)] : 1.0f;
        vertex(v, 0) = shadows ? ambient + visible * direct.dot(basis) : all.dot(basis);
        vertex(v, 1) = visible;
    }
    float* shading = map.shading.data();
    float* visibility = shadows ? map.visibility.data() : nullptr;
    for_rows(raster.size, [&](int y) {
        const std::size_t row = static_cast<std::size_t>(y) * raster.size;
        for (std::size_t i = row; i < row + raster.size; ++i) {
            if (!raster.covers(i))
                continue;
            const Eigen::Vector2f blended = blend_at_texel(raster, fitted.triangles, vertex, i);
            shading[i] = std::max(blended[0], floor);
            if (visibility)
                visibility[i] = blended[1];
        }
    });
    return map;
}

ExtractedTexture remove_light(const ExtractedTexture& texture, const ShadingMap& map,
                              const UvRaster& raster, const LightOptions& options,
                              const Eigen::Vector3f& gain) {
    options.validate();
    const std::size_t texels = static_cast<std::size_t>(raster.size) * raster.size;
    if (texture.color.width != raster.size || texture.color.height != raster.size ||
        texture.color.channels != 3 || texture.confidence.size() != texels ||
        map.shading.size() != texels)
        fail(ErrorKind::usage,
             "light: the texture or its shading map is not {0} x {0} RGB with a confidence",
             raster.size);
    ExtractedTexture albedo;
    albedo.color = Image(raster.size, raster.size);
    albedo.confidence.assign(texels, 0.0f);
    const float floor = options.shadow_floor;
    const bool shadows = map.visibility.size() == texels;
    const SrgbTables& srgb = srgb_tables();
    const float* decode = decode_table(options.transfer, srgb);
    const __m128 gains = _mm_setr_ps(gain[0], gain[1], gain[2], 0);
    // Raw pointers: the byte stores below may alias anything, which would make the compiler
    // reload every vector's data pointer per texel.
    const int* triangle = raster.triangle.data();
    const float* confidence = texture.confidence.data();
    const float* shading_of = map.shading.data();
    const float* visibility = shadows ? map.visibility.data() : nullptr;
    const std::uint8_t* photo = texture.color.pixels.data();
    std::uint8_t* colour = albedo.color.pixels.data();
    float* trusted = albedo.confidence.data();
    for_rows(raster.size, [&](int y) {
        const std::size_t row = static_cast<std::size_t>(y) * raster.size;
        for (std::size_t i = row; i < row + raster.size; ++i) {
            if (triangle[i] < 0 || confidence[i] <= 0)
                continue;
            const float shading = shading_of[i];
            const std::uint8_t* c = photo + 3 * i;
            const __m128 rgb = decode_rgb(decode, c, gains, 1 / shading);
            // Past white, all three channels scaled alike: a lifted bright skin keeps its hue
            // (clipping each channel would turn it grey-green).
            const float peak = _mm_cvtss_f32(_mm_max_ss(
                _mm_max_ss(rgb, _mm_shuffle_ps(rgb, rgb, 1)), _mm_shuffle_ps(rgb, rgb, 2)));
            const float scale = peak > 1.0f ? 1 / peak : 1.0f;
            encode_rgb(_mm_mul_ps(rgb, _mm_set1_ps(scale)), srgb, colour + 3 * i);
            // Deep shadow: the albedo is the noise of a dark pixel divided by little.
            const float lit = std::clamp(shading / (2 * floor), 0.0f, 1.0f);
            float trust = lit * lit * (3 - 2 * lit);
            // A cast shadow's edge on the model is not exactly the photo's: inside and along
            // it the other photo or the mirror know the albedo better.
            if (visibility)
                trust *= 0.2f + 0.8f * visibility[i];
            trusted[i] = confidence[i] * trust;
        }
    });
    return albedo;
}

Eigen::Vector3f match_albedo(const ExtractedTexture& a, const ExtractedTexture& b,
                             const UvRaster& raster, float min_confidence) {
    std::array<std::vector<float>, 3> ratio;
    const int step = texel_step(raster.size);
    for (int y = step / 2; y < raster.size; y += step)
        for (int x = step / 2; x < raster.size; x += step) {
            const std::size_t i = static_cast<std::size_t>(y) * raster.size + x;
            if (!raster.covers(i) || a.confidence[i] < min_confidence ||
                b.confidence[i] < min_confidence)
                continue;
            const Eigen::Vector3f ca = linear_colour(a.color.at(x, y)),
                                  cb = linear_colour(b.color.at(x, y));
            if ((ca.array() < 1e-3f).any() || (cb.array() < 1e-3f).any())
                continue;
            for (int ch = 0; ch < 3; ++ch)
                ratio[ch].push_back(ca[ch] / cb[ch]);
        }
    if (ratio[0].size() < std::size_t(min_samples))
        return Eigen::Vector3f::Ones();
    return {detail::percentile(std::move(ratio[0]), 0.5),
            detail::percentile(std::move(ratio[1]), 0.5),
            detail::percentile(std::move(ratio[2]), 0.5)};
}

void scale_albedo(Image& albedo, const Eigen::Vector3f& gain) {
    std::uint8_t table[3][256];
    for (int ch = 0; ch < 3; ++ch)
        for (int v = 0; v < 256; ++v)
            table[ch][v] = linear_to_srgb(srgb_to_linear(static_cast<std::uint8_t>(v)) * gain[ch]);
    for (std::size_t i = 0; i + 2 < albedo.pixels.size(); i += 3)
        for (int ch = 0; ch < 3; ++ch)
            albedo.pixels[i + ch] = table[ch][albedo.pixels[i + ch]];
}

Image apply_light(const Image& albedo, const ShadingMap& map, const UvRaster& raster,
                  const LightOptions& options, const Eigen::Vector3f& scale) {
    const std::size_t texels = static_cast<std::size_t>(raster.size) * raster.size;
    if (albedo.width != raster.size || albedo.height != raster.size || albedo.channels != 3 ||
        map.shading.size() != texels)
        fail(ErrorKind::usage, "light: the albedo or its shading map is not {0} x {0} RGB",
             raster.size);
    Image lit = albedo;
    const SrgbTables& srgb = srgb_tables();
    const float* decode = srgb.to_linear;
    const __m128 scales = _mm_setr_ps(scale[0], scale[1], scale[2], 0);
    // Raw pointers, as in remove_light: the byte stores may alias anything.
    const int* triangle = raster.triangle.data();
    const float* shading = map.shading.data();
    std::uint8_t* colour = lit.pixels.data();
    const bool linear = options.transfer == Transfer::linear;
    for_rows(raster.size, [&](int y) {
        const std::size_t row = static_cast<std::size_t>(y) * raster.size;
        for (std::size_t i = row; i < row + raster.size; ++i) {
            if (triangle[i] < 0)
                continue;
            std::uint8_t* c = colour + 3 * i;
            const __m128 v = decode_rgb(decode, c, scales, shading[i]);
            if (!linear) {
                encode_rgb(v, srgb, c);
                continue;
            }
            alignas(16) float out[4];
            _mm_store_ps(out, v);
            for (int ch = 0; ch < 3; ++ch)
                c[ch] = photo_encode(out[ch], Transfer::linear, srgb);
        }
    });
    return lit;
}

}  // namespace facetween::texture
