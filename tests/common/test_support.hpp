#pragma once
// Helpers shared by the tests: where the shared test data lives, and running the CLI.

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <gtest/gtest.h>

namespace facetween::test {

/// The shared data folder: $FACETWEEN_SHARED if set, else the one given to CMake
/// (FACETWEEN_SHARED_DIR, default ../shared beside the source tree).
std::filesystem::path shared_dir();
/// shared_dir()/faces and shared_dir()/models/sfm.
std::filesystem::path faces_dir();
std::filesystem::path model_dir();

/// True under CI=true: missing test data is then a failure, never a skip.
bool in_ci();

/// A fresh empty temporary folder, removed when the object goes.
class TempDir {
public:
    TempDir();
    ~TempDir();
    TempDir(const TempDir&) = delete;
    TempDir& operator=(const TempDir&) = delete;
    const std::filesystem::path& path() const { return path_; }
    std::filesystem::path operator/(const std::string& name) const { return path_ / name; }

private:
    std::filesystem::path path_;
};

/// Result of running the facetween binary.
struct CliResult {
    int exit_code = -1;
    std::string out;
    std::string err;
};

/// Runs the facetween CLI ($FACETWEEN_CLI, set by CTest) with `args`, capturing both streams.
/// Every run that fails (exit code 1..127) without -v/--verbose is checked to have printed
/// exactly one line on stderr, "facetween: error: ..." (a test failure otherwise), so each
/// error-path test holds the CLI to its one-line contract. Exit code 7 (a batch whose items
/// partly failed) may print a line per failed item first; its last line is the error.
CliResult run_cli(const std::vector<std::string>& args);

/// Expects exactly one line on stderr, starting with "facetween: error: " and mentioning
/// `needle` (the CLI's error convention).
void expect_one_error_line(const CliResult& result, const std::string& needle);

/// Sets an environment variable for the life of the object (children started meanwhile, such
/// as run_cli()'s, inherit it); the earlier value, or its absence, is restored after.
class ScopedEnv {
public:
    ScopedEnv(const char* name, const std::string& value);
    ~ScopedEnv();
    ScopedEnv(const ScopedEnv&) = delete;
    ScopedEnv& operator=(const ScopedEnv&) = delete;

private:
    const char* name_;
    std::optional<std::string> old_;
};

/// Writes bytes to a file (test fixtures).
void write_bytes(const std::filesystem::path& path, const std::string& bytes);
std::string read_bytes(const std::filesystem::path& path);

/// The names of the entries of folder `dir`, sorted (what a job left there).
std::vector<std::string> listing(const std::filesystem::path& dir);

}  // namespace facetween::test

/// Skips the test (or fails it under CI=true) when `path` does not exist.
#define FACETWEEN_REQUIRE_DATA(path)                                                 \
    do {                                                                             \
        if (!std::filesystem::exists(path)) {                                        \
            if (::facetween::test::in_ci()) {                                        \
                FAIL() << "test data missing under CI=true: " << (path);             \
            } else {                                                                 \
                GTEST_SKIP() << "test data not found: " << (path)                    \
                             << " (set FACETWEEN_SHARED to the shared data folder)"; \
            }                                                                        \
        }                                                                            \
    } while (0)
