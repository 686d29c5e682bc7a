#pragma once
// The pixel decoders behind decode_image / load_image, one per format, each over the format's own
// library (libjpeg, libpng, giflib, libwebp, libtiff) with that library's error and warning
// callbacks: no library ever writes to stderr. A defect the library recovers from becomes a
// warning in DecodedImage::warnings; anything else is Error(input) naming the file.

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "facetween/core/error.hpp"
#include "facetween/io/image_io.hpp"

namespace facetween::io::detail {

using Bytes = std::span<const std::uint8_t>;

// Readers of fixed-size integers at byte i, big- and little-endian. Every caller checks that
// the bytes are there first.
inline std::uint32_t be16(Bytes b, std::size_t i) {
    return (std::uint32_t(b[i]) << 8) | b[i + 1];
}
inline std::uint32_t be32(Bytes b, std::size_t i) {
    return (std::uint32_t(b[i]) << 24) | (std::uint32_t(b[i + 1]) << 16) |
           (std::uint32_t(b[i + 2]) << 8) | b[i + 3];
}
inline std::uint32_t le16(Bytes b, std::size_t i) {
    return b[i] | (std::uint32_t(b[i + 1]) << 8);
}
inline std::uint32_t le24(Bytes b, std::size_t i) {
    return b[i] | (std::uint32_t(b[i + 1]) << 8) | (std::uint32_t(b[i + 2]) << 16);
}
inline std::uint32_t le32(Bytes b, std::size_t i) {
    return b[i] | (std::uint32_t(b[i + 1]) << 8) | (std::uint32_t(b[i + 2]) << 16) |
           (std::uint32_t(b[i + 3]) << 24);
}

/// Throws Error(input): `name` is not a valid image of `format`, because of `what`.
template <typename... Args>
[[noreturn]] void corrupt(const std::string& name, ImageFormat format,
                          fmt::format_string<Args...> what, Args&&... args) {
    fail(ErrorKind::input, "{} is not a valid {} image: {}", name, format_name(format),
         fmt::format(what, std::forward<Args>(args)...));
}

/// Throws Error(input): `name` (`size` bytes) was cut short; `what` says what is missing.
[[noreturn]] void truncated(const std::string& name, ImageFormat format, std::uint64_t size,
                            const char* what);

/// One 8-bit sample `value` with (straight, not premultiplied) alpha `alpha` composited over
/// white, rounded.
inline std::uint8_t over_white(int value, int alpha) {
    return static_cast<std::uint8_t>((value * alpha + 255 * (255 - alpha) + 127) / 255);
}

/// Encoded bytes read forward, from a buffer in memory or from an open file descriptor (through
/// a 64 KiB buffer, so that a file of any size costs only that much memory). Never throws: a
/// read error ends the data and is kept in error().
class ByteSource {
public:
    /// Reads from `bytes`, which must outlive the source.
    explicit ByteSource(Bytes bytes) : memory_(bytes) {}
    /// Reads from the open descriptor `fd` (not closed here) from its current offset on.
    explicit ByteSource(int fd) : fd_(fd), buffer_(std::size_t(1) << 16) {}

    /// Copies up to `size` bytes to `out` (nullptr: skips them); returns how many there were.
    std::size_t read(std::uint8_t* out, std::size_t size);
    /// The next byte, or -1 at the end of the data.
    int get();
    /// Bytes consumed so far.
    std::uint64_t offset() const noexcept { return offset_; }
    /// Why the data ended early (a failed read), or empty.
    const std::string& error() const noexcept { return error_; }

private:
    bool refill();

    Bytes memory_;
    int fd_ = -1;
    std::vector<std::uint8_t> buffer_;
    std::size_t begin_ = 0, end_ = 0;  ///< unread part of buffer_
    std::uint64_t offset_ = 0;
    std::string error_;
};

/// The header check of a GIF (logical screen size, then every block up to the trailer, without
/// decoding any image data) from the start of `source`. Throws Error(input) for a truncated or
/// malformed container.
ImageInfo gif_info(ByteSource& source, const std::string& name);

/// The first frame of the GIF at the start of `source` over its logical screen, over white
/// where it is transparent or does not reach; the blocks after the frame are only walked up to
/// the trailer (their image data is not decoded). Refuses screens over `max_pixels`.
DecodedImage decode_gif(ByteSource& source, const std::string& name, std::int64_t max_pixels);

/// BMP (bmp_decoder.cpp): the core and info headers up to V5; 1, 4 and 8 bits through a palette,
/// uncompressed or run-length coded; 16, 24 and 32 bits with bit-field masks; alpha, where the
/// masks have it, composited over white.
DecodedImage decode_bmp(Bytes bytes, const std::string& name);
/// The same file's size from its headers, which it checks as decode_bmp does (so that a file
/// refused there is refused before any pixel is decoded).
ImageInfo bmp_info(Bytes bytes, const std::string& name);

/// Baseline / progressive JPEG (grey, YCbCr, RGB, CMYK / YCCK in the Adobe convention) to RGB,
/// row by row. Image data that ends early is Error(input) when more than a tenth of the picture
/// is missing, a warning otherwise; other recovered defects are warnings.
DecodedImage decode_jpeg(Bytes bytes, const std::string& name);

/// PNG of any colour type and depth to 8-bit RGB, row by row (16-bit samples scaled in the
/// decoder, alpha composited over white per row) from the start of `source`; ancillary chunks
/// are skipped unparsed.
DecodedImage decode_png(ByteSource& source, const std::string& name);

/// Still WebP (lossy or lossless, with or without alpha) to RGB.
DecodedImage decode_webp(Bytes bytes, const std::string& name);

/// The first directory of a TIFF through libtiff's RGBA interface (any photometric libtiff
/// converts, 1..16-bit samples), in bands of strips or tiles, as stored (no orientation applied).
/// Error(input) when the image libtiff decodes has more than `max_pixels` pixels.
DecodedImage decode_tiff(Bytes bytes, const std::string& name, std::int64_t max_pixels);

}  // namespace facetween::io::detail
