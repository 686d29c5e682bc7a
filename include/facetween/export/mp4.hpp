#pragma once
// H.264 video of the morph (OUT/morph.mp4), through the FFmpeg libraries (libavformat +
// libavcodec with libx264, libswscale for RGB -> YUV 4:2:0).

#include <filesystem>
#include <memory>
#include <string>

#include "facetween/core/image.hpp"
#include "facetween/export/frame_writer.hpp"

namespace facetween::exporter {

struct Mp4Options {
    /// x264 speed preset: "ultrafast" ... "veryslow". "veryfast" keeps 60 frames at 512 x 512
    /// well under the job's time budget (see docs/BENCHMARKS.md).
    std::string preset = "veryfast";
    /// x264 constant rate factor: 0 lossless, 18 visually lossless, 23 x264's default.
    int crf = 20;
    /// Encoder threads; 0 lets x264 choose (one and a half per core). One by default: the job's
    /// renderer keeps the cores busy and the encoder (about 0.1 s of CPU for 60 frames at
    /// 1024 x 512) runs beside it, while each frame thread of x264's holds frames of its own
    /// (18 MB more at 1024 x 512 with x264's choice on two cores; docs/BENCHMARKS.md).
    int threads = 1;
};

/// Writes an MP4 file of H.264 video, yuv420p (BT.601, limited range, as players expect), at
/// `fps` frames per second; frame k is shown at k / fps seconds. Frames are encoded as they are
/// added, into a temporary file beside `path` (`.NAME.tmp-XXXX`); finish() flushes the encoder,
/// writes the index (moov atom first, for streaming) and renames the file to `path`.
/// Destroying the writer without a successful finish() removes the temporary file, so a failed
/// job never leaves a half-written video.
/// Odd width / height: H.264 4:2:0 needs even sizes, so the frames are padded to the next even
/// size by repeating their last column / row.
class Mp4Writer final : public FrameWriter {
public:
    /// Opens the encoder and the temporary file. Throws Error(internal) for width / height
    /// outside [1, 16384] or fps outside [1, 240]; Error(output) naming `path` when the file
    /// cannot be created or FFmpeg has no H.264 encoder.
    Mp4Writer(const std::filesystem::path& path, int width, int height, int fps,
              const Mp4Options& options = {});
    ~Mp4Writer() override;

private:
    void add_frame(const Image& frame) override;
    void finish_file() override;

    struct State;
    std::unique_ptr<State> state_;
};

}  // namespace facetween::exporter
