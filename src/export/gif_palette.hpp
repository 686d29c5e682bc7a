#pragma once
// The colours of exporter::GifWriter (private to the export module): the histogram of the
// animation's colours, the palette made from it, and the nearest palette entry of a colour.

#include <array>
#include <atomic>
#include <cstdint>
#include <memory>
#include <vector>

namespace facetween::exporter::detail {

using Rgb = std::array<std::uint8_t, 3>;

/// Colours counted in 32 x 32 x 32 bins (5 bits per channel), with the sum of the colours of
/// each bin so that a bin stands for its mean colour. Counts are weights: a pixel that stays
/// the same for k frames is added once with weight k.
class ColourHistogram {
public:
    static constexpr int bins = 1 << 15;
    struct Bin {
        std::int64_t count = 0;
        std::array<std::int64_t, 3> sum{};
    };
    /// Adds `weight` pixels of colour `rgb` (a negative weight takes them out again).
    void add(const std::uint8_t* rgb, std::int64_t weight) {
        Bin& b = bins_[(rgb[0] >> 3) << 10 | (rgb[1] >> 3) << 5 | rgb[2] >> 3];
        b.count += weight;
        for (int c = 0; c < 3; ++c)
            b.sum[c] += weight * rgb[c];
    }
    const std::vector<Bin>& bins_data() const noexcept { return bins_; }

private:
    std::vector<Bin> bins_ = std::vector<Bin>(bins);
};

/// At most `colours` (1..256) entries for the histogram's colours: median cut (Heckbert 1982;
/// the box with the most pixels times its longest side is split at the pixel-weighted median of
/// that side), then `refine_steps` rounds of k-means (Lloyd) over the bins' mean colours, which
/// move each entry to the mean of the pixels nearest to it (squared RGB distance, the error
/// that PSNR counts). One black entry for an empty histogram.
std::vector<Rgb> make_palette(const ColourHistogram& histogram, int colours, int refine_steps);

/// The palette sorted by green, in doubled coordinates (so that the centre of a table cell is a
/// whole number), with the nearest-entry search that the k-means and NearestColour share.
class SortedPalette {
public:
    explicit SortedPalette(const std::vector<Rgb>& palette);
    /// The palette index nearest to `target` (doubled coordinates: 2 x r, 2 x g, 2 x b) in
    /// squared RGB distance, searched from the entry of the nearest green outwards until the
    /// green difference alone is too large (a few tests rather than one per entry); ties go to
    /// the entry first in green order.
    std::uint8_t nearest(const std::array<int, 3>& target) const;

private:
    std::vector<std::array<int, 3>> colour_;  // 2 x the entry, in green order
    std::vector<std::uint8_t> index_;         // its index in the palette
};

/// The nearest entry (squared RGB distance) of a palette of at most 255 colours, looked up in a
/// 64 x 64 x 64 table (6 bits per channel; the cell's centre stands for its colours, 256 kB)
/// filled on first use. The table is stored in bricks of 4 x 4 x 4 cells, one cache line each,
/// so that the similar colours of neighbouring pixels share lines. May be used from several
/// threads at once: a cell is a relaxed atomic, and two threads that fill the same cell write
/// the same value.
class NearestColour {
public:
    /// Error(internal) for more than 255 colours (index 255 marks an empty cell).
    explicit NearestColour(const std::vector<Rgb>& palette);
    /// The entries nearest to the centres of `count` cells (3 bytes each: r, g, b in 6 bits, a
    /// colour's channels >> 2) into `indices`.
    void map(const std::uint8_t* cells, std::size_t count, std::uint8_t* indices) const;

private:
    static constexpr std::uint8_t unknown = 255;
    std::uint8_t fill(std::uint32_t at, const std::uint8_t* cell) const;
    // Per channel and 6-bit value, its bits of the table position: the brick (4 bits of each
    // channel) above the cell in the brick (2 bits of each).
    std::array<std::array<std::uint32_t, 64>, 3> brick_;
    SortedPalette sorted_;
    std::unique_ptr<std::atomic<std::uint8_t>[]> table_;  // cell -> index
};

}  // namespace facetween::exporter::detail
