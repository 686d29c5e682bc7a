#pragma once
// A photo's light as second-order spherical harmonics (9 coefficients per colour channel): the
// irradiance a Lambertian surface of normal n receives, in linear RGB [Ramamoorthi and Hanrahan
// 2001, "An efficient representation for irradiance environment maps"; the light model of the
// 3DMM fits of Zhang and Samaras and of DECA]. Estimated per photo by texture/light.hpp, stored in
// the scene and report.json, applied by the renderer's relit shading.

#include <algorithm>
#include <cmath>
#include <cstdint>

#include <Eigen/Core>

namespace facetween {

/// Irradiance of a Lambertian surface as a function of its unit normal n = (x, y, z) in the
/// photo's camera frame (x right, y up, z towards the camera): per channel c,
/// shading_c(n) = sum_k coefficients(k, c) Y_k(n) with the real SH basis Y_k of bands 0..2 in the
/// order Y00, Y1-1 (y), Y10 (z), Y11 (x), Y2-2 (xy), Y2-1 (yz), Y20 (3z^2 - 1), Y21 (xz),
/// Y22 (x^2 - y^2). A surface of linear albedo rho then shows rho * shading(n) in linear RGB.
struct ShLight {
    static constexpr int count = 9;
    Eigen::Matrix<float, count, 3> coefficients = Eigen::Matrix<float, count, 3>::Zero();

    /// The nine basis values at unit normal n.
    static Eigen::Matrix<float, count, 1> basis(const Eigen::Vector3f& n) noexcept {
        Eigen::Matrix<float, count, 1> y;
        y << 0.282095f, 0.488603f * n.y(), 0.488603f * n.z(), 0.488603f * n.x(),
            1.092548f * n.x() * n.y(), 1.092548f * n.y() * n.z(),
            0.315392f * (3 * n.z() * n.z() - 1), 1.092548f * n.x() * n.z(),
            0.546274f * (n.x() * n.x() - n.y() * n.y());
        return y;
    }
    /// Linear RGB shading at unit normal n (may be negative where the fit extrapolates: clamp).
    Eigen::Vector3f shade(const Eigen::Vector3f& n) const noexcept {
        return coefficients.transpose() * basis(n);
    }
    /// A light of constant shading `level` in every channel (no direction).
    static ShLight ambient(float level) noexcept {
        ShLight light;
        light.coefficients.row(0).setConstant(level / 0.282095f);
        return light;
    }
    /// The direction the first band points to (unit, camera frame; (0, 0, 1) for a light
    /// without direction), from the channels' mean: where the light comes from.
    Eigen::Vector3f direction() const noexcept {
        const Eigen::Vector3f band1 = coefficients.block<3, 3>(1, 0).rowwise().mean();
        const Eigen::Vector3f d(band1(2), band1(0), band1(1));  // (x, y, z) from (Y11, Y1-1, Y10)
        return d.norm() > 1e-12f ? Eigen::Vector3f(d.normalized()) : Eigen::Vector3f::UnitZ();
    }
    /// How directional the light is: |band 1| / band 0 over the channels' mean, 0 for a uniform
    /// light, about 1.15 for a single distant light on a Lambertian surface.
    float directionality() const noexcept {
        const float dc = coefficients.row(0).mean();
        const Eigen::Vector3f band1 = coefficients.block<3, 3>(1, 0).rowwise().mean();
        return dc > 1e-12f ? band1.norm() / dc : 0.0f;
    }
    bool is_finite() const noexcept { return coefficients.allFinite(); }
};

/// sRGB <-> linear for 8-bit colours, by table (take a reference once for loops over texels).
struct SrgbTables {
    static constexpr int encode_steps = 8191;
    float to_linear[256];
    /// Indexed by sqrt(linear) x encode_steps: sRGB is close to a power 1/2.4, so its slope in
    /// sqrt(linear) stays below about 1.45 and every entry is within 0.05 grey levels of the
    /// exact code's rounding, in 8 KB.
    std::uint8_t to_srgb[encode_steps + 1];

    float decode(std::uint8_t value) const noexcept { return to_linear[value]; }
    /// The nearest 8-bit sRGB code of a linear value, clamped to [0, 1] (NaN gives 0).
    std::uint8_t encode(float value) const noexcept {
        if (!(value > 0.0f))
            return 0;
        return to_srgb[static_cast<int>(std::sqrt(std::min(value, 1.0f)) * encode_steps + 0.5f)];
    }
};
const SrgbTables& srgb_tables() noexcept;

inline float srgb_to_linear(std::uint8_t value) noexcept {
    return srgb_tables().decode(value);
}
inline std::uint8_t linear_to_srgb(float value) noexcept {
    return srgb_tables().encode(value);
}

}  // namespace facetween
