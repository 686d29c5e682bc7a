// facetween: two photos of one person -> a textured 3D face morph.
// One binary; each subcommand is a thin function over the library (see commands.hpp).

#include <malloc.h>

#include <cstdio>
#include <exception>
#include <string>

#include <opencv2/core.hpp>

#include "commands.hpp"
#include "facetween/core/error.hpp"
#include "facetween/core/version.hpp"
#include "facetween/io/files.hpp"
#include "signals.hpp"

namespace {

int print_error(const std::string& message, int code) {
    std::string line = message;
    for (char& c : line) {
        if (c == '\n' || c == '\r')
            c = ' ';
    }
    fmt::print(stderr, "facetween: error: {}\n", line);
    return code;
}

/// The end of a job that a signal stopped. Whatever failed after the signal (a second signal
/// removes the staged output while the job still writes into it) is a consequence of it; the
/// discard also waits for one that the signal watcher may have under way, so that nothing is
/// left behind when the process exits.
int interrupted(int signal) {
    facetween::io::discard_output(signal);
    return print_error(fmt::format("{}; the unfinished output was removed",
                                   facetween::io::Interrupted(signal).what()),
                       128 + signal);
}

/// A job's failure, unless a signal came first (then it is the interruption's consequence).
int failed(const std::string& message, int code) {
    if (const int signal = facetween::io::interrupt_signal())
        return interrupted(signal);
    return print_error(message, code);
}

}  // namespace

int main(int argc, char** argv) {
    using namespace facetween;
    // glibc gives each thread that allocates an arena of its own (up to 8 per core) and keeps
    // what they free: with the job's worker, encoder and GL threads that held 45-60 MB of
    // freed memory at the peak. Two arenas measured as fast (docs/BENCHMARKS.md).
    mallopt(M_ARENA_MAX, 2);
    // Blocks of 16 MiB and more (the sheet and its filtered rows, 19 MB each) from mappings of
    // their own, given back when freed: glibc's threshold otherwise rises to the largest block
    // freed so far, and in about one job in four the sheet's buffers came from the heap and
    // stayed resident (a peak of 406-408 MB instead of 363-377). A quarter more page faults at
    // the same wall time (docs/BENCHMARKS.md).
    mallopt(M_MMAP_THRESHOLD, 16 << 20);
    // Before any other thread exists, so that every thread inherits the blocked signals.
    cli::install_signal_watcher();
    CLI::App app{
        "facetween: two photos of one person, two expressions -> a textured 3D face morph"};
    app.name("facetween");
    app.require_subcommand(0, 1);
    app.fallthrough();
    app.set_version_flag("--version",
                         fmt::format("facetween {} (git {})", version_string, git_revision));
    cli::GlobalOptions global;
    app.add_flag("-q,--quiet", global.quiet, "print nothing but errors");
    app.add_flag("-v,--verbose", global.verbose, "print details of each stage");
    app.add_option("--threads", global.threads, "worker threads (0 = all cores)")
        ->check(CLI::Range(0, 1024));

    std::vector<std::pair<CLI::App*, std::function<int()>>> runners;
    for (const cli::Command& command : cli::command_table()) {
        CLI::App* sub = app.add_subcommand(command.name, command.summary);
        runners.emplace_back(sub, command.setup(*sub, global));
    }

    try {
        app.parse(argc, argv);
    } catch (const CLI::CallForHelp& e) {
        return app.exit(e);
    } catch (const CLI::CallForAllHelp& e) {
        return app.exit(e);
    } catch (const CLI::CallForVersion& e) {
        return app.exit(e);
    } catch (const CLI::ParseError& e) {
        return print_error(fmt::format("{} (see 'facetween --help')", e.what()), 2);
    }
    if (global.threads > 0)
        cv::setNumThreads(global.threads);

    for (auto& [sub, run] : runners) {
        if (!sub->parsed())
            continue;
        try {
            const int code = run();
            // A signal that came after the job's last check point: its output is complete.
            if (const int signal = io::interrupt_signal(); signal != 0 && code == 0)
                return print_error(
                    fmt::format("{} after the output was complete", io::Interrupted(signal).what()),
                    128 + signal);
            return code;
        } catch (const io::Interrupted& e) {
            return interrupted(e.signal());
        } catch (const Error& e) {
            return failed(e.what(), e.exit_code());
        } catch (const std::bad_alloc&) {
            return failed("out of memory", 1);
        } catch (const std::exception& e) {
            return failed(fmt::format("unexpected failure: {}", e.what()), 1);
        }
    }
    fmt::print("{}", app.help());
    return 0;
}
