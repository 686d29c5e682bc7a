#include "image_fixtures.hpp"

#include <cstdio>
#include <cstdlib>
#include <cstring>

#include <gif_lib.h>
#include <jpeglib.h>
#include <opencv2/imgcodecs.hpp>

namespace facetween::test {

Bytes encode_cv(const cv::Mat& mat, const std::string& extension, const std::vector<int>& params) {
    Bytes out;
    if (!cv::imencode(extension, mat, out, params)) {
        std::fprintf(stderr, "cv::imencode(%s) failed\n", extension.c_str());
        std::abort();
    }
    return out;
}

std::uint32_t png_crc(const std::uint8_t* data, std::size_t size) {
    std::uint32_t c = 0xFFFFFFFFu;
    for (std::size_t i = 0; i < size; ++i) {
        c ^= data[i];
        for (int k = 0; k < 8; ++k)
            c = (c >> 1) ^ (0xEDB88320u & (0u - (c & 1u)));
    }
    return ~c;
}

namespace {
// Fixed-size writes into pre-sized buffers (GCC 12 at -O3 misreports growing inserts).
void set_be32(Bytes& out, std::size_t at, std::uint32_t v) {
    for (int k = 0; k < 4; ++k)
        out[at + static_cast<std::size_t>(k)] = static_cast<std::uint8_t>(v >> (24 - 8 * k));
}
}  // namespace

Bytes png_chunk(const std::string& type, const Bytes& data) {
    Bytes out(12 + data.size());
    set_be32(out, 0, static_cast<std::uint32_t>(data.size()));
    std::memcpy(out.data() + 4, type.data(), 4);
    if (!data.empty())
        std::memcpy(out.data() + 8, data.data(), data.size());
    set_be32(out, 8 + data.size(), png_crc(out.data() + 4, 4 + data.size()));
    return out;
}

Bytes png_declaring(std::uint32_t width, std::uint32_t height) {
    Bytes out = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};
    Bytes ihdr(13, 0);
    set_be32(ihdr, 0, width);
    set_be32(ihdr, 4, height);
    ihdr[8] = 8;  // 8-bit RGB, deflate, no filter, no interlace
    ihdr[9] = 2;
    for (const Bytes& chunk :
         {png_chunk("IHDR", ihdr), png_chunk("IDAT", {0}), png_chunk("IEND", {})})
        out.insert(out.end(), chunk.begin(), chunk.end());
    return out;
}

Bytes with_exif_orientation(const Bytes& jpeg, int orientation, bool big_endian) {
    // APP1: marker, length, "Exif\0\0", TIFF header, IFD0 with one SHORT entry, no next IFD.
    Bytes app1(2 + 2 + 6 + 8 + 2 + 12 + 4, 0);
    std::size_t at = 0;
    const auto u8 = [&](unsigned v) { app1[at++] = static_cast<std::uint8_t>(v); };
    const auto u16 = [&](unsigned v) {
        if (big_endian) {
            u8(v >> 8);
            u8(v & 0xFF);
        } else {
            u8(v & 0xFF);
            u8(v >> 8);
        }
    };
    const auto u32 = [&](std::uint32_t v) {
        if (big_endian) {
            u16(v >> 16);
            u16(v & 0xFFFF);
        } else {
            u16(v & 0xFFFF);
            u16(v >> 16);
        }
    };
    u8(0xFF);
    u8(0xE1);
    const std::size_t length = app1.size() - 2;
    u8(static_cast<unsigned>(length >> 8));
    u8(static_cast<unsigned>(length & 0xFF));
    for (const char c : {'E', 'x', 'i', 'f', '\0', '\0'})
        u8(static_cast<unsigned char>(c));
    u8(big_endian ? 'M' : 'I');
    u8(big_endian ? 'M' : 'I');
    u16(42);
    u32(8);       // IFD0 offset
    u16(1);       // one entry
    u16(0x0112);  // Orientation
    u16(3);       // SHORT
    u32(1);       // count
    u16(static_cast<unsigned>(orientation));
    u16(0);  // padding of the 4-byte value field
    u32(0);  // no next IFD
    Bytes out(jpeg.size() + app1.size());
    std::memcpy(out.data(), jpeg.data(), 2);  // SOI
    std::memcpy(out.data() + 2, app1.data(), app1.size());
    std::memcpy(out.data() + 2 + app1.size(), jpeg.data() + 2, jpeg.size() - 2);
    return out;
}

Bytes cmyk_jpeg(int width, int height, const std::vector<std::uint8_t>& cmyk) {
    jpeg_compress_struct c{};
    jpeg_error_mgr err{};
    c.err = jpeg_std_error(&err);
    jpeg_create_compress(&c);
    unsigned char* buffer = nullptr;
    unsigned long size = 0;
    jpeg_mem_dest(&c, &buffer, &size);
    c.image_width = static_cast<JDIMENSION>(width);
    c.image_height = static_cast<JDIMENSION>(height);
    c.input_components = 4;
    c.in_color_space = JCS_CMYK;
    jpeg_set_defaults(&c);  // CMYK in, CMYK stored, Adobe APP14 marker written
    jpeg_set_quality(&c, 95, TRUE);
    jpeg_start_compress(&c, TRUE);
    std::vector<std::uint8_t> row(static_cast<std::size_t>(width) * 4);
    for (int y = 0; y < height; ++y) {
        for (std::size_t i = 0; i < row.size(); ++i)
            row[i] =
                static_cast<std::uint8_t>(255 - cmyk[static_cast<std::size_t>(y) * row.size() + i]);
        JSAMPROW rows[1] = {row.data()};
        jpeg_write_scanlines(&c, rows, 1);
    }
    jpeg_finish_compress(&c);
    Bytes out(buffer, buffer + size);
    jpeg_destroy_compress(&c);
    std::free(buffer);
    return out;
}

