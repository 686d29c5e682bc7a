#include "damaged_images.hpp"

#include <cstdlib>
#include <cstring>
#include <random>
#include <string>

#include "image_fixtures.hpp"

namespace facetween::test {
namespace {

[[noreturn]] void broken_fixture(const char* what) {
    std::fprintf(stderr, "damaged_images: %s\n", what);
    std::abort();
}

/// Offset of the first `a` `b` byte pair at or after `from`, or npos.
std::size_t find_pair(const Bytes& bytes, std::uint8_t a, std::uint8_t b, std::size_t from = 0) {
    for (std::size_t i = from; i + 1 < bytes.size(); ++i) {
        if (bytes[i] == a && bytes[i + 1] == b)
            return i;
    }
    return std::string::npos;
}

std::uint32_t le32(const Bytes& b, std::size_t i) {
    return b[i] | (std::uint32_t(b[i + 1]) << 8) | (std::uint32_t(b[i + 2]) << 16) |
           (std::uint32_t(b[i + 3]) << 24);
}

}  // namespace

Bytes jpeg_declaring(const Bytes& jpeg, int width, int height) {
    std::size_t sof = find_pair(jpeg, 0xFF, 0xC0);
    if (sof == std::string::npos)
        sof = find_pair(jpeg, 0xFF, 0xC2);
    if (sof == std::string::npos)
        broken_fixture("no frame header in the JPEG");
    Bytes out = jpeg;
    out[sof + 5] = static_cast<std::uint8_t>(height >> 8);
    out[sof + 6] = static_cast<std::uint8_t>(height & 0xFF);
    out[sof + 7] = static_cast<std::uint8_t>(width >> 8);
    out[sof + 8] = static_cast<std::uint8_t>(width & 0xFF);
    return out;
}

Bytes garble_jpeg_scan(const Bytes& jpeg, double at, std::size_t count, unsigned seed) {
    const std::size_t sos = find_pair(jpeg, 0xFF, 0xDA);
    if (sos == std::string::npos || sos + 4 > jpeg.size())
        broken_fixture("no scan in the JPEG");
    const std::size_t begin = sos + 2 + ((std::size_t(jpeg[sos + 2]) << 8) | jpeg[sos + 3]);
    std::size_t end = jpeg.size() - 2;
    while (end > begin && !(jpeg[end] == 0xFF && jpeg[end + 1] == 0xD9))
        --end;
    std::size_t first = begin + static_cast<std::size_t>(at * double(end - begin));
    if (first > begin && jpeg[first - 1] == 0xFF)
        ++first;  // keep a stuffed FF 00 pair whole
    if (first + count > end)
        broken_fixture("the JPEG's scan is too short to garble");
    Bytes out = jpeg;
    std::mt19937 rng(seed);
    for (std::size_t i = first; i < first + count; ++i)
        out[i] = static_cast<std::uint8_t>(rng() % 255);  // never 0xFF
    return out;
}

Bytes png_iend_out_of_place() {
    Bytes png = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};
    const Bytes ihdr = {0, 0, 0, 1, 0, 0, 0, 1, 8, 2, 0, 0, 0};  // 1 x 1, 8-bit RGB
    for (const Bytes& chunk : {png_chunk("IHDR", ihdr), png_chunk("IEND", {})})
        png.insert(png.end(), chunk.begin(), chunk.end());
    png.resize(png.size() + 9, 0);
    return png;
}

Bytes garble_webp(const Bytes& webp) {
    if (webp.size() < 30 || std::memcmp(webp.data() + 12, "VP8 ", 4) != 0)
        broken_fixture("not a simple lossy WebP");
    Bytes out = webp;
    out[20] = static_cast<std::uint8_t>((out[20] & 0xE1) | 0x0E);  // key frame of profile 7
    return out;
}

Bytes tiff_with_unknown_compression(const Bytes& tiff) {
    if (tiff.size() < 8 || tiff[0] != 'I' || tiff[1] != 'I')
        broken_fixture("not a little-endian TIFF");
    const std::size_t ifd = le32(tiff, 4);
    const std::size_t count = tiff[ifd] | (std::size_t(tiff[ifd + 1]) << 8);
    Bytes out = tiff;
    for (std::size_t k = 0; k < count; ++k) {
        const std::size_t entry = ifd + 2 + 12 * k;
        if ((tiff[entry] | (tiff[entry + 1] << 8)) == 259) {  // Compression, a SHORT
            out[entry + 8] = 0x0F;
            out[entry + 9] = 0x27;  // 9999
            return out;
        }
    }
    broken_fixture("no compression tag in the TIFF");
}

Bytes gif_with_corrupt_later_frames(const Bytes& gif) {
    Bytes out = gif;
    std::size_t i = 13;
    const auto colour_table = [](std::uint8_t flags) {
        return (flags & 0x80) ? 3 * (std::size_t(2) << (flags & 7)) : 0;
    };
    i += colour_table(out[10]);
    int frame = 0;
    while (i < out.size() && out[i] != 0x3B) {
        bool corrupt = false;
        if (out[i] == 0x21) {
            i += 2;
        } else if (out[i] == 0x2C) {
            i += 10 + colour_table(out[i + 9]);
            corrupt = frame++ > 0;
            if (corrupt)
                out[i] = 11;  // LZW code size beyond the 8 bits GIF allows
            i += 1;
        } else {
            broken_fixture("unexpected block in the GIF");
        }
        for (std::size_t n = out[i]; n != 0; n = out[i]) {  // sub-blocks
            if (corrupt)
                std::memset(out.data() + i + 1, 0xFF, n);
            i += 1 + n;
        }
        i += 1;
    }
    if (frame < 2)
        broken_fixture("the GIF has fewer than two frames");
    return out;
}

}  // namespace facetween::test
