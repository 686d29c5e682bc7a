// BMP decoding, the format's own rules (Windows BMP: the core and info headers up to V5; 1, 4
// and 8 bits through a palette, uncompressed or run-length coded; 16, 24 and 32 bits, with
// bit-field masks and alpha), with no library: the only library that decoded BMP here was
// OpenCV's image codecs, whose dependencies (GDAL, DICOM, PDF, ...) cost every start of the
// program about 100 ms of dynamic linking (docs/BENCHMARKS.md).
#include <algorithm>
#include <array>
#include <bit>
#include <cstdint>

#include "image_decoders.hpp"

namespace facetween::io::detail {
namespace {

constexpr ImageFormat bmp = ImageFormat::bmp;

/// One channel of a bit-field pixel: its mask's bits, scaled to 0..255.
struct Field {
    std::uint32_t mask = 0;
    int shift = 0;
    std::uint64_t max = 0;

    explicit Field(std::uint32_t m = 0) : mask(m) {
        if (m != 0) {
            shift = std::countr_zero(m);
            max = m >> shift;
        }
    }
    std::uint8_t operator()(std::uint32_t pixel) const {
        if (max == 0)
            return 0;
        const std::uint64_t v = (pixel & mask) >> shift;
        return static_cast<std::uint8_t>((std::min(v, max) * 255 + max / 2) / max);
    }
};

/// What the headers say.
struct Header {
    int width = 0, height = 0;
    bool top_down = false;
    int bits = 0;
    std::uint32_t compression = 0;
    std::uint32_t data_offset = 0;
    std::array<Field, 4> fields;                       // red, green, blue, alpha (16 and 32 bits)
    std::vector<std::array<std::uint8_t, 3>> palette;  // RGB (up to 8 bits)
};

constexpr std::uint32_t bi_rgb = 0, bi_rle8 = 1, bi_rle4 = 2, bi_bitfields = 3,
                        bi_alphabitfields = 6;

Header read_header(Bytes b, const std::string& name) {
    Header h;
    if (b.size() < 26)
        truncated(name, bmp, b.size(), "no complete header");
    h.data_offset = le32(b, 10);
    const std::uint32_t size = le32(b, 14);
    std::size_t entry = 4;  // bytes per palette entry
    std::uint32_t colours = 0;
    if (size == 12) {
        h.width = int(le16(b, 18));
        h.height = int(le16(b, 20));
        h.bits = int(le16(b, 24));
        entry = 3;
    } else if (size >= 40) {
        if (b.size() < 14 + std::size_t(std::min<std::uint32_t>(size, 56)))
            truncated(name, bmp, b.size(), "no complete header");
        const auto w = static_cast<std::int32_t>(le32(b, 18));
        const auto ht = static_cast<std::int32_t>(le32(b, 22));
        if (w <= 0 || ht == 0 || ht == INT32_MIN)
            corrupt(name, bmp, "header declares {} x {} pixels", w, ht);
        h.width = w;
        h.height = ht < 0 ? -ht : ht;
        h.top_down = ht < 0;
        h.bits = int(le16(b, 28));
        h.compression = le32(b, 30);
        colours = le32(b, 46);
    } else {
        corrupt(name, bmp, "unknown header size {}", size);
    }
    const bool masks = h.compression == bi_bitfields || h.compression == bi_alphabitfields;
    const bool paletted = h.bits == 1 || h.bits == 4 || h.bits == 8;
    if (!paletted && h.bits != 16 && h.bits != 24 && h.bits != 32)
        corrupt(name, bmp, "{} bits per pixel", h.bits);
    if ((h.compression == bi_rle8 && h.bits != 8) || (h.compression == bi_rle4 && h.bits != 4) ||
        (masks && h.bits != 16 && h.bits != 32) ||
        (h.compression != bi_rgb && h.compression != bi_rle8 && h.compression != bi_rle4 && !masks))
        corrupt(name, bmp, "compression {} with {} bits per pixel", h.compression, h.bits);
    if (h.top_down && (h.compression == bi_rle8 || h.compression == bi_rle4))
        corrupt(name, bmp, "a top-down picture cannot be run-length coded");
    if (masks) {
        // The masks follow a 40-byte header, or are part of a larger one.
        const std::size_t at = 14 + 40;
        if (b.size() < at + 12)
            truncated(name, bmp, b.size(), "no complete colour masks");
        h.fields = {Field(le32(b, at)), Field(le32(b, at + 4)), Field(le32(b, at + 8)),
                    Field((size >= 56 || h.compression == bi_alphabitfields) && b.size() >= at + 16
                              ? le32(b, at + 12)
                              : 0)};
    } else if (h.bits == 16) {
        h.fields = {Field(0x7c00), Field(0x03e0), Field(0x001f), Field()};
    } else if (h.bits == 32) {
        h.fields = {Field(0xff0000), Field(0xff00), Field(0xff), Field()};
    }
    if (paletted) {
        const std::uint32_t most = 1u << h.bits;
        const std::uint32_t count = colours == 0 ? most : std::min(colours, most);
        const std::size_t at = 14 + std::size_t(size);
        h.palette.assign(most, {0, 0, 0});
        for (std::uint32_t i = 0; i < count; ++i) {
            const std::size_t e = at + i * entry;
            if (e + 3 > b.size())
                truncated(name, bmp, b.size(), "no complete palette");
            h.palette[i] = {b[e + 2], b[e + 1], b[e]};
        }
    }
    if (h.width <= 0 || h.height <= 0)
        corrupt(name, bmp, "header declares {} x {} pixels", h.width, h.height);
    if (h.data_offset >= b.size())
        truncated(name, bmp, b.size(), "no pixel data");
    return h;
}

/// The image row that file row `r` fills (files store the bottom row first unless top-down).
std::uint8_t* row_of(Image& image, const Header& h, int r) {
    return image.at(0, h.top_down ? r : h.height - 1 - r);
}

/// The bytes of an uncompressed row, padded to 4.
std::uint64_t row_bytes(const Header& h) {
    return (std::uint64_t(h.width) * unsigned(h.bits) + 31) / 32 * 4;
}

/// Uncompressed rows (BI_RGB, BI_BITFIELDS), all present; alpha, where the masks have it, into
/// `alpha`.
void decode_rows(Bytes b, const Header& h, Image& image, std::vector<std::uint8_t>& alpha) {
    const std::size_t stride = std::size_t(row_bytes(h));
    const bool has_alpha = h.fields[3].mask != 0;
    if (has_alpha)
        alpha.assign(std::size_t(h.width) * std::size_t(h.height), 255);
    for (int r = 0; r < h.height; ++r) {
        const std::uint8_t* in = b.data() + h.data_offset + std::size_t(r) * stride;
        std::uint8_t* out = row_of(image, h, r);
        const std::size_t row = std::size_t(h.top_down ? r : h.height - 1 - r);
        for (int x = 0; x < h.width; ++x, out += 3) {
            if (h.bits <= 8) {
                const int per_byte = 8 / h.bits;
                const int shift = 8 - h.bits * (1 + x % per_byte);
                const int index = (in[x / per_byte] >> shift) & ((1 << h.bits) - 1);
                std::copy_n(h.palette[std::size_t(index)].data(), 3, out);
            } else if (h.bits == 24) {
                out[0] = in[3 * x + 2];
                out[1] = in[3 * x + 1];
                out[2] = in[3 * x];
            } else {
                const std::size_t bytes = std::size_t(h.bits / 8);
                std::uint32_t pixel = 0;
                for (std::size_t k = 0; k < bytes; ++k)
                    pixel |= std::uint32_t(in[bytes * std::size_t(x) + k]) << (8 * k);
                for (int c = 0; c < 3; ++c)
                    out[c] = h.fields[std::size_t(c)](pixel);
                if (has_alpha)
                    alpha[row * std::size_t(h.width) + std::size_t(x)] = h.fields[3](pixel);
            }
        }
    }
}

/// Run-length coded rows (BI_RLE8, BI_RLE4): pixels the codes skip keep palette entry 0.
void decode_runs(Bytes b, const Header& h, Image& image) {
    const bool four = h.bits == 4;
    for (int r = 0; r < h.height; ++r) {
        std::uint8_t* out = row_of(image, h, r);
        for (int x = 0; x < h.width; ++x)
            std::copy_n(h.palette[0].data(), 3, out + 3 * x);
    }
    std::size_t i = h.data_offset;
    int x = 0, r = 0;
    const auto put = [&](int index) {
        if (x < h.width && r < h.height)
            std::copy_n(h.palette[std::size_t(index)].data(), 3, row_of(image, h, r) + 3 * x);
        ++x;
    };
    while (i + 1 < b.size() && r < h.height) {
        const int count = b[i], value = b[i + 1];
        i += 2;
        if (count > 0) {
            for (int k = 0; k < count; ++k)
                put(four ? (k % 2 == 0 ? value >> 4 : value & 15) : value);
        } else if (value == 0) {  // end of line
            x = 0;
            ++r;
        } else if (value == 1) {  // end of picture
            return;
        } else if (value == 2) {  // delta
            if (i + 1 >= b.size())
                return;
            x += b[i];
            r += b[i + 1];
            i += 2;
        } else {  // `value` literal pixels, padded to a 16-bit boundary
            const std::size_t bytes = four ? std::size_t(value + 1) / 2 : std::size_t(value);
            if (i + bytes > b.size())
                return;
            for (int k = 0; k < value; ++k)
                put(four ? (k % 2 == 0 ? b[i + std::size_t(k / 2)] >> 4
                                       : b[i + std::size_t(k / 2)] & 15)
                         : b[i + std::size_t(k)]);
            i += bytes + (bytes & 1);
        }
    }
}

/// The headers, checked; uncompressed rows (whose size is known) all present.
Header read_checked(Bytes b, const std::string& name) {
    const Header h = read_header(b, name);
    const bool runs = h.compression == bi_rle8 || h.compression == bi_rle4;
    if (!runs && std::uint64_t(h.data_offset) + row_bytes(h) * std::uint64_t(h.height) > b.size())
        truncated(name, bmp, b.size(), "pixel rows missing");
    return h;
}

}  // namespace

ImageInfo bmp_info(Bytes bytes, const std::string& name) {
    const Header h = read_checked(bytes, name);
    ImageInfo info{bmp};
    info.width = h.width;
    info.height = h.height;
    return info;
}

DecodedImage decode_bmp(Bytes bytes, const std::string& name) {
    const Header h = read_checked(bytes, name);
    const bool runs = h.compression == bi_rle8 || h.compression == bi_rle4;
    DecodedImage decoded;
    decoded.image = Image(h.width, h.height);
    std::vector<std::uint8_t> alpha;
    if (runs)
        decode_runs(bytes, h, decoded.image);
    else
        decode_rows(bytes, h, decoded.image, alpha);
    // Alpha, when the masks declare it: composited over white, unless every pixel is 0 (a
    // writer that declared the mask and left it empty).
    if (!alpha.empty() && std::any_of(alpha.begin(), alpha.end(), [](auto a) { return a != 0; })) {
        std::uint8_t* p = decoded.image.pixels.data();
        for (std::size_t k = 0; k < alpha.size(); ++k)
            for (int c = 0; c < 3; ++c, ++p)
                *p = over_white(*p, alpha[k]);
    }
    return decoded;
}

}  // namespace facetween::io::detail
