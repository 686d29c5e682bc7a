#include "facetween/io/image_io.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <climits>
#include <cmath>
#include <cstring>
#include <mutex>
#include <optional>

#include <opencv2/core/utils/logger.hpp>
#include <opencv2/imgproc.hpp>

#include "facetween/core/camera.hpp"
#include "facetween/core/error.hpp"
#include "facetween/io/cv_image.hpp"
#include "facetween/io/files.hpp"
#include "image_decoders.hpp"
#include "jpeg_encoder.hpp"
#include "png_encoder.hpp"

namespace facetween::io {
namespace {

using detail::Bytes;
using detail::corrupt;
using detail::truncated;

bool starts_with(Bytes bytes, std::size_t offset, const char* magic) {
    const std::size_t n = std::strlen(magic);
    return bytes.size() >= offset && bytes.size() - offset >= n &&
           std::memcmp(bytes.data() + offset, magic, n) == 0;
}
using detail::be16;
using detail::be32;
using detail::le16;
using detail::le24;
using detail::le32;

/// CRC-32 as PNG uses it (ISO 3309, polynomial 0xEDB88320, reflected), continued from `crc`
/// (start with 0).
std::uint32_t crc32(std::uint32_t crc, Bytes bytes) {
    static constexpr std::array<std::uint32_t, 256> table = [] {
        std::array<std::uint32_t, 256> t{};
        for (std::uint32_t n = 0; n < 256; ++n) {
            std::uint32_t c = n;
            for (int k = 0; k < 8; ++k)
                c = (c & 1) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
            t[n] = c;
        }
        return t;
    }();
    std::uint32_t c = crc ^ 0xFFFFFFFFu;
    for (const std::uint8_t byte : bytes)
        c = table[(c ^ byte) & 0xFF] ^ (c >> 8);
    return c ^ 0xFFFFFFFFu;
}

ImageFormat sniff(Bytes bytes) {
    if (starts_with(bytes, 0, "\xFF\xD8\xFF"))
        return ImageFormat::jpeg;
    if (starts_with(bytes, 0, "\x89PNG\r\n\x1A\n"))
        return ImageFormat::png;
    if (starts_with(bytes, 0, "GIF87a") || starts_with(bytes, 0, "GIF89a"))
        return ImageFormat::gif;
    if (starts_with(bytes, 0, "BM"))
        return ImageFormat::bmp;
    if (bytes.size() >= 4 &&
        ((bytes[0] == 'I' && bytes[1] == 'I' && bytes[2] == 42 && bytes[3] == 0) ||
         (bytes[0] == 'M' && bytes[1] == 'M' && bytes[2] == 0 && bytes[3] == 42)))
        return ImageFormat::tiff;
    if (starts_with(bytes, 0, "RIFF") && starts_with(bytes, 8, "WEBP"))
        return ImageFormat::webp;
    return ImageFormat::unknown;
}

/// One 12-byte entry of a TIFF directory: tag, field type, value count, and where the entry
/// starts in the block (its value field is 8 bytes further).
struct TiffEntry {
    std::uint32_t tag = 0, type = 0, count = 0;
    std::size_t at = 0;
};

/// A TIFF-structured block (TIFF files, EXIF payloads), read in place: nothing is allocated,
/// every read is checked against the block's size, and no offset is followed unless the caller
/// asks, so a hostile block can neither crash the reader nor make it loop.
class TiffBlock {
public:
    explicit TiffBlock(Bytes tiff) : tiff_(tiff) {
        if (tiff.size() < 8)
            return;
        little_ = tiff[0] == 'I' && tiff[1] == 'I';
        valid_ = (little_ || (tiff[0] == 'M' && tiff[1] == 'M')) && u16(2) == 42;
    }

    /// Whether the block starts with a TIFF header ("II" or "MM", then 42).
    bool valid() const noexcept { return valid_; }
    /// The offset of IFD0 (valid blocks only).
    std::size_t first_ifd() const { return u32(4); }

