#pragma once
// The animation's frames encoded on a thread of their own (private to pipeline).

#include <condition_variable>
#include <deque>
#include <exception>
#include <memory>
#include <mutex>
#include <thread>
#include <vector>

#include "facetween/core/image.hpp"
#include "facetween/export/frame_writer.hpp"
#include "stage_timer.hpp"

namespace facetween::pipeline {

/// The animation's frames encoded (MP4 and / or GIF) on a thread of their own while the next
/// ones render, with at most `capacity` frames waiting between the two. An encoder error stops
/// the producer at its next push() and comes out of push() or finish(); destroying the encoder
/// without finish() stops the thread and leaves the writers unfinished (no file is left).
class FrameEncoder {
public:
    explicit FrameEncoder(std::vector<std::unique_ptr<exporter::FrameWriter>> writers,
                          std::size_t capacity = 4)
        : writers_(std::move(writers)), capacity_(capacity) {
        thread_ = std::thread([this] { run(); });
    }
    ~FrameEncoder() { stop(); }
    FrameEncoder(const FrameEncoder&) = delete;
    FrameEncoder& operator=(const FrameEncoder&) = delete;

    /// A frame buffer the encoder is done with (or an empty image), to fill and push().
    Image recycled_frame() {
        const std::lock_guard lock(mutex_);
        if (spare_.empty())
            return {};
        Image frame = std::move(spare_.back());
        spare_.pop_back();
        return frame;
    }

    /// Queues a frame, waiting while `capacity` frames wait already (waited_ms() adds it up).
    void push(Image frame) {
        std::unique_lock lock(mutex_);
        {
            StageTimer timer(waited_ms_);
            changed_.wait(lock, [&] { return queue_.size() < capacity_ || error_; });
        }
        if (error_)
            std::rethrow_exception(error_);
        queue_.push_back(std::move(frame));
        changed_.notify_all();
    }

    /// Milliseconds push() spent waiting for room in the queue.
    double waited_ms() const noexcept { return waited_ms_; }

    /// Encodes what is queued, finishes the files; returns the milliseconds the encoder thread
    /// spent working.
    double finish() {
        {
            const std::lock_guard lock(mutex_);
            closing_ = true;
        }
        changed_.notify_all();
        thread_.join();
        if (error_)
            std::rethrow_exception(error_);
        return busy_ms_;
    }

private:
    void run() {
        try {
            for (;;) {
                Image frame;
                {
                    std::unique_lock lock(mutex_);
                    changed_.wait(lock, [&] { return !queue_.empty() || closing_ || stopping_; });
                    if (stopping_)
                        return;
                    if (queue_.empty())
                        break;
                    frame = std::move(queue_.front());
                    queue_.pop_front();
                }
                changed_.notify_all();
                StageTimer timer(busy_ms_);
                for (const auto& writer : writers_)
                    writer->add(frame);
                const std::lock_guard lock(mutex_);
                spare_.push_back(std::move(frame));
            }
            StageTimer timer(busy_ms_);
            for (const auto& writer : writers_)
                writer->finish();
        } catch (...) {
            const std::lock_guard lock(mutex_);
            error_ = std::current_exception();
            changed_.notify_all();
        }
    }

    void stop() noexcept {
        if (!thread_.joinable())
            return;
        {
            const std::lock_guard lock(mutex_);
            stopping_ = true;
        }
        changed_.notify_all();
        thread_.join();
    }

    std::vector<std::unique_ptr<exporter::FrameWriter>> writers_;
    const std::size_t capacity_;
    double waited_ms_ = 0;  // the producer's, in push()
    std::mutex mutex_;
    std::condition_variable changed_;
    std::deque<Image> queue_;
    std::vector<Image> spare_;
    bool closing_ = false, stopping_ = false;
    std::exception_ptr error_;
    double busy_ms_ = 0;
    std::thread thread_;
};

}  // namespace facetween::pipeline
