#pragma once
// Image decoding and encoding. Untrusted bytes are checked before anything is allocated:
// the format is sniffed from the content (not the file name), the dimensions are read from the
// header, and truncated files are refused rather than decoded into grey garbage.

#include <cstdint>
#include <filesystem>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "facetween/core/image.hpp"

namespace facetween::io {

/// Image container formats recognised from their first bytes.
enum class ImageFormat { unknown, jpeg, png, gif, bmp, tiff, webp };

/// Name of a format ("JPEG", "PNG", ...).
const char* format_name(ImageFormat format) noexcept;

/// What a photo's EXIF says about the lens that took it, read from the Exif sub-IFD (the one
/// IFD0's tag 0x8769 points to). Each field is set only when the file has it, well-formed
/// (one value of the tag's type, inside the EXIF block, a non-zero denominator), positive and
/// finite; a sub-IFD that is missing, out of range or IFD0 itself leaves every field unset.
struct LensInfo {
    std::optional<double> focal_length_mm;    ///< FocalLength (0x920A): the real focal length, mm
    std::optional<double> focal_length_35mm;  ///< FocalLengthIn35mmFilm (0xA405), mm
    /// FocalPlaneXResolution (0xA20E) in sensor pixels per mm, its unit FocalPlaneResolutionUnit
    /// (0xA210: 2 inch, the default, 3 cm, 4 mm, 5 um) applied; unset for any other unit.
    std::optional<double> focal_plane_x_resolution;
    std::optional<double> focal_plane_y_resolution;  ///< FocalPlaneYResolution (0xA20F), the same
    /// PixelXDimension / PixelYDimension (0xA002 / 0xA003): the size of the picture the camera
    /// wrote, as stored (before the orientation is applied), which the focal plane resolution
    /// refers to.
    std::optional<int> pixel_x_dimension, pixel_y_dimension;