    /// Calls visit(entry) for every entry of the directory at `offset`. Returns false, having
    /// visited nothing, when the directory does not fit in the block.
    template <typename Visit>
    bool for_each_entry(std::size_t offset, Visit&& visit) const {
        if (offset > tiff_.size() || tiff_.size() - offset < 2)
            return false;
        const std::size_t count = u16(offset);
        if ((tiff_.size() - offset - 2) / 12 < count)
            return false;
        for (std::size_t k = 0; k < count; ++k) {
            const std::size_t at = offset + 2 + k * 12;
            visit(TiffEntry{u16(at), u16(at + 2), u32(at + 4), at});
        }
        return true;
    }

    /// The value of a single SHORT (3) or LONG (4) entry; nullopt for any other entry.
    std::optional<std::uint32_t> integer(const TiffEntry& entry) const {
        if (entry.count != 1)
            return std::nullopt;
        if (entry.type == 3)
            return u16(entry.at + 8);
        if (entry.type == 4)
            return u32(entry.at + 8);
        return std::nullopt;
    }

    /// The value of a single RATIONAL (5: numerator and denominator LONGs at the offset in the
    /// value field) when it lies inside the block and is positive; nullopt otherwise (a zero
    /// denominator included).
    std::optional<double> positive_rational(const TiffEntry& entry) const {
        if (entry.type != 5 || entry.count != 1)
            return std::nullopt;
        const std::size_t offset = u32(entry.at + 8);
        if (offset > tiff_.size() || tiff_.size() - offset < 8)
            return std::nullopt;
        const std::uint32_t numerator = u32(offset), denominator = u32(offset + 4);
        if (numerator == 0 || denominator == 0)
            return std::nullopt;
        return double(numerator) / double(denominator);
    }

private:
    std::uint32_t u16(std::size_t i) const { return little_ ? le16(tiff_, i) : be16(tiff_, i); }
    std::uint32_t u32(std::size_t i) const { return little_ ? le32(tiff_, i) : be32(tiff_, i); }

