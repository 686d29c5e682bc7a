#pragma once

#include <cstdint>
#include <vector>

#include "facetween/core/image.hpp"

namespace facetween::io::detail {

/// The PNG file of an 8-bit grey, RGB or RGBA image; `level` is libdeflate's (1 fast .. 12
/// small, clamped). Throws Error(internal) for an empty image or another channel count.
std::vector<std::uint8_t> encode_png(const Image& image, int level);

}  // namespace facetween::io::detail
