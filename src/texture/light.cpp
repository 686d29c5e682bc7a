#include "facetween/texture/light.hpp"

#include <algorithm>
#include <cmath>

#include <Eigen/Cholesky>
#include <opencv2/core.hpp>

#include "facetween/core/error.hpp"
#include "facetween/core/normals.hpp"

namespace facetween::texture {
namespace {

constexpr int min_samples = 500;
/// The estimate samples every texel_step-th texel in x and y: about 40 000 samples at 1024 x
/// 1024, plenty for nine coefficients, and a few milliseconds.
int texel_step(int size) {
    return std::max(1, size / 256);
}

void check_sizes(const ExtractedTexture& texture, const MatrixX3f& normals, const Mesh& fitted,
                 const UvRaster& raster) {
    const std::size_t texels = static_cast<std::size_t>(raster.size) * raster.size;
    if (texture.color.width != raster.size || texture.color.height != raster.size ||
        texture.color.channels != 3 || texture.confidence.size() != texels)
        fail(ErrorKind::usage, "light: the texture is not {0} x {0} RGB with a confidence",
             raster.size);
    if (normals.rows() != fitted.vertices.rows() ||
        fitted.triangles.rows() != raster.triangle_count ||
        fitted.vertices.rows() != raster.vertex_count)
        fail(ErrorKind::usage, "light: mesh, normals and UV raster disagree in size");
}

/// The raster's barycentric blend at face texel i of a per-vertex quantity (#V x 3 rows) over
/// the vertices of the texel's triangle.
Eigen::Vector3f blend_at_texel(const UvRaster& raster, const MatrixX3i& triangles,
                               const MatrixX3f& per_vertex, std::size_t i) {
    const int f = raster.triangle[i];
    const float* b = &raster.bary[3 * i];
    return b[0] * per_vertex.row(triangles(f, 0)).transpose() +
           b[1] * per_vertex.row(triangles(f, 1)).transpose() +
           b[2] * per_vertex.row(triangles(f, 2)).transpose();
}

/// The unit normal of the surface at face texel i: the blend of the vertex normals.
Eigen::Vector3f texel_normal(const UvRaster& raster, const MatrixX3i& triangles,
                             const MatrixX3f& normals, std::size_t i) {
    const Eigen::Vector3f n = blend_at_texel(raster, triangles, normals, i);
    const float length = n.norm();
    return length > 1e-12f ? Eigen::Vector3f(n / length) : Eigen::Vector3f::UnitZ();
}

/// Each vertex's shading under `light` (#V x 3, linear), clamped below at `floor`.
MatrixX3f vertex_shading(const MatrixX3f& normals, const ShLight& light, float floor) {
    MatrixX3f shading(normals.rows(), 3);
    for (Eigen::Index v = 0; v < normals.rows(); ++v)
        shading.row(v) = light.shade(normals.row(v).transpose()).cwiseMax(floor).transpose();
    return shading;
}

// The shading at a face texel is blend_at_texel of the vertex shadings: second-order SH
// shading is smooth, so interpolating it differs from evaluating it at the interpolated normal
// far below a grey level on the model's mesh, and costs 9 products.

Eigen::Vector3f linear_colour(const std::uint8_t* c, const SrgbTables& srgb = srgb_tables()) {
    return {srgb.decode(c[0]), srgb.decode(c[1]), srgb.decode(c[2])};
}

float luminance(const Eigen::Vector3f& c) {
    return 0.2126f * c.x() + 0.7152f * c.y() + 0.0722f * c.z();
}

/// The samples of the estimate: one row of basis values per texel, its linear luminance and the
/// photo's confidence in it.
struct Samples {
    Eigen::Matrix<float, Eigen::Dynamic, ShLight::count> basis;
    Eigen::VectorXf luminance, confidence;
};

Samples gather(const ExtractedTexture& texture, const MatrixX3f& normals, const Mesh& fitted,
               const UvRaster& raster, float min_confidence) {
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
    s.basis.resize(n, ShLight::count);
    s.luminance.resize(n);
    s.confidence.resize(n);
    for (Eigen::Index k = 0; k < n; ++k) {
        const std::size_t i = texels[std::size_t(k)];
        s.basis.row(k) = ShLight::basis(texel_normal(raster, fitted.triangles, normals, i));
        s.luminance[k] = luminance(linear_colour(&texture.color.pixels[3 * i]));
        s.confidence[k] = texture.confidence[i];
    }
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
Vector9d physical_light(const Moments& m) {
    Vector9d ambient = Vector9d::Zero();
    ambient[0] = 1 / 0.282095;  // shading 1 everywhere
    const double gaa = ambient.dot(m.ata * ambient), ha = ambient.dot(m.atb);
    Vector9d best = ambient * std::max(0.0, ha / gaa);
    double best_cost = best.dot(m.ata * best) - 2 * best.dot(m.atb);
    constexpr int directions = 2048;
    const double golden = 3.14159265358979323846 * (3 - std::sqrt(5.0));
    for (int i = 0; i < directions; ++i) {
        // Lights on the camera's side (z >= 0): a light from behind lights none of what the
        // photo sees, and its band-limited form would only fit the silhouette's fall-off.
        const double z = 1 - (i + 0.5) / directions, r = std::sqrt(1 - z * z);
        const Eigen::Vector3f d(float(r * std::cos(golden * i)), float(r * std::sin(golden * i)),
                                float(z));
        const Vector9d w = directional(d);
        const Vector9d mw = m.ata * w;
        const double gab = ambient.dot(mw), gbb = w.dot(mw), hb = w.dot(m.atb);
        const double det = gaa * gbb - gab * gab;
        double a = det > 0 ? (gbb * ha - gab * hb) / det : 0,
               b = det > 0 ? (gaa * hb - gab * ha) / det : 0;
        if (a < 0) {
            a = 0;
            b = std::max(0.0, hb / gbb);
        } else if (b < 0) {
            b = 0;
            a = std::max(0.0, ha / gaa);
        }
        const Vector9d c = a * ambient + b * w;
        const double cost = c.dot(m.ata * c) - 2 * c.dot(m.atb);
        if (cost < best_cost) {
            best_cost = cost;
            best = c;
        }
    }
    return best;
}

/// The residual's robust scale: 1.4826 x the median absolute residual.
double robust_scale(const Eigen::VectorXf& residual) {
    std::vector<float> magnitude(residual.data(), residual.data() + residual.size());
    if (magnitude.empty())
        return 0;
    for (float& r : magnitude)
        r = std::abs(r);
    const auto mid = magnitude.begin() + static_cast<std::ptrdiff_t>(magnitude.size() / 2);
    std::nth_element(magnitude.begin(), mid, magnitude.end());
    return 1.4826 * *mid;
}

float percentile(std::vector<float> values, double q) {
    if (values.empty())
        return 0;
    const auto at = values.begin() + static_cast<std::ptrdiff_t>(q * double(values.size() - 1));
    std::nth_element(values.begin(), at, values.end());
    return *at;
}

/// Runs `body(y)` for every texel row, in parallel bands.
template <typename Body>
void for_rows(int size, Body&& body) {
    cv::parallel_for_(cv::Range(0, size), [&](const cv::Range& range) {
        for (int y = range.start; y < range.end; ++y)
            body(y);
    });
}

}  // namespace

void LightOptions::validate() const {
    if (!(min_confidence >= 0.05f && min_confidence <= 1.0f))
        fail(ErrorKind::usage, "light min_confidence {}: expected 0.05..1", min_confidence);
    if (iterations < 0 || iterations > 20)
        fail(ErrorKind::usage, "light iterations {}: expected 0..20", iterations);
    if (!(shadow_floor >= 0.01f && shadow_floor <= 1.0f))
        fail(ErrorKind::usage, "light shadow_floor {}: expected 0.01..1", shadow_floor);
}

MatrixX3f camera_normals(const Mesh& fitted, const ScaledOrthoCamera& camera) {
    MatrixX3f normals;
    compute_vertex_normals(fitted.vertices, fitted.triangles, normals);
    return (normals * camera.rotation.transpose()).rowwise().normalized();
}

LightEstimate estimate_light(const ExtractedTexture& texture, const MatrixX3f& normals,
                             const Mesh& fitted, const UvRaster& raster,
                             const LightOptions& options) {
    options.validate();
    check_sizes(texture, normals, fitted, raster);
    const Samples s = gather(texture, normals, fitted, raster, options.min_confidence);
    const Eigen::Index n = s.basis.rows();
    if (n < min_samples)
        fail(ErrorKind::input,
             "light: only {} texels are seen well enough to estimate the light (at least {})", n,
             min_samples);
    Eigen::VectorXf weight = s.confidence;
    Eigen::Matrix<float, ShLight::count, 1> c = physical_light(moments(s, weight)).cast<float>();
    Eigen::VectorXf residual;
    double scale = 0;
    for (int round = 0; round <= options.iterations; ++round) {
        residual = s.luminance - s.basis * c;
        scale = std::max(robust_scale(residual), 1e-4);
        if (round == options.iterations)
            break;
        // Cauchy weights at 2.385 x the scale; shadows the light cannot explain (residual
        // negative) and highlights (positive) fall off alike.
        const float k = static_cast<float>(1 / (2.385 * scale));
        weight = s.confidence.array() / (1 + (residual.array() * k).square());
        c = physical_light(moments(s, weight)).cast<float>();
    }
    LightEstimate estimate;
    estimate.samples = static_cast<int>(n);
    estimate.residual = scale;
    const double mean = s.luminance.cast<double>().mean();
    const double variance = (s.luminance.cast<double>().array() - mean).square().mean();
    const double unexplained = residual.cast<double>().squaredNorm() / double(n);
    estimate.explained = variance > 0 ? std::max(0.0, 1 - unexplained / variance) : 0.0;
    // One shape for the three channels (the luminance's, far less confounded with the albedo's
    // colour pattern than three fits), scaled so that its bright level is 1: the light is grey
    // and the albedo keeps the photo's colour (match_albedo then brings photo B's to photo A's).
    const Eigen::VectorXf shading = s.basis * c;
    const float bright =
        percentile(std::vector<float>(shading.data(), shading.data() + shading.size()), 0.95);
    if (!(bright > 1e-6f))
        fail(ErrorKind::input, "light: the photo's face is black");
    for (int ch = 0; ch < 3; ++ch)
        estimate.light.coefficients.col(ch) = c / bright;
    return estimate;
}

ExtractedTexture remove_light(const ExtractedTexture& texture, const MatrixX3f& normals,
                              const Mesh& fitted, const UvRaster& raster, const ShLight& light,
                              const LightOptions& options, const Eigen::Vector3f& gain) {
    options.validate();
    check_sizes(texture, normals, fitted, raster);
    ExtractedTexture albedo;
    albedo.color = Image(raster.size, raster.size);
    albedo.confidence.assign(texture.confidence.size(), 0.0f);
    const float floor = options.shadow_floor;
    const MatrixX3f vertex = vertex_shading(normals, light, floor);
    const SrgbTables& srgb = srgb_tables();
    for_rows(raster.size, [&](int y) {
        for (int x = 0; x < raster.size; ++x) {
            const std::size_t i = static_cast<std::size_t>(y) * raster.size + x;
            if (!raster.covers(i) || texture.confidence[i] <= 0)
                continue;
            const Eigen::Vector3f shading = blend_at_texel(raster, fitted.triangles, vertex, i);
            const Eigen::Vector3f a = linear_colour(texture.color.at(x, y), srgb)
                                          .cwiseQuotient(shading)
                                          .cwiseProduct(gain);
            std::uint8_t* out = albedo.color.at(x, y);
            for (int ch = 0; ch < 3; ++ch)
                out[ch] = srgb.encode(a[ch]);
            // Deep shadow: the albedo is the noise of a dark pixel divided by little.
            const float lit = std::clamp(luminance(shading) / (2 * floor), 0.0f, 1.0f);
            albedo.confidence[i] = texture.confidence[i] * lit * lit * (3 - 2 * lit);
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
    return {percentile(std::move(ratio[0]), 0.5), percentile(std::move(ratio[1]), 0.5),
            percentile(std::move(ratio[2]), 0.5)};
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

Image apply_light(const Image& albedo, const MatrixX3f& normals, const Mesh& fitted,
                  const UvRaster& raster, const ShLight& light, const LightOptions& options) {
    if (albedo.width != raster.size || albedo.height != raster.size || albedo.channels != 3)
        fail(ErrorKind::usage, "light: the albedo is not {0} x {0} RGB", raster.size);
    Image lit = albedo;
    const MatrixX3f vertex = vertex_shading(normals, light, options.shadow_floor);
    const SrgbTables& srgb = srgb_tables();
    for_rows(raster.size, [&](int y) {
        for (int x = 0; x < raster.size; ++x) {
            const std::size_t i = static_cast<std::size_t>(y) * raster.size + x;
            if (!raster.covers(i))
                continue;
            const Eigen::Vector3f shading = blend_at_texel(raster, fitted.triangles, vertex, i);
            std::uint8_t* c = lit.at(x, y);
            const Eigen::Vector3f v = linear_colour(c, srgb).cwiseProduct(shading);
            for (int ch = 0; ch < 3; ++ch)
                c[ch] = srgb.encode(v[ch]);
        }
    });
    return lit;
}

}  // namespace facetween::texture
