#include "facetween/export/gif.hpp"

#include <opencv2/core/utility.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <exception>
#include <mutex>
#include <numeric>
#include <vector>

#include "facetween/core/error.hpp"
#include "facetween/io/files.hpp"
#include "gif_lzw.hpp"
#include "gif_palette.hpp"

namespace facetween::exporter {
namespace fs = std::filesystem;
using detail::Rgb;

namespace {

/// Changes are found in blocks of this many pixels (three 16-byte vectors of cells).
constexpr int block = 16;

/// Pixels [x0, x1) of row y changed since the frame before; their cells are at `offset` (in
/// pixels) of the frame's cells.
struct Span {
    int y, x0, x1;
    std::size_t offset;
};

/// One frame as the pixels that changed since the one before (every pixel for the first). A
/// pixel is its dithered colour in 6 bits per channel (a cell of detail::NearestColour's
/// table), 3 bytes, so that a change too small to reach another cell is no change.
struct Delta {
    /// A point of the palette's sample lattice that took a new colour.
    struct Sample {
        std::uint32_t point;  // its number: the pixel (y * width + x) / lattice step
        Rgb rgb;
    };
    std::vector<Sample> samples;
    std::vector<Span> spans;
    std::vector<std::uint8_t> cells;    // the spans' pixels, 3 bytes each, span after span
    std::vector<std::uint8_t> indices;  // finish(): their palette indices, transparent if unchanged
};

/// A channel of a pixel in its cell: the 8-bit value plus the dither, clamped, in 6 bits.
std::uint8_t cell_of(std::uint8_t value, std::int8_t dither) {
    return static_cast<std::uint8_t>(std::clamp(value + dither, 0, 255) >> 2);
}

/// The cells of `n` pixels of RGB into `cells`; whether they differ from `previous`. A
/// fixed-size loop, which the compiler vectorises.
template <int n>
bool dither_block(const std::uint8_t* rgb, const std::int8_t* dither, const std::uint8_t* previous,
                  std::uint8_t* cells) {
    std::uint8_t diff = 0;
    for (int i = 0; i < 3 * n; ++i) {
        cells[i] = cell_of(rgb[i], dither[i]);
        diff |= static_cast<std::uint8_t>(cells[i] ^ previous[i]);
    }
    return diff != 0;
}

bool same_pixel(const std::uint8_t* a, const std::uint8_t* b) {
    return a[0] == b[0] && a[1] == b[1] && a[2] == b[2];
}

/// Row y of a frame after the first: its cells into `cells`, which holds the row of the frame
/// before, and the spans that changed appended to `spans` (runs of changed blocks, trimmed to
/// their first and last changed pixel; offsets count on from `offset`). Only changed blocks
/// are written.
void dither_row(const std::uint8_t* rgb, const std::int8_t* dither, int y, int width,
                std::uint8_t* cells, std::vector<Span>& spans, std::size_t& offset) {
    int x0 = -1;   // the start of the run of changed pixels, < 0 for none
    int last = 0;  // the last changed block of the run
    std::uint8_t block_cells[3 * block], last_before[3 * block];  // new cells; last's old ones
    const auto close_run = [&] {
        int x1 = std::min(last + block, width);
        while (same_pixel(cells + 3 * (x1 - 1), last_before + 3 * (x1 - 1 - last)))
            --x1;
        spans.push_back({y, x0, x1, offset});
        offset += static_cast<std::size_t>(x1 - x0);
        x0 = -1;
    };
    for (int x = 0; x < width;) {
        const int n = std::min(block, width - x);
        const std::size_t i = 3 * static_cast<std::size_t>(x);
        const bool changed = n == block
                                 ? dither_block<block>(rgb + i, dither + i, cells + i, block_cells)
                                 : dither_block<1>(rgb + i, dither + i, cells + i, block_cells);
        if (changed) {
            if (x0 < 0) {
                x0 = x;
                while (same_pixel(block_cells + 3 * (x0 - x), cells + 3 * x0))
                    ++x0;
            }
            last = x;
            if (n == block) {  // fixed sizes: a few vector moves
                std::memcpy(last_before, cells + i, sizeof last_before);
                std::memcpy(cells + i, block_cells, sizeof block_cells);
            } else {
                std::memcpy(last_before, cells + i, 3 * static_cast<std::size_t>(n));
                std::memcpy(cells + i, block_cells, 3 * static_cast<std::size_t>(n));
            }
        } else if (x0 >= 0) {
            close_run();
        }
        x += n;
    }
    if (x0 >= 0)
        close_run();
}

/// Runs fn(i) for i in [0, count) on all cores (cv::parallel_for_, so --threads applies); the
/// first exception comes out here.
template <typename Fn>
void parallel_for(int count, Fn&& fn) {
    std::exception_ptr error;
    std::mutex mutex;
    cv::parallel_for_(cv::Range(0, count), [&](const cv::Range& range) {
        try {
            for (int i = range.start; i < range.end; ++i)
                fn(i);
        } catch (...) {
            const std::lock_guard lock(mutex);
            if (!error)
                error = std::current_exception();
        }
    });
    if (error)
        std::rethrow_exception(error);
}

/// A rectangle of the frame, right and bottom exclusive; empty when right <= left.
struct Rect {
    int left = 0, top = 0, right = 0, bottom = 0;
    bool empty() const noexcept { return right <= left || bottom <= top; }
    void add(const Rect& r) {
        if (r.empty())
            return;
        if (empty()) {
            *this = r;
            return;
        }
        left = std::min(left, r.left), right = std::max(right, r.right);
        top = std::min(top, r.top), bottom = std::max(bottom, r.bottom);
    }
};

}  // namespace

void GifOptions::validate() const {
    if (dither_amplitude < 0 || dither_amplitude > 255)
        fail(ErrorKind::usage, "gif dither_amplitude {}: expected 0..255", dither_amplitude);
    if (palette_sample_pixels < 1)
        fail(ErrorKind::usage, "gif palette_sample_pixels {}: expected at least 1",
             palette_sample_pixels);
    if (palette_refine_steps < 0 || palette_refine_steps > 100)
        fail(ErrorKind::usage, "gif palette_refine_steps {}: expected 0..100",
             palette_refine_steps);
}

struct GifWriter::State {
    bool loop = true;
    GifOptions options;
    std::array<std::vector<std::int8_t>, 8> dither;  // per row y % 8: the offset of each byte
    std::vector<std::uint8_t> previous;              // the last frame's cells
    std::vector<std::uint8_t> rgb;                   // a grey or RGBA frame as RGB
    // The palette's samples: every lattice_step-th pixel (a step coprime to the width, so that
    // the lattice runs diagonally; at most 16384 points a frame, of which finish() takes every
    // k-th), with its colour in the last frame.
    std::size_t lattice_step = 1;
    std::vector<Rgb> lattice;
    std::vector<Delta> frames;
};

namespace {

/// The smallest step >= `step` that is coprime to `width`.
std::size_t coprime_step(std::size_t step, int width) {
    step = std::max<std::size_t>(step, 1);
    while (step > 1 && std::gcd(step, static_cast<std::size_t>(width)) != 1)
        ++step;
    return step;
}

}  // namespace

GifWriter::GifWriter(const fs::path& path, int width, int height, int fps, bool loop,
                     const GifOptions& options)
    : FrameWriter(path, width, height, fps, 65535, 100, "GIF"), state_(std::make_unique<State>()) {
    options.validate();
    State& s = *state_;
    s.loop = loop;
    s.options = options;
    // 8 x 8 ordered (Bayer) dither, the same offset for the three channels of a pixel.
    static constexpr std::array<std::uint8_t, 64> bayer8 = {
        0,  32, 8,  40, 2,  34, 10, 42, 48, 16, 56, 24, 50, 18, 58, 26, 12, 44, 4,  36, 14, 46,
        6,  38, 60, 28, 52, 20, 62, 30, 54, 22, 3,  35, 11, 43, 1,  33, 9,  41, 51, 19, 59, 27,
        49, 17, 57, 25, 15, 47, 7,  39, 13, 45, 5,  37, 63, 31, 55, 23, 61, 29, 53, 21};
    const std::size_t pixels = static_cast<std::size_t>(width) * height;
    s.lattice_step = coprime_step((pixels + 16383) / 16384, width);
    s.lattice.resize((pixels + s.lattice_step - 1) / s.lattice_step);
    const int amplitude = options.dither ? options.dither_amplitude : 0;
    for (int phase = 0; phase < 8; ++phase) {
        std::vector<std::int8_t>& row = s.dither[phase];
        row.resize(3 * static_cast<std::size_t>(width));
        for (int x = 0; x < width; ++x) {
            const int k = phase * 8 + (x & 7);
            const auto d =
                static_cast<std::int8_t>(std::lround(((bayer8[k] + 0.5) / 64.0 - 0.5) * amplitude));
            row[3 * x] = row[3 * x + 1] = row[3 * x + 2] = d;
        }
    }
}

GifWriter::~GifWriter() = default;

void GifWriter::add_frame(const Image& image) {
    State& s = *state_;
    const int w = width(), h = height(), c = image.channels;
    const std::size_t row_bytes = 3 * static_cast<std::size_t>(w);
    const std::uint8_t* rgb = image.pixels.data();
    if (c != 3) {
        s.rgb.resize(row_bytes * h);
        const std::uint8_t* in = image.pixels.data();
        for (std::size_t i = 0; i < s.rgb.size(); i += 3, in += c) {
            s.rgb[i] = in[0];
            s.rgb[i + 1] = in[c == 1 ? 0 : 1];
            s.rgb[i + 2] = in[c == 1 ? 0 : 2];
        }
        rgb = s.rgb.data();
    }
    Delta& delta = s.frames.emplace_back();
    const bool first = s.previous.empty();
    delta.samples.reserve(s.lattice.size() / (first ? 1 : 4));
    for (std::size_t k = 0; k < s.lattice.size(); ++k) {
        const std::uint8_t* p = rgb + 3 * k * s.lattice_step;
        Rgb& was = s.lattice[k];
        if (first || was[0] != p[0] || was[1] != p[1] || was[2] != p[2]) {
            was = {p[0], p[1], p[2]};
            delta.samples.push_back({static_cast<std::uint32_t>(k), was});
        }
    }
    if (first) {
        s.previous.resize(row_bytes * h);
        for (int y = 0; y < h; ++y) {
            const std::uint8_t* in = rgb + row_bytes * y;
            const std::int8_t* dither = s.dither[y & 7].data();
            std::uint8_t* cells = s.previous.data() + row_bytes * y;
            for (std::size_t i = 0; i < row_bytes; ++i)
                cells[i] = cell_of(in[i], dither[i]);
            delta.spans.push_back({y, 0, w, static_cast<std::size_t>(y) * w});
        }
        delta.cells = s.previous;
        return;
    }
    std::size_t pixels = 0;
    for (int y = 0; y < h; ++y)
        dither_row(rgb + row_bytes * y, s.dither[y & 7].data(), y, w,
                   s.previous.data() + row_bytes * y, delta.spans, pixels);
    delta.cells.resize(3 * pixels);
    for (const Span& span : delta.spans)
        std::memcpy(delta.cells.data() + 3 * span.offset,
                    s.previous.data() + row_bytes * span.y + 3 * std::size_t(span.x0),
                    3 * static_cast<std::size_t>(span.x1 - span.x0));
}

namespace {

/// The palette of every frame's pixels: a histogram of every k-th point of the sample lattice,
/// k as small as keeps the points of all frames within options.palette_sample_pixels (and the
/// step coprime to the width), each point counted for as many frames as it keeps its colour.
std::vector<Rgb> animation_palette(const std::vector<Delta>& frames, std::size_t lattice_points,
                                   std::size_t lattice_step, int width, const GifOptions& options,
                                   int colours) {
    const auto n = static_cast<std::int64_t>(frames.size());
    const auto cap = static_cast<std::size_t>(options.palette_sample_pixels);
    std::size_t k = std::max<std::size_t>(1, (lattice_points * frames.size() + cap - 1) / cap);
    while (k > 1 && std::gcd(k * lattice_step, static_cast<std::size_t>(width)) != 1)
        ++k;
    detail::ColourHistogram histogram;
    std::vector<Rgb> now((lattice_points + k - 1) / k);  // each point's colour in frame f
    for (std::int64_t f = 0; f < n; ++f) {
        for (const Delta::Sample& sample : frames[f].samples) {
            if (sample.point % k != 0)
                continue;
            Rgb& was = now[sample.point / k];
            if (f > 0)
                histogram.add(was.data(), -(n - f));
            histogram.add(sample.rgb.data(), n - f);
            was = sample.rgb;
        }
    }
    return detail::make_palette(histogram, colours, options.palette_refine_steps);
}

/// `indices` (n of them) made `transparent` where they equal `shown`, and `shown` set to them.
void mark_unchanged(std::uint8_t* indices, std::uint8_t* shown, int n, std::uint8_t transparent) {
    for (int k = 0; k < n; ++k) {
        const std::uint8_t index = indices[k];
        const auto same = static_cast<std::uint8_t>(-(index == shown[k]));
        shown[k] = index;
        indices[k] = static_cast<std::uint8_t>((transparent & same) | (index & ~same));
    }
}

/// Maps every frame's cells to palette indices, the index `transparent` where a pixel's index
/// is the one shown already, and lets each frame's cells go once mapped; returns each frame's
/// rectangle of changed indices. Frame after frame, bands of rows in parallel.
std::vector<Rect> map_to_palette(std::vector<Delta>& frames, int width, int height,
                                 const std::vector<Rgb>& palette, std::uint8_t transparent) {
    const detail::NearestColour nearest(palette);
    const int bands = std::clamp(height / 16, 1, 64);
    std::vector<Rect> rects(frames.size()), band_rects(bands);
    std::vector<std::uint8_t> shown(static_cast<std::size_t>(width) * height);
    for (std::size_t f = 0; f < frames.size(); ++f) {
        Delta& delta = frames[f];
        delta.indices.resize(delta.cells.size() / 3);
        std::fill(band_rects.begin(), band_rects.end(), Rect{});
        parallel_for(bands, [&](int band) {
            const int y0 = height * band / bands, y1 = height * (band + 1) / bands;
            auto span = std::lower_bound(delta.spans.begin(), delta.spans.end(), y0,
                                         [](const Span& s, int y) { return s.y < y; });
            for (; span != delta.spans.end() && span->y < y1; ++span) {
                const int x0 = span->x0, n = span->x1 - x0;
                std::uint8_t* out = delta.indices.data() + span->offset;
                nearest.map(delta.cells.data() + 3 * span->offset, static_cast<std::size_t>(n),
                            out);
                std::uint8_t* now = shown.data() + static_cast<std::size_t>(span->y) * width + x0;
                if (f == 0) {
                    std::memcpy(now, out, static_cast<std::size_t>(n));
                    band_rects[band].add({x0, span->y, span->x1, span->y + 1});
                    continue;
                }
                mark_unchanged(out, now, n, transparent);
                int k0 = 0, k1 = n;  // the changed pixels' extent
                while (k0 < k1 && out[k0] == transparent)
                    ++k0;
                while (k1 > k0 && out[k1 - 1] == transparent)
                    --k1;
                if (k1 > k0)
                    band_rects[band].add({x0 + k0, span->y, x0 + k1, span->y + 1});
            }
        });
        for (const Rect& rect : band_rects)
            rects[f].add(rect);
        delta.cells = {};
    }
    return rects;
}

/// The LZW data of `rect` of a frame: its spans' indices, transparent everywhere else.
std::vector<std::uint8_t> compress_frame(const Delta& delta, const Rect& rect, int code_size,
                                         std::uint8_t transparent) {
    detail::LzwEncoder lzw(code_size);
    auto span = std::lower_bound(delta.spans.begin(), delta.spans.end(), rect.top,
                                 [](const Span& s, int y) { return s.y < y; });
    for (int y = rect.top; y < rect.bottom; ++y) {
        int x = rect.left;  // pixels before x are done
        for (; span != delta.spans.end() && span->y == y; ++span) {
            const int x0 = std::max(span->x0, x), x1 = std::min(span->x1, rect.right);
            if (x1 <= x0)
                continue;
            lzw.put_run(transparent, static_cast<std::size_t>(x0 - x));
            lzw.put(delta.indices.data() + span->offset + (x0 - span->x0),
                    static_cast<std::size_t>(x1 - x0));
            x = x1;
        }
        lzw.put_run(transparent, static_cast<std::size_t>(rect.right - x));
    }
    std::vector<std::uint8_t> data;
    lzw.finish(data);
    return data;
}

void put_u16(std::vector<std::uint8_t>& out, int value) {
    out.push_back(static_cast<std::uint8_t>(value & 0xFF));
    out.push_back(static_cast<std::uint8_t>(value >> 8));
}

/// The file's start: signature, screen, the global colour table (2^table_bits entries), the
/// NETSCAPE2.0 loop extension (loop forever) when `loop`.
void put_header(std::vector<std::uint8_t>& bytes, int width, int height,
                const std::vector<Rgb>& palette, int table_bits, bool loop) {
    const char* signature = "GIF89a";
    bytes.insert(bytes.end(), signature, signature + 6);
    put_u16(bytes, width);
    put_u16(bytes, height);
    // Global colour table, 8 bits of colour resolution; background index 0, no aspect ratio.
    bytes.push_back(static_cast<std::uint8_t>(0x80 | 0x70 | (table_bits - 1)));
    bytes.push_back(0);
    bytes.push_back(0);
    for (int k = 0; k < (1 << table_bits); ++k) {
        const Rgb colour = k < static_cast<int>(palette.size()) ? palette[k] : Rgb{0, 0, 0};
        bytes.insert(bytes.end(), colour.begin(), colour.end());
    }
    if (loop) {
        const std::uint8_t loop_block[] = {0x21, 0xFF, 11,  'N', 'E', 'T', 'S', 'C', 'A', 'P',
                                           'E',  '2',  '.', '0', 3,   1,   0,   0,   0};
        bytes.insert(bytes.end(), std::begin(loop_block), std::end(loop_block));
    }
}

/// One frame: graphic control (delay in 1/100 s, disposal 1: the frame stays in place for the
/// next, the transparent index unless negative), image descriptor, LZW data.
void put_frame(std::vector<std::uint8_t>& bytes, const Rect& r, int delay, int transparent,
               int code_size, const std::vector<std::uint8_t>& data) {
    bytes.insert(bytes.end(), {0x21, 0xF9, 4});
    bytes.push_back(static_cast<std::uint8_t>(1 << 2 | (transparent >= 0 ? 1 : 0)));
    put_u16(bytes, delay);
    bytes.push_back(static_cast<std::uint8_t>(std::max(transparent, 0)));
    bytes.push_back(0);
    bytes.push_back(0x2C);
    put_u16(bytes, r.left);
    put_u16(bytes, r.top);
    put_u16(bytes, r.right - r.left);
    put_u16(bytes, r.bottom - r.top);
    bytes.push_back(0);  // no local colour table, not interlaced
    bytes.push_back(static_cast<std::uint8_t>(code_size));
    bytes.insert(bytes.end(), data.begin(), data.end());
}

}  // namespace

void GifWriter::finish_file() {
    State& s = *state_;
    const int w = width(), h = height(), n = frame_count();
    // 255 colours: the last entry of the table is the transparent index of the frames after
    // the first, which leave the pixels they do not change as they were.
    const std::vector<Rgb> palette =
        animation_palette(s.frames, s.lattice.size(), s.lattice_step, w, s.options, 255);
    // The samples have served the palette, the last frame's cells the differencing.
    for (Delta& delta : s.frames)
        delta.samples = {};
    s.previous = {};
    const auto transparent = static_cast<std::uint8_t>(palette.size());
    int table_bits = 1;
    while ((1 << table_bits) < static_cast<int>(palette.size()) + 1)
        ++table_bits;
    const int code_size = std::max(2, table_bits);
    const std::vector<Rect> rects = map_to_palette(s.frames, w, h, palette, transparent);

    // Each frame's changed rectangle, compressed; an unchanged frame is one transparent pixel,
    // which keeps its delay.
    std::vector<std::vector<std::uint8_t>> data(n);
    std::vector<Rect> stored(n);
    parallel_for(n, [&](int f) {
        stored[f] = rects[f].empty() ? Rect{0, 0, 1, 1} : rects[f];
        data[f] = compress_frame(s.frames[f], stored[f], code_size, transparent);
    });
    s.frames = {};

    std::size_t total = 1024;
    for (const auto& d : data)
        total += d.size() + 32;
    std::vector<std::uint8_t> bytes;
    bytes.reserve(total);
    put_header(bytes, w, h, palette, table_bits, s.loop);
    for (int f = 0; f < n; ++f) {
        // Delays in 1/100 s, rounded so that the total stays exact (30 fps: 3, 3, 4, ...).
        const int delay =
            static_cast<int>(std::lround(100.0 * (f + 1) / fps()) - std::lround(100.0 * f / fps()));
        put_frame(bytes, stored[f], delay, f > 0 ? transparent : -1, code_size, data[f]);
        data[f] = {};
    }
    bytes.push_back(0x3B);
    io::write_file_atomic(path(), bytes);
}

}  // namespace facetween::exporter
