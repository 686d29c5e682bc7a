#include "gif_palette.hpp"

#include <algorithm>
#include <numeric>

#include "facetween/core/error.hpp"

namespace facetween::exporter::detail {

namespace {

/// Bins of a histogram that hold pixels: the bin number, its weight and its mean colour.
struct Point {
    int bin;
    std::int64_t count;
    std::array<std::int64_t, 3> sum;
};

int coordinate(int bin, int axis) {
    return (bin >> (10 - 5 * axis)) & 31;
}

/// Median cut over `points` into at most `colours` boxes; the mean colour of each box.
std::vector<Rgb> median_cut(std::vector<Point>& points, int colours) {
    struct Box {
        std::size_t begin, end;
        std::int64_t pixels;
        int axis;   // longest side: 0 r, 1 g, 2 b
        int range;  // its length in bins
    };
    const auto make_box = [&](std::size_t begin, std::size_t end) {
        Box box{begin, end, 0, 0, 0};
        int lo[3] = {31, 31, 31}, hi[3] = {0, 0, 0};
        for (std::size_t k = begin; k < end; ++k) {
            box.pixels += points[k].count;
            for (int a = 0; a < 3; ++a) {
                lo[a] = std::min(lo[a], coordinate(points[k].bin, a));
                hi[a] = std::max(hi[a], coordinate(points[k].bin, a));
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
    if (!points.empty())
        boxes.push_back(make_box(0, points.size()));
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
        std::sort(points.begin() + box.begin, points.begin() + box.end,
                  [&](const Point& a, const Point& b) {
                      return coordinate(a.bin, box.axis) < coordinate(b.bin, box.axis);
                  });
        std::int64_t running = 0;
        std::size_t split = box.begin + 1;
        for (std::size_t k = box.begin; k + 1 < box.end; ++k) {
            running += points[k].count;
            split = k + 1;
            if (2 * running >= box.pixels)
                break;
        }
        boxes[best] = make_box(box.begin, split);
        boxes.push_back(make_box(split, box.end));
    }
    std::vector<Rgb> palette;
    for (const Box& box : boxes) {
        std::int64_t s[3] = {0, 0, 0};
        for (std::size_t k = box.begin; k < box.end; ++k)
            for (int c = 0; c < 3; ++c)
                s[c] += points[k].sum[c];
        Rgb colour;
        for (int c = 0; c < 3; ++c)
            colour[c] = static_cast<std::uint8_t>((s[c] + box.pixels / 2) / box.pixels);
        palette.push_back(colour);
    }
    return palette;
}

/// Lloyd steps over the points: each entry moves to the weighted mean of the points nearest to
/// it (an entry that no point chose stays where it is).
void refine(std::vector<Rgb>& palette, const std::vector<Point>& points, int steps) {
    std::vector<std::array<int, 3>> mean(points.size());
    for (std::size_t k = 0; k < points.size(); ++k)
        for (int c = 0; c < 3; ++c)
            mean[k][c] =
                static_cast<int>((2 * points[k].sum[c] + points[k].count / 2) / points[k].count);
    for (int step = 0; step < steps; ++step) {
        const SortedPalette sorted(palette);
        std::vector<std::array<std::int64_t, 4>> total(palette.size(), {0, 0, 0, 0});
        for (std::size_t k = 0; k < points.size(); ++k) {
            auto& t = total[sorted.nearest(mean[k])];
            for (int c = 0; c < 3; ++c)
                t[c] += points[k].sum[c];
            t[3] += points[k].count;
        }
        bool moved = false;
        for (std::size_t e = 0; e < palette.size(); ++e) {
            if (total[e][3] == 0)
                continue;
            for (int c = 0; c < 3; ++c) {
                const auto v =
                    static_cast<std::uint8_t>((total[e][c] + total[e][3] / 2) / total[e][3]);
                moved = moved || v != palette[e][c];
                palette[e][c] = v;
            }
        }
        if (!moved)
            break;
    }
}

}  // namespace

std::vector<Rgb> make_palette(const ColourHistogram& histogram, int colours, int refine_steps) {
    std::vector<Point> points;
    const auto& bins = histogram.bins_data();
    for (int i = 0; i < ColourHistogram::bins; ++i)
        if (bins[i].count > 0)
            points.push_back({i, bins[i].count, bins[i].sum});
    if (points.empty())
        return {Rgb{0, 0, 0}};
    std::vector<Rgb> palette = median_cut(points, colours);
    refine(palette, points, refine_steps);
    return palette;
}

SortedPalette::SortedPalette(const std::vector<Rgb>& palette) {
    std::vector<std::uint8_t> order(palette.size());
    std::iota(order.begin(), order.end(), std::uint8_t{0});
    std::stable_sort(order.begin(), order.end(),
                     [&](std::uint8_t a, std::uint8_t b) { return palette[a][1] < palette[b][1]; });
    for (const std::uint8_t k : order) {
        colour_.push_back({2 * palette[k][0], 2 * palette[k][1], 2 * palette[k][2]});
        index_.push_back(k);
    }
}

std::uint8_t SortedPalette::nearest(const std::array<int, 3>& target) const {
    const auto n = static_cast<int>(colour_.size());
    const auto start = static_cast<int>(
        std::lower_bound(colour_.begin(), colour_.end(), target[1],
                         [](const std::array<int, 3>& c, int g) { return c[1] < g; }) -
        colour_.begin());
    int best = 0, best_distance = 1 << 30;
    const auto test = [&](int k) {
        const int dr = colour_[k][0] - target[0], dg = colour_[k][1] - target[1],
                  db = colour_[k][2] - target[2];
        const int distance = dr * dr + dg * dg + db * db;
        if (distance < best_distance || (distance == best_distance && k < best)) {
            best_distance = distance;
            best = k;
        }
    };
    for (int k = start; k < n; ++k) {
        const int dg = colour_[k][1] - target[1];
        if (dg * dg > best_distance)
            break;
        test(k);
    }
    for (int k = start - 1; k >= 0; --k) {
        const int dg = target[1] - colour_[k][1];
        if (dg * dg > best_distance)
            break;
        test(k);
    }
    return index_[best];
}

NearestColour::NearestColour(const std::vector<Rgb>& palette)
    : sorted_(palette), table_(std::make_unique<std::atomic<std::uint8_t>[]>(1 << 18)) {
    if (palette.size() > 255)
        fail(ErrorKind::internal, "NearestColour: {} colours (at most 255)", palette.size());
    for (int cell = 0; cell < (1 << 18); ++cell)
        table_[cell].store(unknown, std::memory_order_relaxed);
    for (int c = 0; c < 3; ++c)
        for (std::uint32_t v = 0; v < 64; ++v)
            brick_[c][v] = (v >> 2) << (14 - 4 * c) | (v & 3) << (4 - 2 * c);
}

void NearestColour::map(const std::uint8_t* cells, std::size_t count, std::uint8_t* indices) const {
    // Locals, which the compiler keeps in registers although `indices` could alias anything.
    const std::uint32_t *r = brick_[0].data(), *g = brick_[1].data(), *b = brick_[2].data();
    const std::atomic<std::uint8_t>* table = table_.get();
    for (std::size_t k = 0; k < count; ++k, cells += 3) {
        const std::uint32_t at = r[cells[0]] | g[cells[1]] | b[cells[2]];
        const std::uint8_t known = table[at].load(std::memory_order_relaxed);
        indices[k] = known != unknown ? known : fill(at, cells);
    }
}

std::uint8_t NearestColour::fill(std::uint32_t at, const std::uint8_t* cell) const {
    // The cell's centre, doubled: 2 x (4 c + 1.5).
    const std::uint8_t index = sorted_.nearest({8 * cell[0] + 3, 8 * cell[1] + 3, 8 * cell[2] + 3});
    table_[at].store(index, std::memory_order_relaxed);
    return index;
}

}  // namespace facetween::exporter::detail
