#include "facetween/export/frame_writer.hpp"

#include <utility>

#include "facetween/core/error.hpp"

namespace facetween::exporter {

FrameWriter::FrameWriter(std::filesystem::path path, int width, int height, int fps, int max_size,
                         int max_fps, const char* kind)
    : path_(std::move(path)), width_(width), height_(height), fps_(fps), kind_(kind) {
    if (width < 1 || height < 1 || width > max_size || height > max_size)
        fail(ErrorKind::internal, "{}: {} size {} x {} is outside 1 .. {}", path_.string(), kind,
             width, height, max_size);
    if (fps < 1 || fps > max_fps)
        fail(ErrorKind::internal, "{}: {} frames per second is outside 1 .. {}", path_.string(),
             fps, max_fps);
}

FrameWriter::~FrameWriter() = default;

void FrameWriter::add(const Image& frame) {
    if (finished_)
        fail(ErrorKind::internal, "{}: add() after finish()", path_.string());
    if (frame.width != width_ || frame.height != height_)
        fail(ErrorKind::internal, "{}: frame {} is {} x {}, the {} is {} x {}", path_.string(),
             frames_, frame.width, frame.height, kind_, width_, height_);
    const int c = frame.channels;
    if ((c != 1 && c != 3 && c != 4) ||
        frame.pixels.size() != static_cast<std::size_t>(frame.width) * frame.height * c)
        fail(ErrorKind::internal, "{}: frame {} has {} channels (expected 1, 3 or 4)",
             path_.string(), frames_, c);
    add_frame(frame);
    ++frames_;
}

void FrameWriter::finish() {
    if (finished_)
        return;
    if (frames_ == 0)
        fail(ErrorKind::internal, "{}: finish() without any frame", path_.string());
    finish_file();
    finished_ = true;
}

}  // namespace facetween::exporter
