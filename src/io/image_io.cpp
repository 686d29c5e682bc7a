#include "facetween/io/image_io.hpp"

#include <algorithm>
#include <cstring>
#include <mutex>
#include <optional>

#include <stb_image.h>
#include <opencv2/core/utils/logger.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "facetween/core/error.hpp"
#include "facetween/io/cv_image.hpp"
#include "facetween/io/files.hpp"

namespace facetween::io {
namespace {

using Bytes = std::span<const std::uint8_t>;

bool starts_with(Bytes bytes, std::size_t offset, const char* magic) {
    const std::size_t n = std::strlen(magic);
    return bytes.size() >= offset + n && std::memcmp(bytes.data() + offset, magic, n) == 0;
}

std::uint32_t be16(Bytes b, std::size_t i) { return (b[i] << 8) | b[i + 1]; }
std::uint32_t be32(Bytes b, std::size_t i) {
    return (std::uint32_t(b[i]) << 24) | (b[i + 1] << 16) | (b[i + 2] << 8) | b[i + 3];
}
std::uint32_t le16(Bytes b, std::size_t i) { return b[i] | (b[i + 1] << 8); }
std::uint32_t le24(Bytes b, std::size_t i) { return b[i] | (b[i + 1] << 8) | (b[i + 2] << 16); }
std::uint32_t le32(Bytes b, std::size_t i) {
    return b[i] | (b[i + 1] << 8) | (b[i + 2] << 16) | (std::uint32_t(b[i + 3]) << 24);
}

ImageFormat sniff(Bytes bytes) {
    if (starts_with(bytes, 0, "\xFF\xD8\xFF")) return ImageFormat::jpeg;
    if (starts_with(bytes, 0, "\x89PNG\r\n\x1A\n")) return ImageFormat::png;
    if (starts_with(bytes, 0, "GIF87a") || starts_with(bytes, 0, "GIF89a")) return ImageFormat::gif;
    if (starts_with(bytes, 0, "BM")) return ImageFormat::bmp;
    if (starts_with(bytes, 0, "II*") || starts_with(bytes, 0, "MM")) {
        if (bytes.size() >= 4 && ((bytes[0] == 'I' && bytes[3] == 0) || (bytes[0] == 'M' && bytes[2] == 0 && bytes[3] == 42)))
            return ImageFormat::tiff;
    }
    if (starts_with(bytes, 0, "RIFF") && starts_with(bytes, 8, "WEBP")) return ImageFormat::webp;
    return ImageFormat::unknown;
}

[[noreturn]] void corrupt(const std::string& name, ImageFormat format, const char* what) {
    fail(ErrorKind::input, "{} is not a valid {} image: {}", name, format_name(format), what);
}

/// Reads a TIFF-structured block (TIFF files, EXIF payloads): calls `visit(tag, value)` for the
/// SHORT / LONG entries of IFD0. Returns false when the structure is malformed.
template <typename Visit>
bool read_tiff_ifd0(Bytes tiff, Visit&& visit) {
    if (tiff.size() < 8) return false;
    const bool little = tiff[0] == 'I' && tiff[1] == 'I';
    if (!little && !(tiff[0] == 'M' && tiff[1] == 'M')) return false;
    auto u16 = [&](std::size_t i) { return little ? le16(tiff, i) : be16(tiff, i); };
    auto u32 = [&](std::size_t i) { return little ? le32(tiff, i) : be32(tiff, i); };
    if (u16(2) != 42) return false;
    const std::size_t ifd = u32(4);
    if (ifd + 2 > tiff.size()) return false;
    const std::size_t count = u16(ifd);
    if (ifd + 2 + count * 12 > tiff.size()) return false;
    for (std::size_t k = 0; k < count; ++k) {
        const std::size_t entry = ifd + 2 + k * 12;
        const std::uint32_t tag = u16(entry), type = u16(entry + 2);
        if (type == 3) visit(tag, u16(entry + 8));       // SHORT
        else if (type == 4) visit(tag, u32(entry + 8));  // LONG
    }
    return true;
}

int orientation_from_tiff(Bytes tiff) {
    int orientation = 1;
    read_tiff_ifd0(tiff, [&](std::uint32_t tag, std::uint32_t value) {
        if (tag == 274 && value >= 1 && value <= 8) orientation = static_cast<int>(value);
    });
    return orientation;
}

Bytes strip_exif_prefix(Bytes payload) {
    if (payload.size() >= 6 && std::memcmp(payload.data(), "Exif\0\0", 6) == 0) return payload.subspan(6);
    return payload;
}

ImageInfo jpeg_info(Bytes b, const std::string& name) {
    ImageInfo info{ImageFormat::jpeg};
    std::size_t i = 2;
    bool have_size = false, have_scan = false;
    while (i + 4 <= b.size()) {
        if (b[i] != 0xFF) corrupt(name, info.format, "bad marker");
        const std::uint8_t marker = b[i + 1];
        if (marker == 0xFF) { ++i; continue; }  // fill byte
        if (marker == 0xD8 || (marker >= 0xD0 && marker <= 0xD7) || marker == 0x01) { i += 2; continue; }
        const std::size_t length = be16(b, i + 2);
        if (length < 2 || i + 2 + length > b.size()) break;
        const Bytes segment = b.subspan(i + 4, length - 2);
        if (marker >= 0xC0 && marker <= 0xCF && marker != 0xC4 && marker != 0xC8 && marker != 0xCC) {
            if (segment.size() < 5) corrupt(name, info.format, "short frame header");
            info.height = static_cast<int>(be16(segment, 1));
            info.width = static_cast<int>(be16(segment, 3));
            have_size = true;
        } else if (marker == 0xE1 && segment.size() > 6 && std::memcmp(segment.data(), "Exif\0\0", 6) == 0) {
            info.orientation = orientation_from_tiff(segment.subspan(6));
        } else if (marker == 0xDA) {
            have_scan = true;
            i += 2 + length;
            break;
        }
        i += 2 + length;
    }
    if (!have_size) corrupt(name, info.format, "no frame header (truncated?)");
    if (!have_scan) fail(ErrorKind::input, "{} is a truncated JPEG file (no image data)", name);
    // Entropy-coded data never contains FF D9 (FF is stuffed with 00), so the end-of-image marker
    // after the scan proves the file was not cut short.
    bool have_end = false;
    for (std::size_t k = b.size(); k-- > i && k >= 1;) {
        if (b[k - 1] == 0xFF && b[k] == 0xD9) { have_end = true; break; }
    }
    if (!have_end) fail(ErrorKind::input, "{} is a truncated JPEG file (no end-of-image marker)", name);
    return info;
}

ImageInfo png_info(Bytes b, const std::string& name) {
    ImageInfo info{ImageFormat::png};
    if (b.size() < 33 || !starts_with(b, 12, "IHDR")) corrupt(name, info.format, "no IHDR header");
    const std::uint32_t w = be32(b, 16), h = be32(b, 20);
    if (w == 0 || h == 0 || w > 0x7fffffff || h > 0x7fffffff) corrupt(name, info.format, "bad dimensions");
    info.width = static_cast<int>(w);
    info.height = static_cast<int>(h);
    // Walk the chunks: find eXIf (orientation) and check that IEND is reached (not truncated).
    std::size_t i = 8;
    bool have_end = false;
    while (i + 12 <= b.size()) {
        const std::uint32_t length = be32(b, i);
        if (length > b.size() - i - 12) break;
        if (starts_with(b, i + 4, "eXIf")) info.orientation = orientation_from_tiff(b.subspan(i + 8, length));
        if (starts_with(b, i + 4, "IEND")) { have_end = true; break; }
        i += 12 + length;
    }
    if (!have_end) fail(ErrorKind::input, "{} is a truncated PNG file (no IEND chunk)", name);
    return info;
}

ImageInfo gif_info(Bytes b, const std::string& name) {
    ImageInfo info{ImageFormat::gif};
    if (b.size() < 13) corrupt(name, info.format, "short header");
    info.width = static_cast<int>(le16(b, 6));
    info.height = static_cast<int>(le16(b, 8));
    return info;
}

ImageInfo bmp_info(Bytes b, const std::string& name) {
    ImageInfo info{ImageFormat::bmp};
    if (b.size() < 26) corrupt(name, info.format, "short header");
    const std::uint32_t header_size = le32(b, 14);
    if (header_size == 12) {
        info.width = static_cast<int>(le16(b, 18));
        info.height = static_cast<int>(le16(b, 20));
    } else {
        const auto w = static_cast<std::int32_t>(le32(b, 18));
        const auto h = static_cast<std::int32_t>(le32(b, 22));
        if (w <= 0 || h == 0 || h == INT32_MIN) corrupt(name, info.format, "bad dimensions");
        info.width = w;
        info.height = h < 0 ? -h : h;
    }
    return info;
}

ImageInfo tiff_info(Bytes b, const std::string& name) {
    ImageInfo info{ImageFormat::tiff};
    std::uint32_t w = 0, h = 0;
    const bool ok = read_tiff_ifd0(b, [&](std::uint32_t tag, std::uint32_t value) {
        if (tag == 256) w = value;
        if (tag == 257) h = value;
        if (tag == 274 && value >= 1 && value <= 8) info.orientation = static_cast<int>(value);
    });
    if (!ok || w == 0 || h == 0 || w > 0x7fffffff || h > 0x7fffffff) corrupt(name, info.format, "bad header");
    info.width = static_cast<int>(w);
    info.height = static_cast<int>(h);
    return info;
}

ImageInfo webp_info(Bytes b, const std::string& name) {
    ImageInfo info{ImageFormat::webp};
    if (b.size() < 30) corrupt(name, info.format, "short header");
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
        // Look for an EXIF chunk for the orientation.
        std::size_t i = 12;
        while (i + 8 <= b.size()) {
            const std::uint32_t length = le32(b, i + 4);
            if (length > b.size() - i - 8) break;
            if (starts_with(b, i, "EXIF"))
                info.orientation = orientation_from_tiff(strip_exif_prefix(b.subspan(i + 8, length)));
            i += 8 + length + (length & 1);
        }
    } else {
        corrupt(name, info.format, "unknown chunk layout");
    }
    if (info.width <= 0 || info.height <= 0) corrupt(name, info.format, "bad dimensions");
    return info;
}

void quiet_opencv() {
    static std::once_flag once;
    std::call_once(once, [] { cv::utils::logging::setLogLevel(cv::utils::logging::LOG_LEVEL_SILENT); });
}

/// Composites `alpha` (0..255 per pixel) over white.
void over_white(cv::Mat& rgb, const cv::Mat& alpha) {
    for (int y = 0; y < rgb.rows; ++y) {
        auto* p = rgb.ptr<std::uint8_t>(y);
        const auto* a = alpha.ptr<std::uint8_t>(y);
        for (int x = 0; x < rgb.cols; ++x) {
            const int w = a[x];
            for (int c = 0; c < 3; ++c) p[3 * x + c] = static_cast<std::uint8_t>((p[3 * x + c] * w + 255 * (255 - w) + 127) / 255);
        }
    }
}

/// Any OpenCV-decoded Mat (1-4 channels, BGR order, 8/16-bit or float) to 8-bit RGB.
cv::Mat to_rgb8(cv::Mat mat) {
    if (mat.depth() == CV_16U) {
        mat.convertTo(mat, CV_8U, 1.0 / 257.0);
    } else if (mat.depth() == CV_32F || mat.depth() == CV_64F) {
        mat.convertTo(mat, CV_8U, 255.0);
    } else if (mat.depth() != CV_8U) {
        double lo = 0, hi = 0;
        cv::minMaxLoc(mat.reshape(1), &lo, &hi);
        mat.convertTo(mat, CV_8U, hi > lo ? 255.0 / (hi - lo) : 1.0, hi > lo ? -lo * 255.0 / (hi - lo) : 0.0);
    }
    cv::Mat rgb, alpha;
    switch (mat.channels()) {
        case 1: cv::cvtColor(mat, rgb, cv::COLOR_GRAY2RGB); break;
        case 2: {
            std::vector<cv::Mat> planes;
            cv::split(mat, planes);
            cv::cvtColor(planes[0], rgb, cv::COLOR_GRAY2RGB);
            alpha = planes[1];
            break;
        }
        case 3: cv::cvtColor(mat, rgb, cv::COLOR_BGR2RGB); break;
        default: {
            cv::cvtColor(mat, rgb, cv::COLOR_BGRA2RGB);
            cv::extractChannel(mat, alpha, 3);
            break;
        }
    }
    if (!alpha.empty()) over_white(rgb, alpha);
    return rgb;
}

}  // namespace

