#pragma once
// Damaged image files made from good ones in memory (nothing copied from anywhere): the cases a
// decoder library would print about on stderr. Used by the io tests and the CLI decoder tests.

#include <cstdint>
#include <vector>

namespace facetween::test {

using Bytes = std::vector<std::uint8_t>;

/// `jpeg` with its frame header (SOF) changed to declare `width` x `height`: the image data
/// then ends long before the picture does, while the file still reaches its end marker.
Bytes jpeg_declaring(const Bytes& jpeg, int width, int height);

/// `jpeg` with `count` bytes of its scan data, starting `at` (0..1) of the way through it,
/// replaced by pseudo-random bytes (never 0xFF, so no marker appears).
Bytes garble_jpeg_scan(const Bytes& jpeg, double at, std::size_t count, unsigned seed);

/// A 54-byte PNG: signature, IHDR, IEND (before any IDAT), 9 bytes after it; every CRC correct.
Bytes png_iend_out_of_place();

/// `webp` (a lossy WebP) with its VP8 bitstream after the frame header overwritten.
Bytes garble_webp(const Bytes& webp);

/// `tiff` (little-endian, as OpenCV writes it) with its compression tag set to an unknown scheme.
Bytes tiff_with_unknown_compression(const Bytes& tiff);

/// `gif` with the image data of every frame after the first replaced by bytes no LZW decoder
/// accepts (code size 11, all bits set), the block structure left intact.
Bytes gif_with_corrupt_later_frames(const Bytes& gif);

}  // namespace facetween::test
