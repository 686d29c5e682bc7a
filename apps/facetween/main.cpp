// facetween: two photos of one person -> a textured 3D face morph.
// One binary; each subcommand is a thin function over the library (see commands.hpp).

#include <cstdio>
#include <exception>
#include <string>

#include <opencv2/core.hpp>

#include "commands.hpp"
#include "facetween/core/error.hpp"
#include "facetween/core/version.hpp"
#include "facetween/io/files.hpp"
#include "memory.hpp"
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
    cli::configure_memory(argc, argv);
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