    /// True when no field is set.
    bool empty() const noexcept;
};

/// The focal length in pixels of a photo of `width` x `height` pixels (as decoded, upright) taken
/// with `lens`: from focal_length_35mm when known, f_px = f35 * hypot(width, height) / 43.2666
/// (43.2666 mm is the diagonal of the 36 x 24 mm frame); else from focal_length_mm and the focal
/// plane resolution (x, else y), f_px = f_mm * resolution, scaled by the photo's long side over
/// the long side of pixel_x_dimension x pixel_y_dimension when both are known (the photo was
/// resized since; long sides, so that a rotation applied to the photo does not matter). Nullopt
/// when neither is known or `width` or `height` is not positive.
std::optional<double> focal_length_px(const LensInfo& lens, int width, int height);

/// What the header says, read without decoding the pixels.
struct ImageInfo {
    ImageFormat format = ImageFormat::unknown;
    int width = 0;  ///< as stored, before the EXIF orientation is applied
    int height = 0;
    int orientation = 1;  ///< EXIF orientation 1..8 (1 = upright), 1 when there is none
    /// The lens from the EXIF (JPEG APP1 "Exif", PNG eXIf, WebP EXIF, TIFF's own Exif sub-IFD);
    /// empty when there is none. The first Exif APP1 segment that has one wins in a JPEG, the last
    /// eXIf / EXIF chunk in a PNG / WebP.
    LensInfo lens = {};
};

struct LoadImageOptions {
    /// Images with more pixels than this (as declared by the header) are refused before
    /// decoding (Error(input) naming the file and the declared size).
    std::int64_t max_pixels = 100'000'000;
    /// load_image refuses files larger than this before reading them (Error(input)).
    std::uintmax_t max_file_bytes = std::uintmax_t(1) << 30;
    /// Rotate / flip into the upright frame given by the EXIF orientation tag.
    bool apply_orientation = true;
};

/// Reads the header of an encoded image, without decoding pixels, and checks the container:
/// the format is sniffed from the first bytes; JPEG must reach its end-of-image marker, PNG its
/// IEND chunk with every chunk CRC correct, GIF its trailer (every block is walked, none is
/// LZW-decoded), uncompressed BMP all its rows, WebP its RIFF size. `name` is used in error
/// messages only. Throws Error(input) naming `name` for an empty buffer, an unknown format, a
/// truncated file or a header that cannot be parsed.
ImageInfo read_image_info(std::span<const std::uint8_t> bytes, const std::string& name);

/// A decoded picture and the defects its decoder recovered from.
struct DecodedImage {
    Image image;  ///< 8-bit RGB, upright
    /// One line each, naming the file, in facetween's words (no "warning:" prefix): damaged data
    /// the decoder worked around, such as JPEG data that ends a few rows early. Empty for a
    /// clean file.
    std::vector<std::string> warnings;
    /// What the EXIF says about the lens (ImageInfo::lens); empty when the file has no EXIF, no
    /// lens tags, or a damaged EXIF block (which never makes the decode fail). Use with
    /// focal_length_px(lens, image.width, image.height).
    LensInfo lens = {};
};

/// Decodes JPEG (libjpeg), PNG (libpng), GIF (giflib; the first frame), WebP (libwebp), TIFF
/// (libtiff; the first directory) or BMP (OpenCV) into an 8-bit RGB image (3 channels)
/// [pipeline step 1, Load]: grey is expanded, alpha is composited over white, 16-bit samples
/// are scaled to 8 bits (v * 255 / 65535) inside the decoder, CMYK is converted to RGB, and the
/// EXIF orientation is applied (the result is the upright picture). Decoding goes row by row
/// where the format allows (JPEG, non-interlaced PNG, GIF, TIFF strips): beyond the result the
/// memory used is a few rows. No decoder library ever writes to stderr: their errors become the
/// Error, their warnings DecodedImage::warnings.
/// Throws Error(input) naming `name` when the data is empty, not an image, truncated, corrupt
/// (including a JPEG whose image data ends before nine tenths of the picture), an animated
/// WebP, or larger than options.max_pixels.
DecodedImage decode_image_with_warnings(std::span<const std::uint8_t> bytes,
                                        const std::string& name,
                                        const LoadImageOptions& options = {});

/// decode_image_with_warnings without the warnings, for images this program wrote itself or
/// callers that have nowhere to report them.
Image decode_image(std::span<const std::uint8_t> bytes, const std::string& name,
                   const LoadImageOptions& options = {});

/// Reads and decodes the file at `path` (see decode_image_with_warnings). A GIF is decoded
/// straight from the file, its first frame only (the rest is walked to the trailer, not
/// decoded or held in memory); other formats are read into memory first. A missing file, a
/// directory, a FIFO or device, a symlink loop, an unreadable file or one larger than
/// options.max_file_bytes is Error(input) naming it.
DecodedImage load_image_with_warnings(const std::filesystem::path& path,
                                      const LoadImageOptions& options = {});

/// load_image_with_warnings without the warnings (see decode_image).
Image load_image(const std::filesystem::path& path, const LoadImageOptions& options = {});

/// How encode_image compresses.
struct EncodeOptions {
    int jpeg_quality = 92;    ///< 1..100 (clamped)
    int png_compression = 3;  ///< deflate level 1..9 (clamped): 1 is fast, 9 small
};

/// Encodes an RGB, RGBA or grey image as PNG ("png") or JPEG ("jpg"/"jpeg"; RGB or grey only).
/// Throws Error(usage) for another extension, Error(internal) for an empty image or an
/// unsupported channel count.
std::vector<std::uint8_t> encode_image(const Image& image, const std::string& extension,
                                       const EncodeOptions& options = {});

/// Writes `image` atomically, in the format given by the extension of `path` (.png, .jpg).
/// Throws Error(output) when the file cannot be written, Error(usage) for another extension.
void save_image(const std::filesystem::path& path, const Image& image);

/// Applies EXIF orientation `orientation` (1..8, as stored in tag 0x0112) to the stored
/// `image` and returns the upright image (width and height swap for 5..8). Values outside 2..8
/// return the image unchanged.
Image apply_exif_orientation(const Image& image, int orientation);

}  // namespace facetween::io
