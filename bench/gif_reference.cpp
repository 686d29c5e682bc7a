// THE BASELINE OF bench/gif_bench.cpp, not part of the library: src/export/gif.cpp as it was
// before the encoder of issue 21 (commit 28c36fe), kept only so that the benchmark can run the
// old and the new encoder side by side on the same frames in the same process. The code is the
// old file's, unchanged but for the names (ReferenceGifWriter in facetween::bench::reference).

#include "gif_reference.hpp"

#include <gif_lib.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <numeric>
#include <vector>

#include "facetween/core/error.hpp"
#include "facetween/io/files.hpp"

namespace facetween::bench::reference {
namespace fs = std::filesystem;

namespace {

constexpr int bins_per_axis = 32;  // 5 bits per channel
constexpr int bin_count = bins_per_axis * bins_per_axis * bins_per_axis;

int bin_of(int r, int g, int b) {
    return ((r >> 3) << 10) | ((g >> 3) << 5) | (b >> 3);
}

using Rgb = std::array<std::uint8_t, 3>;

struct Histogram {
    std::vector<std::uint32_t> count = std::vector<std::uint32_t>(bin_count, 0);
    std::vector<std::array<std::uint64_t, 3>> sum =
        std::vector<std::array<std::uint64_t, 3>>(bin_count);
};

/// Median cut (Heckbert 1982) over the non-empty histogram bins: the box with the most pixels
/// times its longest side is split at the pixel-weighted median of that side, until there are
/// `colours` boxes; each palette entry is the mean colour of the pixels in its box.
std::vector<Rgb> median_cut(const Histogram& histogram, int colours) {
    std::vector<int> bins;
    for (int i = 0; i < bin_count; ++i)
        if (histogram.count[i] > 0)
            bins.push_back(i);
    struct Box {
        std::size_t begin, end;
        std::uint64_t pixels;
        int axis;   // longest side: 0 r, 1 g, 2 b
        int range;  // its length in bins
    };
    const auto coordinate = [](int bin, int axis) { return (bin >> (10 - 5 * axis)) & 31; };
    const auto make_box = [&](std::size_t begin, std::size_t end) {
        Box box{begin, end, 0, 0, 0};
        int lo[3] = {31, 31, 31}, hi[3] = {0, 0, 0};
        for (std::size_t k = begin; k < end; ++k) {
            box.pixels += histogram.count[bins[k]];
            for (int a = 0; a < 3; ++a) {
                lo[a] = std::min(lo[a], coordinate(bins[k], a));
                hi[a] = std::max(hi[a], coordinate(bins[k], a));
            }
        }
        for (int a = 0; a < 3; ++a) {
            if (hi[a] - lo[a] > box.range) {
                box.range = hi[a] - lo[a];
                box.axis = a;
            }
        }
        return box;
    };
    std::vector<Box> boxes;
    if (!bins.empty())
        boxes.push_back(make_box(0, bins.size()));
    while (static_cast<int>(boxes.size()) < colours) {
        std::size_t best = boxes.size();
        double best_score = 0;
        for (std::size_t i = 0; i < boxes.size(); ++i) {
            const double score = static_cast<double>(boxes[i].pixels) * boxes[i].range;
            if (boxes[i].end - boxes[i].begin > 1 && score > best_score) {
                best = i;
                best_score = score;
            }
        }
        if (best == boxes.size())
            break;  // every box is a single bin
        const Box box = boxes[best];
        std::sort(bins.begin() + box.begin, bins.begin() + box.end,
                  [&](int a, int b) { return coordinate(a, box.axis) < coordinate(b, box.axis); });
        std::uint64_t running = 0;
        std::size_t split = box.begin + 1;
        for (std::size_t k = box.begin; k + 1 < box.end; ++k) {
            running += histogram.count[bins[k]];
            split = k + 1;
            if (2 * running >= box.pixels)
                break;
        }
        boxes[best] = make_box(box.begin, split);
        boxes.push_back(make_box(split, box.end));
    }
    std::vector<Rgb> palette;
    for (const Box& box : boxes) {
        std::uint64_t s[3] = {0, 0, 0};
        for (std::size_t k = box.begin; k < box.end; ++k)
            for (int c = 0; c < 3; ++c)
                s[c] += histogram.sum[bins[k]][c];
        Rgb colour;
        for (int c = 0; c < 3; ++c)
            colour[c] = static_cast<std::uint8_t>((s[c] + box.pixels / 2) / box.pixels);
        palette.push_back(colour);
    }
    if (palette.empty())
        palette.push_back({0, 0, 0});
    return palette;
}

/// Standard 8 x 8 Bayer threshold matrix (values 0..63).
constexpr std::array<std::uint8_t, 64> bayer8 = {
    0,  32, 8,  40, 2,  34, 10, 42, 48, 16, 56, 24, 50, 18, 58, 26, 12, 44, 4,  36, 14, 46,
    6,  38, 60, 28, 52, 20, 62, 30, 54, 22, 3,  35, 11, 43, 1,  33, 9,  41, 51, 19, 59, 27,
    49, 17, 57, 25, 15, 47, 7,  39, 13, 45, 5,  37, 63, 31, 55, 23, 61, 29, 53, 21};

int write_to_vector(GifFileType* gif, const GifByteType* bytes, int length) {
    auto* out = static_cast<std::vector<std::uint8_t>*>(gif->UserData);
    out->insert(out->end(), bytes, bytes + length);
    return length;
}

}  // namespace

struct ReferenceGifWriter::State {
    bool loop = true;
    exporter::GifOptions options;
    std::vector<std::uint8_t> rgb;  // all frames, width * height * 3 bytes each
};

ReferenceGifWriter::ReferenceGifWriter(const fs::path& path, int width, int height, int fps,
                                       bool loop, const exporter::GifOptions& options)
    : FrameWriter(path, width, height, fps, 65535, 100, "GIF"), state_(std::make_unique<State>()) {
    state_->loop = loop;
    state_->options = options;
}

ReferenceGifWriter::~ReferenceGifWriter() = default;

void ReferenceGifWriter::add_frame(const Image& image) {
    State& s = *state_;
    const int c = image.channels;
    const std::size_t n = static_cast<std::size_t>(width()) * height();
    const std::size_t offset = s.rgb.size();
    s.rgb.resize(offset + n * 3);
    std::uint8_t* out = s.rgb.data() + offset;
    const std::uint8_t* in = image.pixels.data();
    if (c == 3) {
        std::memcpy(out, in, n * 3);
    } else {
        for (std::size_t i = 0; i < n; ++i, in += c, out += 3) {
            out[0] = in[0];
            out[1] = c == 1 ? in[0] : in[1];
            out[2] = c == 1 ? in[0] : in[2];
        }
    }
}

void ReferenceGifWriter::finish_file() {
    State& s = *state_;
    const std::size_t pixels_per_frame = static_cast<std::size_t>(width()) * height();
    const std::size_t total = pixels_per_frame * frame_count();

    // Palette from an even sample of all pixels.
    Histogram histogram;
    const std::size_t step =
        std::max<std::size_t>(1, total / std::max<std::size_t>(1, s.options.palette_sample_pixels));
    for (std::size_t i = 0; i < total; i += step) {
        const std::uint8_t* p = s.rgb.data() + i * 3;
        const int bin = bin_of(p[0], p[1], p[2]);
        ++histogram.count[bin];
        for (int c = 0; c < 3; ++c)
            histogram.sum[bin][c] += p[c];
    }
    const std::vector<Rgb> palette = median_cut(histogram, 256);

    // Nearest palette entry per histogram bin, filled on first use.
    std::vector<std::int16_t> nearest(bin_count, -1);
    const auto lookup = [&](int r, int g, int b) -> std::uint8_t {
        const int bin = bin_of(r, g, b);
        if (nearest[bin] < 0) {
            const int cr = (r & ~7) + 4, cg = (g & ~7) + 4, cb = (b & ~7) + 4;
            int best = 0, best_distance = 1 << 30;
            for (std::size_t k = 0; k < palette.size(); ++k) {
                const int dr = cr - palette[k][0], dg = cg - palette[k][1], db = cb - palette[k][2];
                const int distance = 2 * dr * dr + 4 * dg * dg + 3 * db * db;
                if (distance < best_distance) {
                    best_distance = distance;
                    best = static_cast<int>(k);
                }
            }
            nearest[bin] = static_cast<std::int16_t>(best);
        }
        return static_cast<std::uint8_t>(nearest[bin]);
    };
    std::array<int, 64> offset{};
    if (s.options.dither) {
        for (int k = 0; k < 64; ++k)
            offset[k] = static_cast<int>(
                std::lround(((bayer8[k] + 0.5) / 64.0 - 0.5) * s.options.dither_amplitude));
    }

    std::vector<std::uint8_t> bytes;
    bytes.reserve(total / 4);
    int error = 0;
    GifFileType* gif = EGifOpen(&bytes, write_to_vector, &error);
    if (!gif)
        fail(ErrorKind::output, "cannot write {}: {}", path().string(), GifErrorString(error));
    struct Closer {
        GifFileType*& gif;
        ~Closer() {
            if (gif) {
                int ignored = 0;
                EGifCloseFile(gif, &ignored);
            }
        }
    } closer{gif};
    const auto check = [&](int rc, const char* what) {
        if (rc == GIF_ERROR)
            fail(ErrorKind::output, "cannot write {}: {}: {}", path().string(), what,
                 GifErrorString(gif->Error));
    };

    GifColorType colours[256] = {};
    for (std::size_t k = 0; k < palette.size(); ++k)
        colours[k] = {palette[k][0], palette[k][1], palette[k][2]};
    ColorMapObject* map = GifMakeMapObject(256, colours);
    if (!map)
        fail(ErrorKind::output, "cannot write {}: out of memory", path().string());
    EGifSetGifVersion(gif, true);
    const int screen = EGifPutScreenDesc(gif, width(), height(), 8, 0, map);
    GifFreeMapObject(map);
    check(screen, "screen descriptor");
    if (s.loop) {
        const GifByteType loop_block[3] = {1, 0, 0};  // sub-block 1, loop count 0 = forever
        check(EGifPutExtensionLeader(gif, APPLICATION_EXT_FUNC_CODE), "loop extension");
        check(EGifPutExtensionBlock(gif, 11, "NETSCAPE2.0"), "loop extension");
        check(EGifPutExtensionBlock(gif, 3, loop_block), "loop extension");
        check(EGifPutExtensionTrailer(gif), "loop extension");
    }

    std::vector<std::uint8_t> indices(pixels_per_frame), previous(pixels_per_frame);
    for (int f = 0; f < frame_count(); ++f) {
        const std::uint8_t* frame = s.rgb.data() + pixels_per_frame * 3 * f;
        for (int y = 0; y < height(); ++y) {
            const int* row_offset = offset.data() + (y & 7) * 8;
            const std::uint8_t* p = frame + static_cast<std::size_t>(y) * width() * 3;
            std::uint8_t* out = indices.data() + static_cast<std::size_t>(y) * width();
            for (int x = 0; x < width(); ++x, p += 3) {
                const int d = row_offset[x & 7];
                out[x] = lookup(std::clamp(p[0] + d, 0, 255), std::clamp(p[1] + d, 0, 255),
                                std::clamp(p[2] + d, 0, 255));
            }
        }
        // The rectangle that changed since the previous frame (the whole first frame).
        int left = 0, top = 0, right = width() - 1, bottom = height() - 1;
        if (f > 0) {
            left = width();
            top = height();
            right = -1;
            bottom = -1;
            for (int y = 0; y < height(); ++y) {
                const std::uint8_t* a = indices.data() + static_cast<std::size_t>(y) * width();
                const std::uint8_t* b = previous.data() + static_cast<std::size_t>(y) * width();
                if (std::memcmp(a, b, width()) == 0)
                    continue;
                top = std::min(top, y);
                bottom = y;
                int x0 = 0, x1 = width() - 1;
                while (a[x0] == b[x0])
                    ++x0;
                while (a[x1] == b[x1])
                    --x1;
                left = std::min(left, x0);
                right = std::max(right, x1);
            }
            if (right < 0)
                left = top = right = bottom = 0;  // unchanged: one pixel keeps the delay
        }
        const int delay =
            static_cast<int>(std::lround(100.0 * (f + 1) / fps()) - std::lround(100.0 * f / fps()));
        GraphicsControlBlock control{};
        control.DisposalMode = DISPOSE_DO_NOT;
        control.UserInputFlag = false;
        control.DelayTime = delay;
        control.TransparentColor = NO_TRANSPARENT_COLOR;
        GifByteType extension[4];
        const std::size_t length = EGifGCBToExtension(&control, extension);
        check(EGifPutExtension(gif, GRAPHICS_EXT_FUNC_CODE, static_cast<int>(length), extension),
              "frame delay");
        const int w = right - left + 1, h = bottom - top + 1;
        check(EGifPutImageDesc(gif, left, top, w, h, false, nullptr), "image descriptor");
        for (int y = top; y <= bottom; ++y)
            check(
                EGifPutLine(gif, indices.data() + static_cast<std::size_t>(y) * width() + left, w),
                "pixels");
        std::swap(indices, previous);
    }
    const int rc = EGifCloseFile(gif, &error);
    gif = nullptr;
    if (rc == GIF_ERROR)
        fail(ErrorKind::output, "cannot write {}: {}", path().string(), GifErrorString(error));
    io::write_file_atomic(path(), bytes);
    s.rgb.clear();
    s.rgb.shrink_to_fit();
}

}  // namespace facetween::bench::reference