const char* format_name(ImageFormat format) noexcept {
    switch (format) {
        case ImageFormat::jpeg: return "JPEG";
        case ImageFormat::png: return "PNG";
        case ImageFormat::gif: return "GIF";
        case ImageFormat::bmp: return "BMP";
        case ImageFormat::tiff: return "TIFF";
        case ImageFormat::webp: return "WebP";
        case ImageFormat::unknown: break;
    }
    return "unknown";
}

ImageInfo read_image_info(Bytes bytes, const std::string& name) {
    if (bytes.empty()) fail(ErrorKind::input, "{} is empty (0 bytes)", name);
    switch (sniff(bytes)) {
        case ImageFormat::jpeg: return jpeg_info(bytes, name);
        case ImageFormat::png: return png_info(bytes, name);
        case ImageFormat::gif: return gif_info(bytes, name);
        case ImageFormat::bmp: return bmp_info(bytes, name);
        case ImageFormat::tiff: return tiff_info(bytes, name);
        case ImageFormat::webp: return webp_info(bytes, name);
        case ImageFormat::unknown: break;
    }
    fail(ErrorKind::input, "{} is not an image (expected JPEG, PNG, GIF, BMP, TIFF or WebP data)", name);
}

Image apply_exif_orientation(const Image& image, int orientation) {
    if (orientation <= 1 || orientation > 8) return image;
    const cv::Mat src = mat_view(image);
    cv::Mat out;
    switch (orientation) {
        case 2: cv::flip(src, out, 1); break;
        case 3: cv::flip(src, out, -1); break;
        case 4: cv::flip(src, out, 0); break;
        case 5: cv::transpose(src, out); break;
        case 6: cv::transpose(src, out); cv::flip(out, out, 1); break;
        case 7: cv::transpose(src, out); cv::flip(out, out, -1); break;
        case 8: cv::transpose(src, out); cv::flip(out, out, 0); break;
        default: out = src; break;
    }
    return image_from_mat(out);
}

