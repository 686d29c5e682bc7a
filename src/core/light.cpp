// sRGB transfer functions for 8-bit colours, by table.

#include "facetween/core/light.hpp"

#include <algorithm>
#include <cmath>
#include <vector>

namespace facetween {
namespace {

double decode(double v) {
    return v <= 0.04045 ? v / 12.92 : std::pow((v + 0.055) / 1.055, 2.4);
}
double encode(double v) {
    return v <= 0.0031308 ? 12.92 * v : 1.055 * std::pow(v, 1 / 2.4) - 0.055;
}

constexpr int encode_steps = 65535;  // linear quantisation of the encode table

struct Tables {
    float to_linear[256];
    std::vector<std::uint8_t> to_srgb;
    Tables() : to_srgb(encode_steps + 1) {
        for (int i = 0; i < 256; ++i)
            to_linear[i] = static_cast<float>(decode(i / 255.0));
        for (int i = 0; i <= encode_steps; ++i)
            to_srgb[i] = static_cast<std::uint8_t>(
                std::clamp(std::lround(255 * encode(double(i) / encode_steps)), 0L, 255L));
    }
};

const Tables& tables() {
    static const Tables t;
    return t;
}

}  // namespace

float srgb_to_linear(std::uint8_t value) noexcept {
    return tables().to_linear[value];
}

std::uint8_t linear_to_srgb(float value) noexcept {
    if (!(value > 0.0f))  // also NaN
        return 0;
    const float v = std::min(value, 1.0f);
    return tables().to_srgb[static_cast<std::size_t>(v * encode_steps + 0.5f)];
}

}  // namespace facetween
