// PNG writing: the rows filtered with PNG's "up" filter and deflated in one call by libdeflate.
//
// zlib (through libpng or OpenCV) spends about three times as long on the same bytes at its
// fastest level, and OpenCV first converts to BGR; the job writes tens of megapixels of PNG
// (sheet, overlays, the key frames' textures), so this is on its critical path. "Up" is the
// filter that measured best here: as fast to apply as none, and within a few percent of the
// smallest files on rendered frames and photos (docs/BENCHMARKS.md, "Export").
#include "png_encoder.hpp"

#include <algorithm>
#include <array>
#include <cstring>
#include <memory>

#include <libdeflate.h>

#include "facetween/core/error.hpp"

namespace facetween::io::detail {
namespace {

// Appends `size` bytes; resize + memcpy rather than vector::insert, which GCC 12 misreads as
// an overflow (-Wstringop-overflow) when inlined here.
void append(std::vector<std::uint8_t>& out, const void* data, std::size_t size) {
    if (size == 0)
        return;
    const std::size_t at = out.size();
    out.resize(at + size);
    std::memcpy(out.data() + at, data, size);
}

void put_be32(std::vector<std::uint8_t>& out, std::uint32_t v) {
    const std::uint8_t bytes[4] = {static_cast<std::uint8_t>(v >> 24),
                                   static_cast<std::uint8_t>(v >> 16),
                                   static_cast<std::uint8_t>(v >> 8), static_cast<std::uint8_t>(v)};
    append(out, bytes, 4);
}

// A chunk: length, type, data, CRC-32 of type and data.
void put_chunk(std::vector<std::uint8_t>& out, const char (&type)[5], const std::uint8_t* data,
               std::size_t size) {
    put_be32(out, static_cast<std::uint32_t>(size));
    const std::size_t start = out.size();
    append(out, type, 4);
    append(out, data, size);
    put_be32(out, static_cast<std::uint32_t>(libdeflate_crc32(0, out.data() + start, size + 4)));
}

struct CompressorDeleter {
    void operator()(libdeflate_compressor* c) const noexcept { libdeflate_free_compressor(c); }
};

}  // namespace

std::vector<std::uint8_t> encode_png(const Image& image, int level) {
    const int channels = image.channels;
    if (image.empty() || (channels != 1 && channels != 3 && channels != 4) ||
        image.pixels.size() != static_cast<std::size_t>(image.width) * image.height *
                                   static_cast<std::size_t>(channels)) {
        fail(ErrorKind::internal, "cannot encode a {} x {} image with {} channels as PNG",
             image.width, image.height, channels);
    }
    const std::size_t stride = static_cast<std::size_t>(image.width) * channels;
    const std::size_t height = static_cast<std::size_t>(image.height);
    // Each row: its filter byte (2 = up), then the difference to the row above.
    std::vector<std::uint8_t> filtered((stride + 1) * height);
    for (std::size_t y = 0; y < height; ++y) {
        const std::uint8_t* row = image.pixels.data() + y * stride;
        std::uint8_t* dst = filtered.data() + y * (stride + 1);
        if (y == 0) {
            dst[0] = 0;
            std::memcpy(dst + 1, row, stride);
            continue;
        }
        dst[0] = 2;
        const std::uint8_t* above = row - stride;
        for (std::size_t i = 0; i < stride; ++i)
            dst[1 + i] = static_cast<std::uint8_t>(row[i] - above[i]);
    }

    const std::unique_ptr<libdeflate_compressor, CompressorDeleter> compressor(
        libdeflate_alloc_compressor(std::clamp(level, 1, 12)));
    if (!compressor)
        fail(ErrorKind::internal, "out of memory for the PNG compressor");
    // The compressed stream into a buffer of the worst case's size that is not cleared first:
    // only the pages it is written to are touched (a photo-sized bound is most of the peak of
    // writing a sheet otherwise), then copied into its chunk.
    const std::size_t bound = libdeflate_zlib_compress_bound(compressor.get(), filtered.size());
    const std::unique_ptr<std::uint8_t[]> stream(new std::uint8_t[bound]);
    const std::size_t compressed = libdeflate_zlib_compress(compressor.get(), filtered.data(),
                                                            filtered.size(), stream.get(), bound);
    if (compressed == 0 || compressed > 0x7fffffffu)
        fail(ErrorKind::internal, "deflating a {} x {} PNG failed", image.width, image.height);
    filtered = {};

    std::vector<std::uint8_t> out;
    out.reserve(compressed + 64);
    const std::uint8_t signature[] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
    append(out, signature, sizeof signature);

    std::array<std::uint8_t, 13> header{};
    const auto w = static_cast<std::uint32_t>(image.width);
    const auto h = static_cast<std::uint32_t>(image.height);
    for (int i = 0; i < 4; ++i) {
        header[i] = static_cast<std::uint8_t>(w >> (24 - 8 * i));
        header[4 + i] = static_cast<std::uint8_t>(h >> (24 - 8 * i));
    }
    header[8] = 8;                                          // bits per sample
    header[9] = channels == 1 ? 0 : channels == 3 ? 2 : 6;  // grey, RGB, RGBA
    header[10] = header[11] = header[12] = 0;  // deflate, adaptive filters, no interlace
    put_chunk(out, "IHDR", header.data(), header.size());
    put_chunk(out, "IDAT", stream.get(), compressed);
    put_chunk(out, "IEND", nullptr, 0);
    return out;
}

}  // namespace facetween::io::detail
