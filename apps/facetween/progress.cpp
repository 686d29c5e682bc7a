#include <unistd.h>

#include <cstdio>

#include "cli.hpp"
#include "facetween/io/files.hpp"

namespace facetween::cli {

TerminalProgress::TerminalProgress(const GlobalOptions& global)
    : enabled_(!global.quiet && ::isatty(STDERR_FILENO) == 1) {}

TerminalProgress::~TerminalProgress() {
    if (enabled_ && !stage_.empty())
        std::fputs("\n", stderr);
}

// Each report is also a check point for SIGINT / SIGTERM (signals.hpp): the job stops there.

void TerminalProgress::begin_stage(std::string_view name) {
    io::throw_if_interrupted();
    stage_ = name;
    stage_start_ = std::chrono::steady_clock::now();
    last_draw_ = {};
    draw(0.0);
}

void TerminalProgress::update(double fraction) {
    io::throw_if_interrupted();
    const auto now = std::chrono::steady_clock::now();
    if (now - last_draw_ < std::chrono::milliseconds(100) && fraction < 1.0)
        return;
    draw(fraction);
}

void TerminalProgress::end_stage() {
    io::throw_if_interrupted();
    draw(1.0);
    if (enabled_)
        std::fputs("\n", stderr);
    stage_.clear();
}

void TerminalProgress::draw(double fraction) {
    if (!enabled_)
        return;
    last_draw_ = std::chrono::steady_clock::now();
    fraction = fraction < 0 ? 0 : (fraction > 1 ? 1 : fraction);
    const double elapsed = std::chrono::duration<double>(last_draw_ - stage_start_).count();
    constexpr int width = 30;
    const int filled = static_cast<int>(fraction * width + 0.5);
    std::string bar(static_cast<std::size_t>(filled), '#');
    bar.resize(width, '.');
    std::string eta = "";
    if (fraction > 0.02 && fraction < 1.0)
        eta = fmt::format("  ETA {:.1f}s", elapsed * (1.0 - fraction) / fraction);
    fmt::print(stderr, "\r\033[K{:<10} [{}] {:3.0f}%  {:.1f}s{}", stage_, bar, fraction * 100.0,
               elapsed, eta);
    std::fflush(stderr);
}

}  // namespace facetween::cli