    Bytes tiff_;
    bool little_ = false, valid_ = false;
};

/// Reads a TIFF-structured block (TIFF files, EXIF payloads): calls `visit(tag, value)` for the
/// single-valued SHORT / LONG entries of IFD0. Returns false when the structure is malformed.
template <typename Visit>
bool read_tiff_ifd0(Bytes tiff, Visit&& visit) {
    const TiffBlock block(tiff);
    if (!block.valid())
        return false;
    return block.for_each_entry(block.first_ifd(), [&](const TiffEntry& entry) {
        if (const std::optional<std::uint32_t> value = block.integer(entry))
            visit(entry.tag, *value);
    });
}

/// Sensor pixels per mm for a focal plane resolution of 1 in FocalPlaneResolutionUnit `unit`;
/// 0 for a unit that is not a length.
double pixels_per_mm_per_unit(std::uint32_t unit) {
    switch (unit) {
        case 2:  // inch
            return 1.0 / 25.4;
        case 3:  // cm
            return 0.1;
        case 4:  // mm
            return 1.0;
        case 5:  // um
            return 1000.0;
        default:
            return 0.0;
    }
}

/// The lens tags of the Exif sub-IFD at `offset` of `block`; empty when the directory does not
/// fit in the block (none of its entries is visited then).
LensInfo lens_from_exif_ifd(const TiffBlock& block, std::size_t offset) {
    LensInfo lens;
    std::optional<double> x_resolution, y_resolution;
    std::uint32_t unit = 2;  // the tag's default
    const auto positive_int = [](std::optional<std::uint32_t> value) -> std::optional<int> {
        if (!value || *value == 0 || *value > std::uint32_t(INT_MAX))
            return std::nullopt;
        return static_cast<int>(*value);
    };
    block.for_each_entry(offset, [&](const TiffEntry& entry) {
        switch (entry.tag) {
            case 0x920A:
                lens.focal_length_mm = block.positive_rational(entry);
                break;
            case 0xA405:
                lens.focal_length_35mm = positive_int(block.integer(entry));
                break;
            case 0xA20E:
                x_resolution = block.positive_rational(entry);
                break;
            case 0xA20F:
                y_resolution = block.positive_rational(entry);
                break;
            case 0xA210:
                unit = block.integer(entry).value_or(0);
                break;
            case 0xA002:
                lens.pixel_x_dimension = positive_int(block.integer(entry));
                break;
            case 0xA003:
                lens.pixel_y_dimension = positive_int(block.integer(entry));
                break;
            default:
                break;
        }
    });
    if (const double scale = pixels_per_mm_per_unit(unit); scale > 0) {
        if (x_resolution)
            lens.focal_plane_x_resolution = *x_resolution * scale;
        if (y_resolution)
            lens.focal_plane_y_resolution = *y_resolution * scale;
    }
    return lens;
}

/// What an EXIF block says: the orientation (IFD0's tag 0x0112) and the lens (the Exif sub-IFD's
/// tags).
struct Exif {
    int orientation = 1;  ///< 1 when there is none
    LensInfo lens;        ///< empty when there is none
};

/// Reads the EXIF (TIFF-structured) block `tiff`. Only IFD0 and the Exif sub-IFD it points to
/// (tag 0x8769, one LONG) are read, no other offset is followed, so a hostile block cannot make
/// it loop; a sub-IFD pointer to IFD0 itself is ignored. Never throws: what is malformed is
/// left at its default.
Exif read_exif(Bytes tiff) {
    Exif exif;
    const TiffBlock block(tiff);
    if (!block.valid())
        return exif;
    std::optional<std::uint32_t> exif_ifd;
    block.for_each_entry(block.first_ifd(), [&](const TiffEntry& entry) {
        const std::optional<std::uint32_t> value = block.integer(entry);
        if (entry.tag == 274 && value && *value >= 1 && *value <= 8)
            exif.orientation = static_cast<int>(*value);
        if (entry.tag == 0x8769 && entry.type == 4 && value)
            exif_ifd = value;
    });
    if (exif_ifd && *exif_ifd != block.first_ifd())
        exif.lens = lens_from_exif_ifd(block, *exif_ifd);
    return exif;
}

Bytes strip_exif_prefix(Bytes payload) {
    if (payload.size() >= 6 && std::memcmp(payload.data(), "Exif\0\0", 6) == 0)
        return payload.subspan(6);
    return payload;
}

ImageInfo jpeg_info(Bytes b, const std::string& name) {
    ImageInfo info{ImageFormat::jpeg};
    std::size_t i = 2;
    bool have_size = false, have_scan = false;
    while (b.size() - i >= 4) {
        if (b[i] != 0xFF)
            corrupt(name, info.format, "no marker at byte {}", i);
        const std::uint8_t marker = b[i + 1];
        if (marker == 0xFF) {  // fill byte
            ++i;
            continue;
        }
        if (marker == 0xD8 || (marker >= 0xD0 && marker <= 0xD7) || marker == 0x01) {
            i += 2;
            continue;
        }
        if (marker == 0xD9)
            corrupt(name, info.format, "end of image before any image data");
        const std::size_t length = be16(b, i + 2);
        if (length < 2)
            corrupt(name, info.format, "segment length {} at byte {}", length, i);
        if (b.size() - i - 2 < length)
            break;
        const Bytes segment = b.subspan(i + 4, length - 2);
        if (marker >= 0xC0 && marker <= 0xCF && marker != 0xC4 && marker != 0xC8 &&
            marker != 0xCC) {
            if (segment.size() < 6)
                corrupt(name, info.format, "short frame header");
            if (have_size)
                corrupt(name, info.format, "two frame headers");
            info.height = static_cast<int>(be16(segment, 1));
            info.width = static_cast<int>(be16(segment, 3));
            if (info.width == 0 || info.height == 0)
                corrupt(name, info.format, "frame header declares {} x {} pixels", info.width,
                        info.height);
            have_size = true;
        } else if (marker == 0xE1 && (info.orientation == 1 || info.lens.empty()) &&
                   segment.size() > 6 && std::memcmp(segment.data(), "Exif\0\0", 6) == 0) {
            // The first segment with an orientation sets it, the first with a lens the lens.
            const Exif exif = read_exif(segment.subspan(6));
            if (info.orientation == 1)
                info.orientation = exif.orientation;
            if (info.lens.empty())
                info.lens = exif.lens;
        } else if (marker == 0xDA) {
            have_scan = true;
            i += 2 + length;
            break;
        }
        i += 2 + length;
    }
    if (!have_size)
        truncated(name, info.format, b.size(), "no frame header");
    if (!have_scan)
        truncated(name, info.format, b.size(), "no image data");
    // Entropy-coded data never contains FF D9 (a data FF is followed by 00), so an end-of-image
    // marker after the first scan proves the file was not cut short.
    bool have_end = false;
    for (std::size_t k = b.size() - 1; k > i; --k) {
        if (b[k] == 0xD9 && b[k - 1] == 0xFF) {
            have_end = true;
            break;
        }
    }
    if (!have_end)
        truncated(name, info.format, b.size(), "no end-of-image marker");
    return info;
}

/// The PNG header check, reading `source` from its start to the end of IEND (streamed: a file
/// of any size costs a 64 KiB buffer).
ImageInfo png_info(detail::ByteSource& source, const std::string& name) {
    ImageInfo info{ImageFormat::png};
    std::array<std::uint8_t, 33> head{};
    if (source.read(head.data(), head.size()) != head.size())
        truncated(name, info.format, source.offset(), "no complete IHDR header");
    if (be32(head, 8) != 13 || !starts_with(head, 12, "IHDR"))
        corrupt(name, info.format, "the first chunk is not a 13-byte IHDR");
    const std::uint32_t w = be32(head, 16), h = be32(head, 20);
    if (w == 0 || h == 0 || w > INT32_MAX || h > INT32_MAX)
        corrupt(name, info.format, "IHDR declares {} x {} pixels", w, h);
    info.width = static_cast<int>(w);
    info.height = static_cast<int>(h);
    if (crc32(0, Bytes(head).subspan(12, 17)) != be32(head, 29))
        corrupt(name, info.format, "chunk IHDR at byte 8 has a bad CRC");
    // Walk every chunk up to IEND: the CRCs must match (the decoder only checks some of them),
    // eXIf gives the orientation, and a missing IEND means the file was cut short.
    std::vector<std::uint8_t> data(std::size_t(1) << 16), exif;
    for (;;) {
        const std::uint64_t at = source.offset();
        std::array<std::uint8_t, 8> chunk{};
        if (source.read(chunk.data(), 8) != 8)
            truncated(name, info.format, source.offset(), "no IEND chunk");
        const std::uint32_t length = be32(chunk, 0);
        if (length > INT32_MAX)
            corrupt(name, info.format, "chunk length {} at byte {}", length, at);
        for (std::size_t k = 4; k < 8; ++k) {
            const std::uint8_t c = chunk[k];
            if (!((c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z')))
                corrupt(name, info.format, "bad chunk type at byte {}", at + 4);
        }
        const std::string type_name(chunk.begin() + 4, chunk.end());
        const bool keep = type_name == "eXIf" && length <= (1u << 20);
        std::uint32_t crc = crc32(0, Bytes(chunk).subspan(4, 4));
        exif.clear();
        for (std::uint32_t left = length; left > 0;) {
            const std::size_t n = std::min<std::size_t>(left, data.size());
            if (source.read(data.data(), n) != n)
                truncated(name, info.format, source.offset(), "no IEND chunk");
            crc = crc32(crc, Bytes(data).first(n));
            if (keep)
                exif.insert(exif.end(), data.begin(), data.begin() + long(n));
            left -= static_cast<std::uint32_t>(n);
        }
        std::array<std::uint8_t, 4> stored{};
        if (source.read(stored.data(), 4) != 4)
            truncated(name, info.format, source.offset(), "no IEND chunk");
        if (crc != be32(stored, 0))
            corrupt(name, info.format, "chunk {} at byte {} has a bad CRC", type_name, at);
        if (keep) {
            const Exif read = read_exif(exif);
            info.orientation = read.orientation;
            info.lens = read.lens;
        }
        if (type_name == "IEND")
            break;
    }
    if (!source.error().empty())
        fail(ErrorKind::input, "cannot read {}: {}", name, source.error());
    return info;
}

ImageInfo tiff_info(Bytes b, const std::string& name) {
    ImageInfo info{ImageFormat::tiff};
    std::uint32_t w = 0, h = 0;
    const bool ok = read_tiff_ifd0(b, [&](std::uint32_t tag, std::uint32_t value) {
        if (tag == 256)
            w = value;
        if (tag == 257)
            h = value;
        if (tag == 274 && value >= 1 && value <= 8)
            info.orientation = static_cast<int>(value);
    });
    if (!ok)
        truncated(name, info.format, b.size(), "no complete first directory");
    info.lens = read_exif(b).lens;
    if (w == 0 || h == 0 || w > INT32_MAX || h > INT32_MAX)
        corrupt(name, info.format, "header declares {} x {} pixels", w, h);
    info.width = static_cast<int>(w);
    info.height = static_cast<int>(h);
    return info;
}

ImageInfo webp_info(Bytes b, const std::string& name) {
    ImageInfo info{ImageFormat::webp};
    if (b.size() < 30)
        truncated(name, info.format, b.size(), "no complete header");
    const std::uint64_t riff_size = le32(b, 4);
    if (riff_size + 8 > b.size())
        truncated(name, info.format, b.size(), "RIFF size not reached");
    if (starts_with(b, 12, "VP8 ")) {
        info.width = static_cast<int>(le16(b, 26) & 0x3fff);
        info.height = static_cast<int>(le16(b, 28) & 0x3fff);
    } else if (starts_with(b, 12, "VP8L")) {
        const std::uint32_t bits = le32(b, 21);
        info.width = static_cast<int>((bits & 0x3fff) + 1);
        info.height = static_cast<int>(((bits >> 14) & 0x3fff) + 1);
    } else if (starts_with(b, 12, "VP8X")) {
        info.width = static_cast<int>(le24(b, 24) + 1);
        info.height = static_cast<int>(le24(b, 27) + 1);
        std::size_t i = 12;
        while (b.size() - i >= 8) {
            const std::uint32_t length = le32(b, i + 4);
            if (length > b.size() - i - 8)
                break;
            if (starts_with(b, i, "EXIF")) {
                const Exif exif = read_exif(strip_exif_prefix(b.subspan(i + 8, length)));
                info.orientation = exif.orientation;
                info.lens = exif.lens;
            }
            i += 8 + std::size_t(length) + (length & 1);
            if (i > b.size())
                break;
        }
    } else {
        corrupt(name, info.format, "unknown chunk layout");
    }
    if (info.width <= 0 || info.height <= 0)
        corrupt(name, info.format, "header declares {} x {} pixels", info.width, info.height);
    return info;
}

void quiet_opencv() {
    static std::once_flag once;
    std::call_once(once,
                   [] { cv::utils::logging::setLogLevel(cv::utils::logging::LOG_LEVEL_SILENT); });
}

/// The pixels of `bytes`, whose header check gave `info`, with the decoder's warnings.
DecodedImage decode_pixels(Bytes bytes, const std::string& name, const ImageInfo& info,
                           const LoadImageOptions& options) {
    switch (info.format) {
        case ImageFormat::jpeg:
            return detail::decode_jpeg(bytes, name);
        case ImageFormat::png: {
            detail::ByteSource source(bytes);
            return detail::decode_png(source, name);
        }
        case ImageFormat::gif: {
            detail::ByteSource source(bytes);
            return detail::decode_gif(source, name, options.max_pixels);
        }
        case ImageFormat::webp:
            return detail::decode_webp(bytes, name);
        case ImageFormat::tiff:
            return detail::decode_tiff(bytes, name, options.max_pixels);
        case ImageFormat::bmp:
            return detail::decode_bmp(bytes, name);
        case ImageFormat::unknown:
            break;
    }
    fail(ErrorKind::internal, "{}: no decoder for {}", name, format_name(info.format));
}

void check_size(const ImageInfo& info, const std::string& name, const LoadImageOptions& options) {
    const std::int64_t pixels = std::int64_t(info.width) * info.height;
    if (pixels > options.max_pixels) {
        fail(ErrorKind::input,
             "{} declares {} x {} pixels ({:.1f} megapixels), more than the limit of {:.1f} "
             "megapixels",
             name, info.width, info.height, double(pixels) / 1e6, double(options.max_pixels) / 1e6);
    }
}

/// The decoded picture checked against its header and turned upright.
DecodedImage finish(DecodedImage decoded, const ImageInfo& info, const std::string& name,
                    const LoadImageOptions& options) {
    const Image& image = decoded.image;
    if (image.width != info.width || image.height != info.height || image.channels != 3 ||
        image.pixels.size() != image.row_stride() * std::size_t(image.height)) {
        corrupt(name, info.format, "decoded {} x {} pixels but the header declares {} x {}",
                image.width, image.height, info.width, info.height);
    }
    if (options.apply_orientation && info.orientation != 1)
        decoded.image = apply_exif_orientation(decoded.image, info.orientation);
    decoded.lens = info.lens;
    return decoded;
}

/// A file descriptor closed on scope exit.
struct OpenFile {
    int fd = -1;
    ~OpenFile() {
        if (fd >= 0)
            ::close(fd);
    }
};

}  // namespace

const char* format_name(ImageFormat format) noexcept {
    switch (format) {
        case ImageFormat::jpeg:
            return "JPEG";
        case ImageFormat::png:
            return "PNG";
        case ImageFormat::gif:
            return "GIF";
        case ImageFormat::bmp:
            return "BMP";
        case ImageFormat::tiff:
            return "TIFF";
        case ImageFormat::webp:
            return "WebP";
        case ImageFormat::unknown:
            break;
    }
    return "unknown";
}

ImageInfo read_image_info(Bytes bytes, const std::string& name) {
    if (bytes.empty())
        fail(ErrorKind::input, "{} is empty (0 bytes)", name);
    switch (sniff(bytes)) {
        case ImageFormat::jpeg:
            return jpeg_info(bytes, name);
        case ImageFormat::png: {
            detail::ByteSource source(bytes);
            return png_info(source, name);
        }
        case ImageFormat::gif: {
            detail::ByteSource source(bytes);
            return detail::gif_info(source, name);
        }
        case ImageFormat::bmp:
            return detail::bmp_info(bytes, name);
        case ImageFormat::tiff:
            return tiff_info(bytes, name);
        case ImageFormat::webp:
            return webp_info(bytes, name);
        case ImageFormat::unknown:
            break;
    }
    fail(ErrorKind::input, "{} is not an image (expected JPEG, PNG, GIF, BMP, TIFF or WebP data)",
         name);
}

bool LensInfo::empty() const noexcept {
    return !focal_length_mm && !focal_length_35mm && !focal_plane_x_resolution &&
           !focal_plane_y_resolution && !pixel_x_dimension && !pixel_y_dimension;
}

std::optional<double> focal_length_px(const LensInfo& lens, int width, int height) {
    if (width <= 0 || height <= 0)
        return std::nullopt;
    if (lens.focal_length_35mm)
        return focal_px_from_35mm(*lens.focal_length_35mm, width, height);
    const std::optional<double> resolution = lens.focal_plane_x_resolution
                                                 ? lens.focal_plane_x_resolution
                                                 : lens.focal_plane_y_resolution;
    if (!lens.focal_length_mm || !resolution)
        return std::nullopt;
    double f = *lens.focal_length_mm * *resolution;
    if (lens.pixel_x_dimension && lens.pixel_y_dimension)
        f *= double(std::max(width, height)) /
             double(std::max(*lens.pixel_x_dimension, *lens.pixel_y_dimension));
    return f;
}

Image apply_exif_orientation(const Image& image, int orientation) {
    if (orientation <= 1 || orientation > 8 || image.empty())
        return image;
    const cv::Mat src = mat_view(image);
    cv::Mat out;
    switch (orientation) {
        case 2:  // mirrored left-right
            cv::flip(src, out, 1);
            break;
        case 3:  // rotated 180
            cv::flip(src, out, -1);
            break;
        case 4:  // mirrored top-bottom
            cv::flip(src, out, 0);
            break;
        case 5:  // mirrored along the main diagonal
            cv::transpose(src, out);
            break;
        case 6:  // stored rotated 90 counter-clockwise: rotate 90 clockwise
            cv::transpose(src, out);
            cv::flip(out, out, 1);
            break;
        case 7:  // mirrored along the anti-diagonal
            cv::transpose(src, out);
            cv::flip(out, out, -1);
            break;
        default:  // 8: stored rotated 90 clockwise: rotate 90 counter-clockwise
            cv::transpose(src, out);
            cv::flip(out, out, 0);
            break;
    }
    return image_from_mat(out);
}

DecodedImage decode_image_with_warnings(Bytes bytes, const std::string& name,
                                        const LoadImageOptions& options) {
    quiet_opencv();
    const ImageInfo info = read_image_info(bytes, name);
    check_size(info, name, options);
    return finish(decode_pixels(bytes, name, info, options), info, name, options);
}

Image decode_image(Bytes bytes, const std::string& name, const LoadImageOptions& options) {
    return decode_image_with_warnings(bytes, name, options).image;
}

DecodedImage load_image_with_warnings(const std::filesystem::path& path,
                                      const LoadImageOptions& options) {
    const std::string name = path.string();
    // GIF and PNG are decoded straight from the file: an animation can be far larger than its
    // first frame, the only one used (the rest is walked to the trailer, never decoded or held
    // in memory), and a large PNG need not be in memory beside its pixels. Anything unusual
    // about the file (missing, not regular, too large, unreadable) is left to read_file below,
    // which reports it.
    {
        OpenFile file{::open(path.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC)};
        struct stat st {};
        std::uint8_t magic[8] = {};
        if (file.fd >= 0 && ::fstat(file.fd, &st) == 0 && S_ISREG(st.st_mode) &&
            std::uintmax_t(st.st_size) <= options.max_file_bytes &&
            ::read(file.fd, magic, 8) == 8 && ::lseek(file.fd, 0, SEEK_SET) == 0) {
            const ImageFormat format = sniff(Bytes(magic, 8));
            if (format == ImageFormat::gif) {
                detail::ByteSource source(file.fd);
                DecodedImage decoded = detail::decode_gif(source, name, options.max_pixels);
                const ImageInfo info{format, decoded.image.width, decoded.image.height};
                return finish(std::move(decoded), info, name, options);
            }
            if (format == ImageFormat::png) {
                detail::ByteSource header(file.fd);
                const ImageInfo info = png_info(header, name);
                check_size(info, name, options);
                if (::lseek(file.fd, 0, SEEK_SET) != 0)
                    fail(ErrorKind::input, "cannot read {}: {}", name, std::strerror(errno));
                detail::ByteSource source(file.fd);
                return finish(detail::decode_png(source, name), info, name, options);
            }
        }
    }
    const std::vector<std::uint8_t> bytes = read_file(path, options.max_file_bytes);
    return decode_image_with_warnings(bytes, name, options);
}

Image load_image(const std::filesystem::path& path, const LoadImageOptions& options) {
    return load_image_with_warnings(path, options).image;
}

std::vector<std::uint8_t> encode_image(const Image& image, const std::string& extension,
                                       const EncodeOptions& options) {
    quiet_opencv();
    std::string ext = extension;
    std::transform(ext.begin(), ext.end(), ext.begin(),
                   [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
    if (!ext.empty() && ext[0] == '.')
        ext.erase(0, 1);
    if (ext == "jpg" || ext == "jpeg")
        return detail::encode_jpeg(image, options.jpeg_quality);
    if (ext == "png")
        return detail::encode_png(image, std::clamp(options.png_compression, 1, 9));
    fail(ErrorKind::usage, "cannot write images as .{}: use .png or .jpg", ext);
}

void save_image(const std::filesystem::path& path, const Image& image) {
    const auto bytes = encode_image(image, path.extension().string());
    write_file_atomic(path, bytes);
}

}  // namespace facetween::io
