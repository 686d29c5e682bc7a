#pragma once
// Looping GIF of the morph (OUT/morph.gif), written by our own encoder (src/export/gif*.cpp;
// giflib reads GIFs elsewhere, its encoder was the slow part here).
//
// Colour: one global palette of 255 colours for the whole animation, chosen by median cut over a
// histogram of (a sample of) the pixels of all frames and refined by k-means, so the palette does
// not flicker from frame to frame; pixels are mapped to it with 8 x 8 ordered (Bayer) dithering,
// which unlike error diffusion gives the same pattern wherever a frame does not change, so static
// parts stay still. The 256th entry is transparent: each frame after the first stores only the
// rectangle of pixels whose palette index changed, the others in it transparent (disposal "do not
// dispose": they show the frame before), which compresses to almost nothing. The frames' LZW
// streams are compressed in parallel.

#include <filesystem>
#include <memory>

#include "facetween/core/image.hpp"
#include "facetween/export/frame_writer.hpp"

namespace facetween::exporter {

struct GifOptions {
    /// Ordered dithering on (recommended for smooth shading) or plain nearest colour.
    bool dither = true;
    /// Peak-to-peak amplitude of the dither, in 8-bit levels, 0..255.
    int dither_amplitude = 12;
    /// At most about this many pixels (spread evenly over all frames, from a lattice of at most
    /// 16384 points a frame) go into the palette histogram; at least 1.
    int palette_sample_pixels = 1 << 20;
    /// Rounds of k-means that refine the median-cut palette (each entry moves to the mean of
    /// the colours nearest to it), 0..100; 0 keeps the median cut's colours.
    int palette_refine_steps = 4;

    /// Throws Error(usage) naming the field when one is out of its range.
    void validate() const;
};

/// Collects frames and writes them as a GIF89a animation at `fps` frames per second (delays are
/// in 1/100 s, rounded so that the total duration stays exact: 30 fps alternates 3 and 4).
/// With `loop` the file carries the NETSCAPE2.0 extension with loop count 0 (forever).
/// The palette needs every frame, so frames are kept in memory: add() dithers a frame and keeps
/// only the pixels that changed since the frame before (3 bytes each; the first frame whole)
/// and a sample of its colours for the palette. finish() makes the palette, maps the pixels to
/// it, compresses the frames on all cores (cv::parallel_for_, so --threads applies) and writes
/// the file atomically (temporary file + rename).
class GifWriter final : public FrameWriter {
public:
    /// Throws Error(internal) for width / height outside [1, 65535] or fps outside [1, 100],
    /// Error(usage) for options out of range (GifOptions::validate).
    GifWriter(const std::filesystem::path& path, int width, int height, int fps, bool loop = true,
              const GifOptions& options = {});
    ~GifWriter() override;

private:
    void add_frame(const Image& frame) override;
    void finish_file() override;

    struct State;
    std::unique_ptr<State> state_;
};

}  // namespace facetween::exporter
