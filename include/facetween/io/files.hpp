#pragma once
// File helpers with the error convention of the project: every failure is a facetween::Error
// naming the file.

#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <vector>

#include "facetween/core/cancel.hpp"
#include "facetween/core/error.hpp"

namespace facetween::io {

// --- Interruption -----------------------------------------------------------------------------
// Output of this header is registered while it is being written (staged folders, temporary
// files), so that a program stopped by a signal can stop its job cleanly and leave nothing
// half-written. The command line's signal watcher (apps/facetween/signals.cpp) is the caller.

/// Thrown by the functions of this header once interrupt_output() was called: the job stops
/// where it stands, and its staged folders and temporary files are removed as the exception
/// unwinds. The same exception as a cancelled job's (core/cancel.hpp), with the signal; the
/// command line exits with 128 + signal().
using Interrupted = Cancelled;

/// Asks every job of the process that writes through this header to stop: from now on each of
/// its output steps (StagedDirectory creation and commit(), write_file_atomic(), and
/// throw_if_interrupted() at the caller's own check points) throws Interrupted(signal). Only the
/// first call counts. Returns true when unfinished output exists (a staged folder not yet
/// committed, a temporary file not yet renamed): its owner will remove it while unwinding, so
/// the caller should let the job reach its next check point; false when there is nothing to wait
/// for. Thread-safe; not for use inside a signal handler (it takes a mutex).
bool interrupt_output(int signal);

/// The signal given to interrupt_output(), or 0 while none was. Lock-free.
int interrupt_signal() noexcept;

/// Throws Interrupted when interrupt_output() was called; a check point for long loops.
void throw_if_interrupted();

/// Last resort before ending the process without unwinding (a second signal, or one that
/// arrives when no job can reach a check point): removes every registered staged folder and
/// temporary file now, from the calling thread. Implies interrupt_output(signal). Another thread
/// still writing may race with the removal (a folder re-created by create_directories in the
/// instant before the process ends), so this is best effort, where the unwinding path is exact.
void discard_output(int signal) noexcept;

/// Reads a whole regular file (symlinks followed). Throws Error(input) naming `path` when it is
/// missing, a directory, not a regular file (FIFO, device, socket: refused without blocking),
/// a symlink loop, unreadable, or larger than `max_bytes`.
std::vector<std::uint8_t> read_file(const std::filesystem::path& path,
                                    std::uintmax_t max_bytes = std::uintmax_t(1) << 30);

/// A regular file mapped read-only into memory: its pages are read when first touched and
/// shared with the page cache, so a large file costs nothing it does not use. read_file's
/// refusals, with Error(input) naming `path`. The mapping is private: a file replaced by rename
/// keeps the mapped contents; one truncated in place by another process while mapped would
/// fault on access (the project's caches are only ever replaced by rename). Movable.
class MappedFile {
public:
    explicit MappedFile(const std::filesystem::path& path,
                        std::uintmax_t max_bytes = std::uintmax_t(1) << 30);
    ~MappedFile();
    MappedFile(MappedFile&& other) noexcept;
    MappedFile& operator=(MappedFile&& other) noexcept;
    MappedFile(const MappedFile&) = delete;
    MappedFile& operator=(const MappedFile&) = delete;

