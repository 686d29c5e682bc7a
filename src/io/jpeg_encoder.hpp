#pragma once

#include <cstdint>
#include <vector>

#include "facetween/core/image.hpp"

namespace facetween::io::detail {

/// The baseline JPEG file (libjpeg, 4:2:0 chroma for colour) of an 8-bit grey or RGB image at
/// `quality` 1..100 (clamped). Throws Error(internal) for an empty image, another channel
/// count, pixels that do not fill it, or a failure inside libjpeg.
std::vector<std::uint8_t> encode_jpeg(const Image& image, int quality);

}  // namespace facetween::io::detail
