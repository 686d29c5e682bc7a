#pragma once
// Arithmetic on packed 8-bit RGBX texels (one std::uint32_t each, R in the low byte), two
// channels per 32-bit multiply: what the texture extraction and the texture morph sample with.

#include <cstdint>

namespace facetween {

/// Linear blend of two RGBX texels with weight w in [0, 256] towards q, rounded.
inline std::uint32_t lerp_rgbx(std::uint32_t p, std::uint32_t q, std::uint32_t w) {
    const std::uint32_t iw = 256 - w;
    const std::uint32_t rb =
        (((p & 0x00FF00FFu) * iw + (q & 0x00FF00FFu) * w + 0x00800080u) >> 8) & 0x00FF00FFu;
    const std::uint32_t gx =
        ((((p >> 8) & 0x00FF00FFu) * iw + ((q >> 8) & 0x00FF00FFu) * w + 0x00800080u) >> 8) &
        0x00FF00FFu;
    return rb | (gx << 8);
}

}  // namespace facetween
