#pragma once
// THE BASELINE OF bench/gif_bench.cpp: the GIF encoder as it was before issue 21 (the old
// src/export/gif.cpp), kept beside the benchmark only, never built into the library.

#include <filesystem>
#include <memory>

#include "facetween/export/frame_writer.hpp"
#include "facetween/export/gif.hpp"

namespace facetween::bench::reference {

/// The old exporter::GifWriter: one median-cut palette, 8 x 8 ordered dither, the changed
/// rectangle of each frame without transparency, giflib's LZW; everything in finish().
class ReferenceGifWriter final : public exporter::FrameWriter {
public:
    ReferenceGifWriter(const std::filesystem::path& path, int width, int height, int fps,
                       bool loop = true, const exporter::GifOptions& options = {});
    ~ReferenceGifWriter() override;

private:
    void add_frame(const Image& frame) override;
    void finish_file() override;

    struct State;
    std::unique_ptr<State> state_;
};

}  // namespace facetween::bench::reference
