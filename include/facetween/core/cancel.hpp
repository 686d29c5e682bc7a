#pragma once
// Cooperative cancellation of one job: the caller keeps a CancelToken, hands a copy to the job,
// and cancels it from any thread (or from the command line's signal watcher); the job stops at
// its next check point and leaves nothing behind. Each job gets its own token, so a cancelled
// job does not stop the ones after it.

#include <atomic>
#include <cstring>
#include <memory>
#include <string>

#include "facetween/core/error.hpp"

namespace facetween {

/// Thrown at a job's check point once its token was cancelled. Kind ErrorKind::internal; the
/// command line exits with 128 + signal() for a signal.
class Cancelled : public Error {
public:
    /// `signal`: the signal that asked for it (SIGINT, SIGTERM, ...), 0 for a program's cancel().
    explicit Cancelled(int signal) : Error(ErrorKind::internal, message(signal)), signal_(signal) {}
    int signal() const noexcept { return signal_; }

private:
    static std::string message(int signal) {
        if (signal == 0)
            return "cancelled";
        const char* name = ::sigabbrev_np(signal);
        return "interrupted by SIG" + (name ? std::string(name) : std::to_string(signal));
    }
    int signal_;
};

/// A flag shared by its copies: cancel() on any copy is seen by all. Lock-free, so cancel() may be
/// called from any thread. A default-constructed token is a fresh one, never cancelled until
/// asked.
class CancelToken {
public:
    CancelToken() : state_(std::make_shared<std::atomic<int>>(0)) {}

    /// Asks the job to stop; `signal` as for Cancelled. Only the first call counts.
    void cancel(int signal = 0) const noexcept {
        int none = 0;
        state_->compare_exchange_strong(none, signal == 0 ? cancelled_without_signal : signal);
    }
    bool cancelled() const noexcept { return state_->load() != 0; }
    /// The signal given to cancel() (0 when none, or when cancelled without one).
    int signal() const noexcept {
        const int state = state_->load();
        return state == cancelled_without_signal ? 0 : state;
    }
    /// A check point: throws Cancelled once cancel() was called.
    void check() const {
        if (cancelled())
            throw Cancelled(signal());
    }

private:
    static constexpr int cancelled_without_signal = -1;
    std::shared_ptr<std::atomic<int>> state_;
};
static_assert(std::atomic<int>::is_always_lock_free);

}  // namespace facetween
