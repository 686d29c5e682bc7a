#pragma once
// Shared pieces of the facetween command line: global options, messages, the progress bar and
// the table of subcommands.

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <functional>
#include <initializer_list>
#include <memory>
#include <string>
#include <string_view>

#include <fmt/format.h>
#include <CLI/CLI.hpp>

#include "facetween/core/error.hpp"
#include "facetween/core/progress.hpp"
#include "facetween/io/image_io.hpp"

namespace facetween::cli {

/// Options every subcommand accepts.
struct GlobalOptions {
    bool quiet = false;
    bool verbose = false;
    int threads = 0;  ///< 0 = all cores
};

/// A note for the user on stderr (suppressed by --quiet). Never used for errors.
template <typename... Args>
void note(const GlobalOptions& global, fmt::format_string<Args...> format, Args&&... args) {
    if (!global.quiet)
        fmt::print(stderr, "facetween: {}\n", fmt::format(format, std::forward<Args>(args)...));
}

/// Detail shown only with --verbose.
template <typename... Args>
void detail(const GlobalOptions& global, fmt::format_string<Args...> format, Args&&... args) {
    if (global.verbose && !global.quiet)
        fmt::print(stderr, "facetween: {}\n", fmt::format(format, std::forward<Args>(args)...));
}

/// The photo at `path` (io::load_image_with_warnings), each defect its decoder recovered from
/// printed as a note "facetween: warning: ...".
inline Image load_photo(const std::string& path, const GlobalOptions& global) {
    io::DecodedImage decoded = io::load_image_with_warnings(path);
    for (const std::string& warning : decoded.warnings)
        note(global, "warning: {}", warning);
    return std::move(decoded.image);
}

/// A progress bar on stderr: stage name, percent, elapsed time and an estimate of the time left.
/// Draws nothing when stderr is not a terminal or with --quiet. Every call is also a check point
/// for SIGINT / SIGTERM: it throws io::Interrupted once signals.hpp asked the job to stop.
class TerminalProgress : public Progress {
public:
    explicit TerminalProgress(const GlobalOptions& global);
    ~TerminalProgress() override;
    void begin_stage(std::string_view name) override;
    void update(double fraction) override;
    void end_stage() override;

private:
    void draw(double fraction);
    bool enabled_ = false;
    std::string stage_;
    std::chrono::steady_clock::time_point stage_start_;
    std::chrono::steady_clock::time_point last_draw_;
};

/// --identity-prior W of `fit` and `morph`: FitOptions::identity_prior_weight (>= 0).
inline void add_identity_prior_option(CLI::App& app, double& weight) {
    app.add_option("--identity-prior", weight,
                   "weight of the identity prior, about the landmarks' noise variance in mm^2 "
                   "(larger: closer to the mean face; smaller: follows the landmarks more)")
        ->check(CLI::Validator(
            [](std::string& text) -> std::string {
                char* end = nullptr;
                const double value = std::strtod(text.c_str(), &end);
                if (text.empty() || *end != '\0' || !std::isfinite(value) || value < 0)
                    return "must be a number >= 0, got '" + text + "'";
                return {};
            },
            ""))
        ->capture_default_str();
}

/// --camera auto|orthographic|perspective and --focal-mm F of `fit` and `morph` (the word is
/// parsed by fit::parse_camera_choice; F goes to FitOptions::focal_35mm).
inline void add_camera_options(CLI::App& app, std::string& camera, double& focal_mm) {
    app.add_option("--camera", camera,
                   "the photos' camera: auto (a pinhole where the fit puts a face nearer than "
                   "35 cm, else orthographic), orthographic (as eos), perspective (a pinhole)")
        ->capture_default_str();
    app.add_option("--focal-mm", focal_mm,
                   "the lens's focal length, 35 mm equivalent, for every photo (default: the "
                   "photo's EXIF, else estimated with the fit)");
}

/// A library option's field and the flag of this command line that sets it.
struct FlagName {
    std::string_view field, flag;
};

/// Runs `validate` (a library validate(), whose messages name fields: "frames 1: expected
/// 2..10000"); an Error(usage) whose message starts with one of the fields is rethrown with the
/// flag in its place ("--frames 1: expected 2..10000"), so the user reads the names they typed.
template <typename F>
void validate_as_flags(F&& validate, std::initializer_list<FlagName> flags) {
    try {
        validate();
    } catch (const Error& e) {
        const std::string_view message = e.what();
        for (const FlagName& name : flags) {
            if (e.kind() == ErrorKind::usage && message.starts_with(name.field) &&
                message.size() > name.field.size() &&
                (message[name.field.size()] == ' ' || message[name.field.size()] == ':'))
                throw Error(ErrorKind::usage, std::string(name.flag) +
                                                  std::string(message.substr(name.field.size())));
        }
        throw;
    }
}

/// One subcommand: its name, a one-line summary, and a function that adds its options to `app`
/// and returns the function that runs it (returning the exit code).
struct Command {
    const char* name;
    const char* summary;
    std::function<std::function<int()>(CLI::App& app, const GlobalOptions& global)> setup;
};

}  // namespace facetween::cli
