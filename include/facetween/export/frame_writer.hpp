#pragma once
// What the animation writers (Mp4Writer, GifWriter) share: one file of equally sized frames at
// a fixed rate, given one by one and written out at the end.

#include <filesystem>

#include "facetween/core/image.hpp"

namespace facetween::exporter {

/// An animation file of width x height frames at fps frames per second: add() every frame in
/// order, then finish(). One writer is used from one thread at a time; separate writers may run
/// on separate threads at the same time. Destroying a writer without a successful finish()
/// leaves no file behind.
class FrameWriter {
public:
    virtual ~FrameWriter();
    FrameWriter(const FrameWriter&) = delete;
    FrameWriter& operator=(const FrameWriter&) = delete;

    /// Adds one frame: width x height as given to the constructor, grey, RGB or RGBA (alpha
    /// ignored). Throws Error(internal) for another size or channel count or after finish(),
    /// Error(output) naming the file when encoding or writing fails.
    void add(const Image& frame);

    /// Writes the file out. Throws Error(output) naming the file when it cannot be written,
    /// Error(internal) when no frame was added. Once it succeeded, further calls do nothing.
    void finish();

    /// Frames added so far.
    int frame_count() const noexcept { return frames_; }
    const std::filesystem::path& path() const noexcept { return path_; }
    int width() const noexcept { return width_; }
    int height() const noexcept { return height_; }
    int fps() const noexcept { return fps_; }

protected:
    /// Throws Error(internal) naming `path` when width or height is outside [1, max_size] or
    /// fps outside [1, max_fps]. `kind` names the file in messages ("video", "GIF").
    FrameWriter(std::filesystem::path path, int width, int height, int fps, int max_size,
                int max_fps, const char* kind);

    /// Takes one frame, already checked by add().
    virtual void add_frame(const Image& frame) = 0;
    /// Writes the file, called once by finish() after at least one frame.
    virtual void finish_file() = 0;

private:
    std::filesystem::path path_;
    int width_, height_, fps_;
    const char* kind_;
    int frames_ = 0;
    bool finished_ = false;
};

}  // namespace facetween::exporter
