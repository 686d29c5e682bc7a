#pragma once
// Encoded test images made in memory (never copied from anywhere): PNG chunks with correct CRCs,
// JPEGs with an EXIF orientation, CMYK JPEGs (libjpeg), animated GIFs (giflib), BMPs of every
// kind the format allows. Used by the io
// tests and by the fuzzers' seed generator.

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace facetween::test {

using Bytes = std::vector<std::uint8_t>;

/// cv::imencode of `mat` (OpenCV channel order: BGR / BGRA) as ".png", ".jpg", ".bmp", ".tiff",
/// ".webp"; aborts the test program when OpenCV cannot encode it.
Bytes encode_cv(const cv::Mat& mat, const std::string& extension,
                const std::vector<int>& params = {});

/// CRC-32 of PNG chunks (computed here independently of the library under test).
std::uint32_t png_crc(const std::uint8_t* data, std::size_t size);

/// One PNG chunk: length, type, data, CRC.
Bytes png_chunk(const std::string& type, const Bytes& data);

/// A PNG whose IHDR declares `width` x `height` (8-bit RGB) with a one-byte IDAT and IEND, all
/// CRCs correct: a header-only image for size limits.
Bytes png_declaring(std::uint32_t width, std::uint32_t height);

/// `jpeg` with an APP1 Exif segment holding orientation tag 0x0112 = `orientation` inserted
/// right after SOI. `big_endian` selects the "MM" TIFF byte order instead of "II".
Bytes with_exif_orientation(const Bytes& jpeg, int orientation, bool big_endian = false);

/// A CMYK JPEG written with libjpeg (Adobe convention: stored values are 255 - ink, as
/// Photoshop writes them). `cmyk` holds width * height * 4 ink values (0 = no ink).
Bytes cmyk_jpeg(int width, int height, const std::vector<std::uint8_t>& cmyk);

/// An animated GIF (giflib): each frame is width x height palette indices into `palette`
/// (RGB triples, 256 entries used at most), full-frame, 10 ms apart, looping.
Bytes animated_gif(int width, int height, const std::vector<std::array<std::uint8_t, 3>>& palette,
                   const std::vector<std::vector<std::uint8_t>>& frames);

/// What a BMP file holds, for write_bmp.
struct BmpSpec {
    int width = 0, height = 0;  // height < 0: top-down
    int bits = 24;
    std::uint32_t compression = 0;
    std::uint32_t header = 40;         // 12 (core), 40 (info) or 124 (V5)
    std::vector<std::uint32_t> masks;  // written after a 40-byte header or inside V5's
    std::vector<std::array<std::uint8_t, 3>> palette;  // RGB
    Bytes pixels;                                      // rows as stored, padded
};

/// A BMP file of `spec`, written byte by byte from the format's description (not by the decoder
/// under test): the file header, a core (12), info (40) or V5 (124) header, the masks after an
/// info header (or inside V5's), the palette and the pixel bytes as given.
Bytes write_bmp(const BmpSpec& spec);

/// A width x height BGR test pattern whose four quadrants have distinct colours (top-left red,
/// top-right green, bottom-left blue, bottom-right yellow, in RGB terms): any flip or rotation
/// changes it.
cv::Mat quadrant_pattern(int width, int height);

}  // namespace facetween::test
