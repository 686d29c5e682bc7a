#pragma once
// Looping GIF of the morph (OUT/morph.gif), through giflib.
//
// Colour: one global 256-colour palette for the whole animation, chosen by median cut over a
// histogram of (a sample of) the pixels of all frames, so the palette does not flicker from frame
// to frame; pixels are mapped to it with 8 x 8 ordered (Bayer) dithering, which unlike
// error diffusion gives the same pattern wherever a frame does not change, so static parts stay
// still and compress well. Each frame after the first stores only the rectangle that changed.

#include <filesystem>
#include <memory>

#include "facetween/core/image.hpp"
#include "facetween/export/frame_writer.hpp"

namespace facetween::exporter {

struct GifOptions {
    /// Ordered dithering on (recommended for smooth shading) or plain nearest colour.
    bool dither = true;
    /// Peak-to-peak amplitude of the dither, in 8-bit levels.
    int dither_amplitude = 12;
    /// At most this many pixels (spread evenly over all frames) go into the palette histogram.
    int palette_sample_pixels = 1 << 20;
};

/// Collects frames and writes them as a GIF89a animation at `fps` frames per second (delays are
/// in 1/100 s, rounded so that the total duration stays exact: 30 fps alternates 3 and 4).
/// With `loop` the file carries the NETSCAPE2.0 extension with loop count 0 (forever).
/// The palette needs every frame, so frames are kept in memory (RGB, width x height x 3 bytes
/// each) and everything is written by finish() (palette, encoding, the file), atomically
/// (temporary file + rename): finish() is the slow call, run it beside the MP4 encoder.
class GifWriter final : public FrameWriter {
public:
    /// Throws Error(internal) for width / height outside [1, 65535] or fps outside [1, 100].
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
