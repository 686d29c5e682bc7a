#pragma once
// Errors carried through the library: one exception type with a category that the CLI maps onto
// the documented exit codes (docs/ARCHITECTURE in README: 2 usage, 3 input, 4 no face, 5 model,
// 6 output, 1 anything else).

#include <stdexcept>
#include <string>
#include <utility>

#include <fmt/format.h>

namespace facetween {

/// What went wrong, in the categories the command line reports as exit codes.
enum class ErrorKind {
    internal = 1,  ///< anything else (a bug, an unexpected library failure)
    usage = 2,     ///< a command-line value or option combination is invalid
    input = 3,     ///< an input file is missing, unreadable or not a valid image / .pts file
    no_face = 4,   ///< no face found, or the requested face does not exist
    model = 5,     ///< model data missing or corrupt
    output = 6,    ///< an output file or folder cannot be written
};

/// The kind's name as records and reports write it: "internal", "usage", "input", "no_face",
/// "model", "output".
constexpr const char* error_kind_name(ErrorKind kind) noexcept {
    switch (kind) {
        case ErrorKind::usage:
            return "usage";
        case ErrorKind::input:
            return "input";
        case ErrorKind::no_face:
            return "no_face";
        case ErrorKind::model:
            return "model";
        case ErrorKind::output:
            return "output";
        case ErrorKind::internal:
            break;
    }
    return "internal";
}

/// The exception every facetween function throws on bad input or failure. `what()` is a
/// complete one-line message naming the file and the problem (no trailing newline).
class Error : public std::runtime_error {
public:
    Error(ErrorKind kind, std::string message)
        : std::runtime_error(std::move(message)), kind_(kind) {}
    ErrorKind kind() const noexcept { return kind_; }
    /// The process exit code documented for this kind of error.
    int exit_code() const noexcept { return static_cast<int>(kind_); }

private:
    ErrorKind kind_;
};

/// Throws an Error of `kind` with a fmt-formatted message.
template <typename... Args>
[[noreturn]] void fail(ErrorKind kind, fmt::format_string<Args...> format, Args&&... args) {
    throw Error(kind, fmt::format(format, std::forward<Args>(args)...));
}

}  // namespace facetween
