#include "signals.hpp"

#include <pthread.h>
#include <signal.h>
#include <string.h>
#include <unistd.h>

#include <thread>

#include "facetween/io/files.hpp"

namespace facetween::cli {
namespace {

/// Writes `text` to stderr with write(2) only: safe while other threads hold stdio locks.
void write_stderr(const char* text) {
    std::size_t left = ::strlen(text);
    while (left > 0) {
        const ssize_t n = ::write(STDERR_FILENO, text, left);
        if (n <= 0)
            return;
        text += n;
        left -= static_cast<std::size_t>(n);
    }
}

[[noreturn]] void end_now(int signal) {
    io::discard_output(signal);
    if (::isatty(STDERR_FILENO) == 1)
        write_stderr("\n");  // past a progress bar
    const char* name = ::sigabbrev_np(signal);
    write_stderr("facetween: error: interrupted by SIG");
    write_stderr(name ? name : "?");
    write_stderr("; the unfinished output was removed\n");
    ::_exit(128 + signal);
}

}  // namespace

const CancelToken& interruption_token() {
    static const CancelToken token;
    return token;
}

void install_signal_watcher() {
    sigset_t handled;
    ::sigemptyset(&handled);
    for (const int signal : {SIGINT, SIGTERM, SIGHUP}) {
        struct sigaction current {};
        if (::sigaction(signal, nullptr, &current) == 0 && current.sa_handler != SIG_IGN)
            ::sigaddset(&handled, signal);
    }
    if (::pthread_sigmask(SIG_BLOCK, &handled, nullptr) != 0)
        return;  // the default actions stay: the process ends without cleaning up
    const CancelToken token = interruption_token();
    std::thread([handled, token] {
        int first = 0;
        for (;;) {
            int signal = 0;
            if (::sigwait(&handled, &signal) != 0)
                continue;
            if (first == 0) {
                first = signal;
                token.cancel(signal);
                if (io::interrupt_output(signal))
                    continue;  // the job stops at its next check point and cleans up
            }
            end_now(first);
        }
    }).detach();
}

}  // namespace facetween::cli
