#include "facetween/io/files.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <string.h>  // sigabbrev_np (GNU)
#include <atomic>
#include <cerrno>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <mutex>
#include <random>
#include <system_error>
#include <unordered_map>

#include "facetween/core/error.hpp"

namespace facetween::io {
namespace fs = std::filesystem;

namespace {

std::string random_suffix() {
    static thread_local std::mt19937_64 rng{std::random_device{}() ^
                                            static_cast<std::uint64_t>(::getpid())};
    return fmt::format("{:012x}", rng() & 0xffffffffffffULL);
}

/// Closes a file descriptor when it goes out of scope.
struct FileDescriptor {
    int fd = -1;
    explicit FileDescriptor(int fd) : fd(fd) {}
    ~FileDescriptor() {
        if (fd >= 0)
            ::close(fd);
    }
    FileDescriptor(const FileDescriptor&) = delete;
    FileDescriptor& operator=(const FileDescriptor&) = delete;
    /// Closes now and reports the result (close can report a delayed write error).
    bool close() {
        const int result = ::close(fd);
        fd = -1;
        return result == 0;
    }
};

// --- The registry of output being written -----------------------------------------------------

/// One staged folder or temporary file. `pending` while it is unfinished work (its owner removes
/// it when it fails or is interrupted); not pending once committed (only left to delete, like
/// the earlier result a commit swapped out).
struct OutputEntry {
    fs::path path;
    bool pending = true;
};

struct OutputRegistry {
    std::mutex mutex;
    std::unordered_map<std::uint64_t, OutputEntry> entries;
    std::uint64_t next_id = 1;
    std::atomic<int> signal{0};
};
static_assert(std::atomic<int>::is_always_lock_free);

/// Never destroyed: the signal watcher may still use it while the process exits.
OutputRegistry& registry() {
    static OutputRegistry* const instance = new OutputRegistry;
    return *instance;
}

/// Registers `path`; the caller holds the registry's mutex. Throws Interrupted when an
/// interruption was requested, so no new output starts after it.
std::uint64_t register_output_locked(OutputRegistry& r, const fs::path& path) {
    if (const int signal = r.signal.load())
        throw Interrupted(signal);
    const std::uint64_t id = r.next_id++;
    r.entries.emplace(id, OutputEntry{path, true});
    return id;
}

void unregister_output(std::uint64_t id) noexcept {
    if (id == 0)
        return;
    OutputRegistry& r = registry();
    std::lock_guard lock(r.mutex);
    r.entries.erase(id);
}

/// A registered temporary file: unregistered when it goes out of scope.
struct Registration {
    std::uint64_t id = 0;
    ~Registration() { unregister_output(id); }
};

[[noreturn]] void fail_open(const fs::path& path, int error) {
    switch (error) {
        case ENOENT:
            fail(ErrorKind::input, "{}: no such file", path.string());
        case ENOTDIR:
            fail(ErrorKind::input, "cannot open {}: a folder in the path is a file", path.string());
        case ELOOP:
            fail(ErrorKind::input, "cannot open {}: too many levels of symbolic links (a loop?)",
                 path.string());
        case EACCES:
        case EPERM:
            fail(ErrorKind::input, "cannot open {}: permission denied", path.string());
        default:
            fail(ErrorKind::input, "cannot open {}: {}", path.string(), std::strerror(error));
    }
}

/// Removes a file when it goes out of scope, unless released.
struct RemoveOnExit {
    fs::path path;
    ~RemoveOnExit() {
        if (!path.empty())
            ::unlink(path.c_str());
    }
};

bool write_all(int fd, std::span<const std::uint8_t> bytes) {
    std::size_t done = 0;
    while (done < bytes.size()) {
        const ssize_t n = ::write(fd, bytes.data() + done, bytes.size() - done);
        if (n < 0) {
            if (errno == EINTR)
                continue;
            return false;
        }
        done += static_cast<std::size_t>(n);
    }
    return true;
}

bool rename_unsupported(int error) {
    return error == EINVAL || error == ENOSYS || error == ENOTSUP || error == EOPNOTSUPP;
}

/// A hidden sibling of `path`: ".NAME<tag>XXXXXXXXXXXX" in the same folder (same file system,
/// so a rename into place is atomic).
fs::path hidden_sibling(const fs::path& path, const char* tag) {
    std::string name = ".";  // appended piecewise: GCC 12 misreports "." + string (-Wrestrict)
    name += path.filename().string();
    name += tag;
    name += random_suffix();
    return path.parent_path() / name;
}

}  // namespace

Interrupted::Interrupted(int signal)
    : Error(ErrorKind::internal,
            fmt::format("interrupted by SIG{}",
                        ::sigabbrev_np(signal) ? ::sigabbrev_np(signal) : std::to_string(signal))),
      signal_(signal) {}

bool interrupt_output(int signal) {
    OutputRegistry& r = registry();
    std::lock_guard lock(r.mutex);
    int none = 0;
    r.signal.compare_exchange_strong(none, signal);
    for (const auto& [id, entry] : r.entries) {
        if (entry.pending)
            return true;
    }
    return false;
}

int interrupt_signal() noexcept {
    return registry().signal.load();
}

void throw_if_interrupted() {
    if (const int signal = registry().signal.load())
        throw Interrupted(signal);
}

void discard_output(int signal) noexcept {
    OutputRegistry& r = registry();
    std::lock_guard lock(r.mutex);
    int none = 0;
    r.signal.compare_exchange_strong(none, signal);
    for (auto& [id, entry] : r.entries) {
        std::error_code ec;
        // Renamed away first: a writer then finds its folder gone instead of filling it again.
        fs::path doomed = entry.path;
        doomed += ".discard";
        if (::rename(entry.path.c_str(), doomed.c_str()) != 0)
            doomed = entry.path;
        for (int attempt = 0; attempt < 3; ++attempt) {
            fs::remove_all(doomed, ec);
            fs::remove_all(entry.path, ec);
            if (!fs::exists(fs::symlink_status(doomed, ec)) &&
                !fs::exists(fs::symlink_status(entry.path, ec)))
                break;
        }
    }
    r.entries.clear();
}

std::vector<std::uint8_t> read_file(const fs::path& path, std::uintmax_t max_bytes) {
    // O_NONBLOCK: opening a FIFO must not wait for a writer; it is then refused as not regular.
    FileDescriptor file(::open(path.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC));
    if (file.fd < 0)
        fail_open(path, errno);
    struct stat st {};
    if (::fstat(file.fd, &st) != 0)
        fail_open(path, errno);
    if (S_ISDIR(st.st_mode))
        fail(ErrorKind::input, "{} is a directory, not a file", path.string());
    if (!S_ISREG(st.st_mode))
        fail(ErrorKind::input, "{} is not a regular file (a FIFO, device or socket)",
             path.string());
    const auto size = static_cast<std::uintmax_t>(st.st_size);
    if (size > max_bytes)
        fail(ErrorKind::input, "{} is larger than {} bytes ({} bytes)", path.string(), max_bytes,
             size);
    std::vector<std::uint8_t> bytes(static_cast<std::size_t>(size));
    std::size_t got = 0;
    for (;;) {
        if (got == bytes.size()) {
            // The file may have grown since fstat: keep reading, within the limit.
            if (bytes.size() >= max_bytes) {
                std::uint8_t probe = 0;
                const ssize_t n = ::read(file.fd, &probe, 1);
                if (n > 0)
                    fail(ErrorKind::input, "{} is larger than {} bytes", path.string(), max_bytes);
                if (n < 0 && errno == EINTR)
                    continue;
                if (n < 0)
                    fail(ErrorKind::input, "cannot read {}: {}", path.string(),
                         std::strerror(errno));
                break;
            }
            bytes.resize(std::min<std::uintmax_t>(max_bytes, bytes.size() + (1 << 16)));
        }
        const ssize_t n = ::read(file.fd, bytes.data() + got, bytes.size() - got);
        if (n < 0) {
            if (errno == EINTR || errno == EAGAIN)
                continue;
            fail(ErrorKind::input, "cannot read {}: {}", path.string(), std::strerror(errno));
        }
        if (n == 0)
            break;
        got += static_cast<std::size_t>(n);
    }
    bytes.resize(got);
    return bytes;
}

void write_file_atomic(const fs::path& path, std::span<const std::uint8_t> bytes,
                       const WriteOptions& options) {
    if (path.filename().empty() || path.filename() == "." || path.filename() == "..")
        fail(ErrorKind::output, "cannot write {}: not a file name", path.string());
    std::error_code ec;
    const fs::file_status existing = fs::status(path, ec);
    if (fs::is_directory(existing))
        fail(ErrorKind::output, "cannot write {}: it is a folder", path.string());
    // Renaming over a FIFO or device node would replace the node itself: refuse.
    if (fs::exists(existing) && !fs::is_regular_file(existing))
        fail(ErrorKind::output, "cannot write {}: it exists and is not a regular file",
             path.string());
    if (!options.overwrite && fs::exists(fs::symlink_status(path, ec)))
        fail(ErrorKind::output, "{} already exists; it is kept", path.string());
    const fs::path temp = hidden_sibling(path, ".tmp-");
    OutputRegistry& r = registry();
    Registration registration;
    std::unique_lock lock(r.mutex);
    // Registered and created in one step, so a discard_output() sees it or it is never made.
    registration.id = register_output_locked(r, temp);
    FileDescriptor file(::open(temp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0666));
    if (file.fd < 0)
        fail(ErrorKind::output, "cannot write {}: {}", path.string(), std::strerror(errno));
    RemoveOnExit cleanup{temp};
    lock.unlock();
    if (!write_all(file.fd, bytes) || ::fsync(file.fd) != 0 || !file.close())
        fail(ErrorKind::output, "cannot write {}: {}", path.string(), std::strerror(errno));
    lock.lock();
    // The rename and the end of the registration in one step: an interruption comes before it
    // (no file written) or after it (the file is complete).
    throw_if_interrupted();
    const auto done = [&] {
        cleanup.path.clear();
        r.entries.erase(registration.id);
        registration.id = 0;
    };
    if (options.overwrite) {
        if (::rename(temp.c_str(), path.c_str()) != 0)
            fail(ErrorKind::output, "cannot write {}: {}", path.string(), std::strerror(errno));
        done();
        return;
    }
    // No overwrite: the rename itself must refuse a target that appeared meanwhile.
    if (::renameat2(AT_FDCWD, temp.c_str(), AT_FDCWD, path.c_str(), RENAME_NOREPLACE) == 0) {
        done();
        return;
    }
    const int error = errno;
    if (error == EEXIST)
        fail(ErrorKind::output, "{} already exists; it is kept", path.string());
    if (!rename_unsupported(error))
        fail(ErrorKind::output, "cannot write {}: {}", path.string(), std::strerror(error));
    if (::link(temp.c_str(), path.c_str()) != 0) {  // atomic no-replace where hard links work
        if (errno == EEXIST)
            fail(ErrorKind::output, "{} already exists; it is kept", path.string());
        fail(ErrorKind::output, "cannot write {}: {}", path.string(), std::strerror(errno));
    }
}

void write_text_atomic(const fs::path& path, const std::string& text, const WriteOptions& options) {
    write_file_atomic(
        path, std::span(reinterpret_cast<const std::uint8_t*>(text.data()), text.size()), options);
}

StagedDirectory::StagedDirectory(fs::path target, bool overwrite)
    : target_(std::move(target)), overwrite_(overwrite) {
    if (target_.filename().empty())
        target_ = target_.parent_path();  // "out/" -> "out"
    // "." or ".." would replace (and with overwrite, delete) a folder the user is standing in.
    if (target_.empty() || target_.filename().empty() || target_.filename() == "." ||
        target_.filename() == ".." || target_ == target_.root_path())
        fail(ErrorKind::output, "'{}' cannot be an output folder: name a new folder",
             target_.string());
    std::error_code ec;
    const fs::file_status status = fs::symlink_status(target_, ec);
    if (fs::exists(status)) {
        if (!overwrite_)
            fail(ErrorKind::output, "{} already exists; choose another folder or pass --force",
                 target_.string());
        if (!fs::is_directory(fs::status(target_, ec)))
            fail(ErrorKind::output, "{} exists and is not a folder; it is kept", target_.string());
    }
    fs::path parent = target_.parent_path();
    if (parent.empty())
        parent = ".";
    if (!fs::is_directory(parent, ec)) {
        fs::create_directories(parent, ec);
        if (ec)
            fail(ErrorKind::output, "cannot create {}: {}", parent.string(), ec.message());
    }
    staging_ = hidden_sibling(parent / target_.filename(), ".partial-");
    OutputRegistry& r = registry();
    std::lock_guard lock(r.mutex);
    // Registered and created in one step, so a discard_output() sees it or it is never made.
    const std::uint64_t id = register_output_locked(r, staging_);
    if (::mkdir(staging_.c_str(), 0777) != 0) {
        const int error = errno;
        r.entries.erase(id);
        fail(ErrorKind::output, "cannot write into {}: {}", parent.string(), std::strerror(error));
    }
    registration_ = id;
}

StagedDirectory::~StagedDirectory() {
    // Not committed: the unfinished output. Committed: the earlier result, if one was swapped
    // out into the staging path (already gone otherwise).
    std::error_code ec;
    fs::remove_all(staging_, ec);
    unregister_output(registration_);
}

void StagedDirectory::commit() {
    if (committed_)
        fail(ErrorKind::internal, "{} was already committed", target_.string());
    OutputRegistry& r = registry();
    // Held until the folder is in place: an interruption comes before the commit (nothing at
    // `target`, an earlier folder untouched) or after it (the folder complete).
    std::unique_lock lock(r.mutex);
    throw_if_interrupted();
    const auto done = [&] {
        committed_ = true;
        if (auto it = r.entries.find(registration_); it != r.entries.end())
            it->second.pending = false;
    };
    std::error_code ec;
    const bool exists = fs::exists(fs::symlink_status(target_, ec));
    if (exists && !overwrite_)
        fail(ErrorKind::output, "{} already exists; choose another folder or pass --force",
             target_.string());
    if (exists) {
        if (!fs::is_directory(fs::status(target_, ec)))
            fail(ErrorKind::output, "{} exists and is not a folder; it is kept", target_.string());
        // One atomic swap: readers see the old folder or the new one, never neither.
        if (::renameat2(AT_FDCWD, staging_.c_str(), AT_FDCWD, target_.c_str(), RENAME_EXCHANGE) ==
            0) {
            done();
            lock.unlock();
            fs::remove_all(staging_, ec);  // now holds the earlier result
            return;
        }
        const int error = errno;
        if (!rename_unsupported(error))
            fail(ErrorKind::output, "cannot replace {}: {}", target_.string(),
                 std::strerror(error));
        // No RENAME_EXCHANGE here: move the old folder aside, then the new one in.
        const fs::path old = hidden_sibling(target_, ".old-");
        const std::uint64_t old_id = register_output_locked(r, old);
        r.entries.at(old_id).pending = false;
        fs::rename(target_, old, ec);
        if (ec) {
            r.entries.erase(old_id);
            fail(ErrorKind::output, "cannot replace {}: {}", target_.string(), ec.message());
        }
        fs::rename(staging_, target_, ec);
        if (ec) {
            std::error_code restore_ec;
            fs::rename(old, target_, restore_ec);
            r.entries.erase(old_id);
            fail(ErrorKind::output, "cannot move results into {}: {}", target_.string(),
                 ec.message());
        }
        done();
        lock.unlock();
        fs::remove_all(old, ec);
        unregister_output(old_id);
        return;
    }
    // rename(2) would silently replace an empty folder created meanwhile: refuse that.
    if (::renameat2(AT_FDCWD, staging_.c_str(), AT_FDCWD, target_.c_str(), RENAME_NOREPLACE) == 0) {
        done();
        return;
    }
    const int error = errno;
    if (error == EEXIST || error == ENOTEMPTY)
        fail(ErrorKind::output, "{} appeared while writing; it is kept", target_.string());
    if (!rename_unsupported(error))
        fail(ErrorKind::output, "cannot move results into {}: {}", target_.string(),
             std::strerror(error));
    fs::rename(staging_, target_, ec);
    if (ec)
        fail(ErrorKind::output, "cannot move results into {}: {}", target_.string(), ec.message());
    done();
}

}  // namespace facetween::io