namespace {
int append_to_bytes(GifFileType* gif, const GifByteType* data, int size) {
    auto* out = static_cast<Bytes*>(gif->UserData);
    out->insert(out->end(), data, data + size);
    return size;
}
}  // namespace

Bytes animated_gif(int width, int height, const std::vector<std::array<std::uint8_t, 3>>& palette,
                   const std::vector<std::vector<std::uint8_t>>& frames) {
    Bytes out;
    int error = 0;
    GifFileType* gif = EGifOpen(&out, append_to_bytes, &error);
    if (!gif)
        std::abort();
    EGifSetGifVersion(gif, true);
    int colours = 2;
    while (colours < static_cast<int>(palette.size()))
        colours *= 2;
    std::vector<GifColorType> entries(static_cast<std::size_t>(colours), GifColorType{0, 0, 0});
    for (std::size_t i = 0; i < palette.size(); ++i)
        entries[i] = {palette[i][0], palette[i][1], palette[i][2]};
    ColorMapObject* map = GifMakeMapObject(colours, entries.data());
    bool ok = EGifPutScreenDesc(gif, width, height, 8, 0, map) == GIF_OK;
    const GifByteType loop[3] = {1, 0, 0};
    ok = ok && EGifPutExtensionLeader(gif, APPLICATION_EXT_FUNC_CODE) == GIF_OK;
    ok = ok && EGifPutExtensionBlock(gif, 11, "NETSCAPE2.0") == GIF_OK;
    ok = ok && EGifPutExtensionBlock(gif, 3, loop) == GIF_OK;
    ok = ok && EGifPutExtensionTrailer(gif) == GIF_OK;
    for (const auto& frame : frames) {
        const GifByteType control[4] = {0x04, 1, 0, 0};  // keep previous frame, 10 ms
        ok = ok && EGifPutExtension(gif, GRAPHICS_EXT_FUNC_CODE, 4, control) == GIF_OK;
        ok = ok && EGifPutImageDesc(gif, 0, 0, width, height, false, nullptr) == GIF_OK;
        std::vector<GifPixelType> pixels(frame.begin(), frame.end());
        ok = ok && EGifPutLine(gif, pixels.data(), width * height) == GIF_OK;
    }
    ok = EGifCloseFile(gif, &error) == GIF_OK && ok;
    GifFreeMapObject(map);
    if (!ok)
        std::abort();
    return out;
}

cv::Mat quadrant_pattern(int width, int height) {
    cv::Mat bgr(height, width, CV_8UC3);
    for (int y = 0; y < height; ++y) {
        for (int x = 0; x < width; ++x) {
            const bool right = x >= width / 2, bottom = y >= height / 2;
            cv::Vec3b rgb = !bottom ? (!right ? cv::Vec3b(220, 30, 30) : cv::Vec3b(30, 200, 40))
                                    : (!right ? cv::Vec3b(30, 40, 220) : cv::Vec3b(230, 220, 30));
            bgr.at<cv::Vec3b>(y, x) = cv::Vec3b(rgb[2], rgb[1], rgb[0]);
        }
    }
    return bgr;
}

namespace {

void put16(Bytes& b, std::uint32_t v) {
    b.push_back(std::uint8_t(v));
    b.push_back(std::uint8_t(v >> 8));
}
void put32(Bytes& b, std::uint32_t v) {
    put16(b, v & 0xffff);
    put16(b, v >> 16);
}

}  // namespace

Bytes write_bmp(const BmpSpec& s) {
    Bytes b = {'B', 'M'};
    const std::uint32_t palette_bytes = std::uint32_t(s.palette.size()) * (s.header == 12 ? 3 : 4);
    const std::uint32_t masks_bytes = s.header == 40 ? std::uint32_t(s.masks.size()) * 4 : 0;
    const std::uint32_t offset = 14 + s.header + masks_bytes + palette_bytes;
    put32(b, offset + std::uint32_t(s.pixels.size()));
    put32(b, 0);
    put32(b, offset);
    put32(b, s.header);
    if (s.header == 12) {
        put16(b, std::uint32_t(s.width));
        put16(b, std::uint32_t(s.height));
        put16(b, 1);
        put16(b, std::uint32_t(s.bits));
    } else {
        put32(b, std::uint32_t(s.width));
        put32(b, std::uint32_t(s.height));
        put16(b, 1);
        put16(b, std::uint32_t(s.bits));
        put32(b, s.compression);
        put32(b, std::uint32_t(s.pixels.size()));
        put32(b, 2835);
        put32(b, 2835);
        put32(b, std::uint32_t(s.palette.size()));
        put32(b, 0);
        if (s.header == 40) {
            for (const std::uint32_t m : s.masks)
                put32(b, m);
        } else {
            for (std::size_t k = 0; k < 4; ++k)
                put32(b, k < s.masks.size() ? s.masks[k] : 0);
            while (b.size() < 14 + s.header)
                b.push_back(0);
        }
    }
    for (const auto& c : s.palette) {
        b.insert(b.end(), {c[2], c[1], c[0]});
        if (s.header != 12)
            b.push_back(0);
    }
    b.insert(b.end(), s.pixels.begin(), s.pixels.end());
    return b;
}

}  // namespace facetween::test
