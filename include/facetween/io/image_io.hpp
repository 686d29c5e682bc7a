#pragma once
// Image decoding and encoding. Untrusted bytes are checked before anything is allocated:
// the format is sniffed from the content (not the file name), the dimensions are read from the
// header, and truncated files are refused rather than decoded into grey garbage.

#include <cstdint>
#include <filesystem>
#include <span>
#include <string>

#include "facetween/core/image.hpp"

namespace facetween::io {

/// Image container formats recognised from their first bytes.
enum class ImageFormat { unknown, jpeg, png, gif, bmp, tiff, webp };

/// Name of a format ("JPEG", "PNG", ...).
const char* format_name(ImageFormat format) noexcept;

/// What the header says, read without decoding the pixels.
struct ImageInfo {
    ImageFormat format = ImageFormat::unknown;
    int width = 0;        ///< as stored, before the EXIF orientation is applied
    int height = 0;
    int orientation = 1;  ///< EXIF orientation 1..8 (1 = upright), 1 when there is none
};

struct LoadImageOptions {
    /// Images with more pixels than this are refused before decoding (Error(input)).
    std::int64_t max_pixels = 100'000'000;
    /// Rotate / flip into the upright frame given by the EXIF orientation tag.
    bool apply_orientation = true;
};

/// Reads the header of an encoded image. `name` is used in error messages only.
/// Throws Error(input) for an empty buffer, an unknown format or a header that cannot be parsed.
ImageInfo read_image_info(std::span<const std::uint8_t> bytes, const std::string& name);

/// Decodes JPEG, PNG, BMP, TIFF, WebP (OpenCV) or GIF (first frame, stb_image) into an 8-bit RGB
/// image (3 channels): grey is expanded, alpha is composited over white, 16-bit and float
/// samples are scaled to 8 bits, and the EXIF orientation is applied.
/// Throws Error(input) naming `name` when the data is empty, not an image, truncated, corrupt,
/// or larger than options.max_pixels.
Image decode_image(std::span<const std::uint8_t> bytes, const std::string& name,
                   const LoadImageOptions& options = {});

/// Reads and decodes the file at `path` (see decode_image). A missing file, a directory or an
/// unreadable file is Error(input) naming it.
Image load_image(const std::filesystem::path& path, const LoadImageOptions& options = {});

/// Encodes an RGB or RGBA (or grey) image as PNG ("png") or JPEG ("jpg"/"jpeg").
std::vector<std::uint8_t> encode_image(const Image& image, const std::string& extension,
                                       int jpeg_quality = 92);

/// Writes `image` atomically, in the format given by the extension of `path` (.png, .jpg).
/// Throws Error(output) when the file cannot be written, Error(usage) for another extension.
void save_image(const std::filesystem::path& path, const Image& image);

/// Applies EXIF orientation `orientation` (1..8) to `image` and returns the upright image.
Image apply_exif_orientation(const Image& image, int orientation);

}  // namespace facetween::io
