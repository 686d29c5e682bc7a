#pragma once
// File helpers with the error convention of the project: every failure is a facetween::Error
// naming the file.

#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <vector>

namespace facetween::io {

/// Reads a whole regular file (symlinks followed). Throws Error(input) naming `path` when it is
/// missing, a directory, not a regular file (FIFO, device, socket: refused without blocking),
/// a symlink loop, unreadable, or larger than `max_bytes`.
std::vector<std::uint8_t> read_file(const std::filesystem::path& path,
                                    std::uintmax_t max_bytes = std::uintmax_t(1) << 30);

struct WriteOptions {
    /// Replace an existing file at the target. When false, an existing target (even one that
    /// appears while writing) is kept and the call throws Error(output).
    bool overwrite = true;
};

/// Writes `bytes` to `path` atomically: into a temporary file beside it (flushed to disk), then
/// renamed over it, so a reader never sees a half-written file and a failure keeps the earlier
/// file. Throws Error(output) naming `path` on failure, and leaves no temporary file behind.
void write_file_atomic(const std::filesystem::path& path, std::span<const std::uint8_t> bytes,
                       const WriteOptions& options = {});

/// Same, for text.
void write_text_atomic(const std::filesystem::path& path, const std::string& text,
                       const WriteOptions& options = {});

/// An output folder built in a temporary sibling (`.NAME.partial-XXXX` beside `target`) and
/// renamed into place by commit(), so that a failed run never leaves a partial folder at
/// `target` and never loses an earlier one. The destructor removes the temporary folder when
/// commit() was not reached.
class StagedDirectory {
public:
    /// Creates the temporary folder (and the missing parents of `target`). Refuses with
    /// Error(output) when `target` exists and `overwrite` is false, when `target` exists and is
    /// not a folder, when it names no folder ("", ".", "/"), or when the parent folder cannot be
    /// written.
    StagedDirectory(std::filesystem::path target, bool overwrite);
    ~StagedDirectory();
    StagedDirectory(const StagedDirectory&) = delete;
    StagedDirectory& operator=(const StagedDirectory&) = delete;

    /// The temporary folder to write into.
    const std::filesystem::path& path() const noexcept { return staging_; }
    const std::filesystem::path& target() const noexcept { return target_; }
    /// Moves the staged folder to `target` in one rename. With overwrite, an existing `target`
    /// is swapped out atomically (renameat2 RENAME_EXCHANGE where the file system has it) and
    /// then deleted; without it, a `target` that appeared meanwhile is kept and commit throws
    /// Error(output). On failure the staged folder stays until the destructor.
    void commit();

private:
    std::filesystem::path target_;
    std::filesystem::path staging_;
    bool overwrite_ = false;
    bool committed_ = false;
};

}  // namespace facetween::io