    /// The file's bytes (empty for an empty file).
    std::span<const std::uint8_t> bytes() const noexcept;
    /// Lets go of the pages read so far (they stay in the page cache and are read again when
    /// next touched): after a pass over the whole file, the process keeps only what it uses.
    void release_pages() const noexcept;

private:
    void* data_ = nullptr;
    std::size_t size_ = 0;
};

struct WriteOptions {
    /// Replace an existing file at the target. When false, an existing target (even one that
    /// appears while writing) is kept and the call throws Error(output).
    bool overwrite = true;
};

/// Writes `bytes` to `path` atomically: into a temporary file beside it (flushed to disk), then
/// renamed over it, so a reader never sees a half-written file and a failure keeps the earlier
/// file. Throws Error(output) naming `path` on failure, and leaves no temporary file behind.
/// Throws Interrupted (before the rename) once interrupt_output() was called.
void write_file_atomic(const std::filesystem::path& path, std::span<const std::uint8_t> bytes,
                       const WriteOptions& options = {});

/// Same, for text.
void write_text_atomic(const std::filesystem::path& path, const std::string& text,
                       const WriteOptions& options = {});

/// The file facetween writes into every output folder it commits: a list of what it wrote
/// (`{"written_by": "facetween", "format": 1, "files": {"report.json": 1234, "meshes":
/// "folder", ...}}`, sizes in bytes), so that a later run with overwrite can tell its own
/// folder from anyone else's.
inline constexpr const char* output_marker_name = ".facetween-output";

/// How an output folder may be placed (see check_output_folder()).
struct OutputFolderOptions {
    /// Replace an existing target (the command line's --force). Only a folder that facetween
    /// wrote (it holds output_marker_name) and that holds nothing else than what its marker
    /// lists, unchanged, is ever replaced; an empty folder too (nothing is lost).
    bool overwrite = false;
    /// Paths the job reads (its input photos, the model folder): a target that is one of them
    /// or holds one of them is refused, with or without overwrite. The current folder and the
    /// user's home folder ($HOME and the password database's) are always protected this way.
    std::vector<std::filesystem::path> keep;
};

/// Checks, without creating anything, that `target` may become an output folder under
/// `options`: it names a folder ("", ".", "..", "/" do not), it is not and does not hold a
/// protected path (OutputFolderOptions::keep, the current folder, the home folder), and it does
/// not exist, or overwrite is asked and it is a replaceable folder (see OutputFolderOptions).
/// Throws Error(output) whose message says why and what to do. StagedDirectory runs the same
/// check; a program calls this to refuse a bad OUT before its slow work (loading models).
void check_output_folder(const std::filesystem::path& target, const OutputFolderOptions& options);

/// Removes what runs killed without unwinding (SIGKILL, a lost node) left beside `target`: its
/// temporary folders (`.NAME.partial-XXXX`) and its lock file (`.NAME.lock`), unless a live run
/// holds the lock (then nothing is touched). Returns whether anything was removed. Needed where a
/// finished `target` is not written again (a batch's finished item) and so no StagedDirectory
/// for it would clean up.
bool remove_stale_output(const std::filesystem::path& target);

/// An output folder built in a temporary sibling (`.NAME.partial-XXXX` beside `target`) and
/// renamed into place by commit(), so that a failed run never leaves a partial folder at
/// `target` and never loses an earlier one. The destructor removes the temporary folder when
/// commit() was not reached, and then the missing parents of `target` the constructor created.
/// While the object lives it holds a lock on `target` (the file `.NAME.lock` beside it, locked
/// with flock): a second StagedDirectory for the same target, in this or another process, is
/// refused at once. Temporary folders of the same target that killed runs left behind (SIGKILL,
/// a lost node: no unwinding) are removed once the lock is held. The folder is registered for
/// interruption (see interrupt_output()): the constructor and commit() throw Interrupted once it
/// was called.
class StagedDirectory {
public:
    /// Runs check_output_folder(), creates the missing parents of `target`, takes the lock and
    /// creates the temporary folder. Throws Error(output) when the check fails, another run
    /// holds the lock, or the parent folder cannot be written; whatever it created is removed.
    StagedDirectory(std::filesystem::path target, const OutputFolderOptions& options);
    ~StagedDirectory();
    StagedDirectory(const StagedDirectory&) = delete;
    StagedDirectory& operator=(const StagedDirectory&) = delete;

    /// The temporary folder to write into.
    const std::filesystem::path& path() const noexcept { return staging_; }
    const std::filesystem::path& target() const noexcept { return target_; }
    /// Writes the marker (output_marker_name, listing everything in the temporary folder) and
    /// moves the folder to `target` in one rename. With overwrite, an existing `target` is
    /// checked again (check_output_folder()), swapped out atomically (renameat2
    /// RENAME_EXCHANGE where the file system has it) and then its listed files are deleted;
    /// anything that appeared in it after the check is kept, in `NAME.kept-XXXX` beside it.
    /// Without overwrite, a `target` that appeared meanwhile is kept and commit throws
    /// Error(output). On failure the staged folder stays until the destructor.
    void commit();

private:
    void lock_target();
    void release() noexcept;

    std::filesystem::path target_;
    std::filesystem::path staging_;
    OutputFolderOptions options_;
    bool committed_ = false;
    std::uint64_t registration_ = 0;  ///< this folder's entry among the registered output
    std::filesystem::path lock_path_;
    int lock_fd_ = -1;
    std::uint64_t lock_registration_ = 0;
    /// Parents of `target` the constructor created, outermost first, with their registrations.
    std::vector<std::pair<std::filesystem::path, std::uint64_t>> created_parents_;
};

}  // namespace facetween::io