Image decode_image(Bytes bytes, const std::string& name, const LoadImageOptions& options) {
    quiet_opencv();
    const ImageInfo info = read_image_info(bytes, name);
    if (info.width <= 0 || info.height <= 0) corrupt(name, info.format, "bad dimensions");
    const std::int64_t pixels = std::int64_t(info.width) * info.height;
    if (pixels > options.max_pixels) {
        fail(ErrorKind::input, "{} declares {} x {} pixels ({:.0f} megapixels), more than the limit of {:.0f}",
             name, info.width, info.height, pixels / 1e6, options.max_pixels / 1e6);
    }
    Image image;
    if (info.format == ImageFormat::gif) {
        int w = 0, h = 0, n = 0;
        if (bytes.size() > static_cast<std::size_t>(INT32_MAX)) corrupt(name, info.format, "file too large");
        stbi_uc* data = stbi_load_from_memory(bytes.data(), static_cast<int>(bytes.size()), &w, &h, &n, 4);
        if (!data) corrupt(name, info.format, stbi_failure_reason() ? stbi_failure_reason() : "decode failed");
        cv::Mat rgba(h, w, CV_8UC4, data);
        cv::Mat rgb, alpha;
        cv::cvtColor(rgba, rgb, cv::COLOR_RGBA2RGB);
        cv::extractChannel(rgba, alpha, 3);
        over_white(rgb, alpha);
        stbi_image_free(data);
        image = image_from_mat(rgb);
    } else {
        cv::Mat decoded;
        try {
            const cv::Mat buffer(1, static_cast<int>(bytes.size()), CV_8U, const_cast<std::uint8_t*>(bytes.data()));
            decoded = cv::imdecode(buffer, cv::IMREAD_UNCHANGED | cv::IMREAD_IGNORE_ORIENTATION);
        } catch (const cv::Exception& e) {
            corrupt(name, info.format, "the decoder failed (corrupt or truncated data)");
        }
        if (decoded.empty()) corrupt(name, info.format, "the decoder failed (corrupt or truncated data)");
        image = image_from_mat(to_rgb8(decoded));
    }
    if (options.apply_orientation && info.orientation != 1) image = apply_exif_orientation(image, info.orientation);
    return image;
}

