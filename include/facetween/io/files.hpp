#pragma once
// File helpers with the error convention of the project: every failure is a facetween::Error
// naming the file.

#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <vector>

namespace facetween::io {

/// Reads a whole file. Throws Error(input) when `path` is missing, a directory, unreadable, or
/// larger than `max_bytes`.
std::vector<std::uint8_t> read_file(const std::filesystem::path& path,
                                    std::uintmax_t max_bytes = std::uintmax_t(1) << 31);

/// Writes `bytes` to `path` atomically: into a temporary file beside it, then renamed over it, so
/// a reader never sees a half-written file. Throws Error(output) on failure (and leaves no
/// temporary file behind).
void write_file_atomic(const std::filesystem::path& path, std::span<const std::uint8_t> bytes);

/// Same, for text.
void write_text_atomic(const std::filesystem::path& path, const std::string& text);

/// An output folder built in a temporary sibling and renamed into place by commit(), so that a
/// failed or interrupted run never leaves a partial folder at `target`. The destructor removes
/// the temporary folder when commit() was not reached.
class StagedDirectory {
public:
    /// Refuses (Error(output)) when `target` exists and `overwrite` is false, or when the parent
    /// folder cannot be written.
    StagedDirectory(std::filesystem::path target, bool overwrite);
    ~StagedDirectory();
    StagedDirectory(const StagedDirectory&) = delete;
    StagedDirectory& operator=(const StagedDirectory&) = delete;

    /// The temporary folder to write into.
    const std::filesystem::path& path() const noexcept { return staging_; }
    const std::filesystem::path& target() const noexcept { return target_; }
    /// Moves the staged folder to `target` (replacing an existing one when overwrite was set).
    void commit();

private:
    std::filesystem::path target_;
    std::filesystem::path staging_;
    bool overwrite_ = false;
    bool committed_ = false;
};

}  // namespace facetween::io
