#pragma once
// facetween's own image type, so that the core and most modules do not depend on OpenCV.

#include <cstddef>
#include <cstdint>
#include <vector>

namespace facetween {

/// An 8-bit image, interleaved channels, rows top to bottom, no padding.
/// `pixels` holds width * height * channels bytes; pixel (x, y) channel c is at
/// pixels[(y * width + x) * channels + c]. Colour images are RGB (not BGR) or RGBA.
struct Image {
    int width = 0;
    int height = 0;
    int channels = 3;
    std::vector<std::uint8_t> pixels;

    Image() = default;
    /// A width x height image of `channels` channels, every byte set to `fill`.
    Image(int width, int height, int channels = 3, std::uint8_t fill = 0)
        : width(width),
          height(height),
          channels(channels),
          pixels(static_cast<std::size_t>(width) * height * channels, fill) {}

    bool empty() const noexcept { return width <= 0 || height <= 0; }
    std::size_t row_stride() const noexcept { return static_cast<std::size_t>(width) * channels; }
    std::uint8_t* at(int x, int y) noexcept {
        return pixels.data() + y * row_stride() + x * channels;
    }
    const std::uint8_t* at(int x, int y) const noexcept {
        return pixels.data() + y * row_stride() + x * channels;
    }
};

}  // namespace facetween