Image load_image(const std::filesystem::path& path, const LoadImageOptions& options) {
    const std::vector<std::uint8_t> bytes = read_file(path);
    return decode_image(bytes, path.string(), options);
}

std::vector<std::uint8_t> encode_image(const Image& image, const std::string& extension, int jpeg_quality) {
    quiet_opencv();
    cv::Mat bgr;
    const cv::Mat view = mat_view(image);
    if (image.channels == 3) cv::cvtColor(view, bgr, cv::COLOR_RGB2BGR);
    else if (image.channels == 4) cv::cvtColor(view, bgr, cv::COLOR_RGBA2BGRA);
    else bgr = view;
    std::vector<int> params;
    std::string ext = extension;
    std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
    if (!ext.empty() && ext[0] == '.') ext.erase(0, 1);
    if (ext == "jpg" || ext == "jpeg") params = {cv::IMWRITE_JPEG_QUALITY, jpeg_quality};
    else if (ext == "png") params = {cv::IMWRITE_PNG_COMPRESSION, 3};
    else fail(ErrorKind::usage, "cannot write images as .{}: use .png or .jpg", ext);
    std::vector<std::uint8_t> out;
    if (!cv::imencode("." + ext, bgr, out, params)) fail(ErrorKind::internal, "encoding a .{} image failed", ext);
    return out;
}

void save_image(const std::filesystem::path& path, const Image& image) {
    const auto bytes = encode_image(image, path.extension().string());
    write_file_atomic(path, bytes);
}

}  // namespace facetween::io
