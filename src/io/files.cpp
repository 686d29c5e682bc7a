#include "facetween/io/files.hpp"

#include <fcntl.h>
#include <pwd.h>
#include <sys/file.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <string.h>  // sigabbrev_np (GNU)
#include <atomic>
#include <cerrno>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <map>
#include <mutex>
#include <optional>
#include <random>
#include <system_error>
#include <utility>

#include <nlohmann/json.hpp>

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
    FileDescriptor(FileDescriptor&& other) noexcept : fd(std::exchange(other.fd, -1)) {}
    FileDescriptor& operator=(FileDescriptor&&) = delete;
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
    /// A folder created for the output (a missing parent of OUT): removed only while empty.
    bool only_if_empty = false;
};

struct OutputRegistry {
    std::mutex mutex;
    /// By registration order: discard_output() removes the newest first (a staged folder before
    /// the lock beside it, an inner created parent before an outer one).
    std::map<std::uint64_t, OutputEntry> entries;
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

/// Removes the temporary folders that runs killed without unwinding (SIGKILL, a lost node) left
/// beside `target`: `.NAME.partial-` and 12 hex digits, a real folder (not a symlink). Called
/// with the target's lock held: no live run owns such a folder then, since every run takes the
/// lock before it creates its own.
bool remove_stale_partials(const fs::path& parent, const fs::path& target) {
    std::string prefix = ".";  // appended piecewise, as in hidden_sibling()
    prefix += target.filename().string();
    prefix += ".partial-";
    std::error_code ec;
    std::vector<fs::path> stale;
    for (fs::directory_iterator it(parent, ec), end; !ec && it != end; it.increment(ec)) {
        const std::string name = it->path().filename().string();
        if (name.size() != prefix.size() + 12 || name.compare(0, prefix.size(), prefix) != 0)
            continue;
        if (name.find_first_not_of("0123456789abcdef", prefix.size()) != std::string::npos)
            continue;
        if (fs::is_directory(fs::symlink_status(it->path(), ec)))
            stale.push_back(it->path());
    }
    for (const fs::path& path : stale)
        fs::remove_all(path, ec);
    return !stale.empty();
}

}  // namespace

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
    for (auto it = r.entries.rbegin(); it != r.entries.rend(); ++it) {
        const OutputEntry& entry = it->second;
        std::error_code ec;
        if (entry.only_if_empty) {
            fs::remove(entry.path, ec);  // rmdir: fails, as it should, when not empty
            continue;
        }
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

namespace {

/// `path` opened for reading, refused unless a regular file of at most `max_bytes`; its size.
FileDescriptor open_regular(const fs::path& path, std::uintmax_t max_bytes, std::uintmax_t& size) {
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
    size = static_cast<std::uintmax_t>(st.st_size);
    if (size > max_bytes)
        fail(ErrorKind::input, "{} is larger than {} bytes ({} bytes)", path.string(), max_bytes,
             size);
    return file;
}

}  // namespace

MappedFile::MappedFile(const fs::path& path, std::uintmax_t max_bytes) {
    std::uintmax_t size = 0;
    const FileDescriptor file = open_regular(path, max_bytes, size);
    if (size == 0)
        return;
    void* data =
        ::mmap(nullptr, static_cast<std::size_t>(size), PROT_READ, MAP_PRIVATE, file.fd, 0);
    if (data == MAP_FAILED)
        fail(ErrorKind::input, "cannot map {}: {}", path.string(), std::strerror(errno));
    data_ = data;
    size_ = static_cast<std::size_t>(size);
}

MappedFile::~MappedFile() {
    if (data_)
        ::munmap(data_, size_);
}

MappedFile::MappedFile(MappedFile&& other) noexcept
    : data_(std::exchange(other.data_, nullptr)), size_(std::exchange(other.size_, 0)) {}

MappedFile& MappedFile::operator=(MappedFile&& other) noexcept {
    if (this != &other) {
        if (data_)
            ::munmap(data_, size_);
        data_ = std::exchange(other.data_, nullptr);
        size_ = std::exchange(other.size_, 0);
    }
    return *this;
}

void MappedFile::release_pages() const noexcept {
    if (data_)
        ::madvise(data_, size_, MADV_DONTNEED);
}

std::span<const std::uint8_t> MappedFile::bytes() const noexcept {
    return {static_cast<const std::uint8_t*>(data_), size_};
}

std::vector<std::uint8_t> read_file(const fs::path& path, std::uintmax_t max_bytes) {
    std::uintmax_t size = 0;
    FileDescriptor file = open_regular(path, max_bytes, size);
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

// --- Output folders ---------------------------------------------------------------------------

namespace {

/// The files of an output folder, by path relative to it ('/'-separated): the size of a regular
/// file, nullopt for a folder.
using Manifest = std::map<std::string, std::optional<std::uintmax_t>>;

/// "out/" -> "out"; refuses a name that is no folder ("." or ".." would replace, and with
/// overwrite delete, a folder the user is standing in).
fs::path output_target(fs::path target) {
    if (target.filename().empty())
        target = target.parent_path();
    if (target.empty() || target.filename().empty() || target.filename() == "." ||
        target.filename() == ".." || target == target.root_path())
        fail(ErrorKind::output, "'{}' cannot be an output folder: name a new folder",
             target.string());
    return target;
}

/// The lock file of an output folder: `.NAME.lock` beside it.
fs::path lock_file_of(const fs::path& target) {
    std::string name = ".";  // appended piecewise, as in hidden_sibling()
    name += target.filename().string();
    name += ".lock";
    return target.parent_path() / name;
}

[[noreturn]] void fail_busy(const fs::path& target) {
    fail(ErrorKind::output,
         "another facetween run is writing {} now; wait for it to finish or choose another folder",
         target.string());
}

/// `path` absolute, with its symbolic links resolved as far as it exists.
fs::path resolved(const fs::path& path) {
    std::error_code ec;
    const fs::path absolute = fs::absolute(path, ec);
    if (ec)
        return path.lexically_normal();
    const fs::path canonical = fs::weakly_canonical(absolute, ec);
    return ec ? absolute.lexically_normal() : canonical;
}

/// True when `inner` is `outer` or lies inside it (both resolved).
bool is_within(const fs::path& inner, const fs::path& outer) {
    auto o = outer.begin();
    for (auto i = inner.begin(); o != outer.end(); ++o, ++i) {
        if (i == inner.end() || *i != *o)
            return o->empty() && std::next(o) == outer.end();  // "a/b/" holds "a/b"
    }
    return true;
}

/// The home folder of the user in the password database ("" when there is none).
std::string password_home() {
    std::vector<char> buffer(16384);
    passwd entry{};
    passwd* found = nullptr;
    if (::getpwuid_r(::getuid(), &entry, buffer.data(), buffer.size(), &found) != 0 || !found ||
        !found->pw_dir)
        return {};
    return found->pw_dir;
}

/// Refuses a `target` that is, or holds, a path the job must never replace.
void check_not_protected(const fs::path& target, const OutputFolderOptions& options) {
    const fs::path folder = resolved(target);
    const auto refuse_if_within = [&](const fs::path& path, const std::string& what) {
        if (path.empty() || !is_within(resolved(path), folder))
            return;
        fail(ErrorKind::output,
             "{} {} {}: facetween never replaces such a folder; choose a new folder for the output",
             target.string(), resolved(path) == folder ? "is" : "holds", what);
    };
    std::error_code ec;
    refuse_if_within(fs::current_path(ec), "the current folder");
    if (const char* home = std::getenv("HOME"); home && *home)
        refuse_if_within(home, fmt::format("your home folder {}", home));
    if (const std::string home = password_home(); !home.empty())
        refuse_if_within(home, fmt::format("your home folder {}", home));
    for (const fs::path& path : options.keep)
        refuse_if_within(path, fmt::format("{}, which this run reads", path.string()));
}

/// Everything under `dir` (not following links), except the marker at its top.
Manifest list_folder(const fs::path& dir) {
    Manifest files;
    for (const fs::directory_entry& entry : fs::recursive_directory_iterator(dir)) {
        const std::string name = entry.path().lexically_relative(dir).generic_string();
        if (name == output_marker_name)
            continue;
        if (entry.is_directory())
            files.emplace(name, std::nullopt);
        else
            files.emplace(name, entry.file_size());
    }
    return files;
}

/// The marker of `target`, parsed; Error(output) when it is missing or not facetween's.
Manifest read_marker(const fs::path& target) {
    const fs::path path = target / output_marker_name;
    std::error_code ec;
    if (!fs::is_regular_file(fs::symlink_status(path, ec)))
        fail(ErrorKind::output,
             "{} was not written by facetween (it has no {} file), so --force does not replace "
             "it; it is kept: choose a new folder, or empty it yourself",
             target.string(), output_marker_name);
    Manifest files;
    try {
        const std::vector<std::uint8_t> bytes = read_file(path, std::uintmax_t(1) << 24);
        const nlohmann::json doc = nlohmann::json::parse(bytes.begin(), bytes.end());
        if (doc.at("written_by") != "facetween")
            throw std::invalid_argument("written_by");
        for (const auto& [name, value] : doc.at("files").items()) {
            if (value == "folder")
                files.emplace(name, std::nullopt);
            else
                files.emplace(name, value.get<std::uintmax_t>());
        }
    } catch (const std::exception&) {
        fail(ErrorKind::output,
             "{}: its {} file is not one facetween wrote, so --force does not replace it; it is "
             "kept: choose a new folder",
             target.string(), output_marker_name);
    }
    return files;
}

/// What `target` (an existing folder) holds, when it may be replaced; Error(output) saying why
/// not otherwise.
Manifest replaceable_contents(const fs::path& target, const OutputFolderOptions& options) {
    std::error_code ec;
    const fs::file_status status = fs::symlink_status(target, ec);
    if (fs::is_symlink(status))
        fail(ErrorKind::output,
             "{} is a symbolic link; it is kept (facetween replaces only a folder it wrote): "
             "choose a new folder",
             target.string());
    if (!fs::is_directory(status))
        fail(ErrorKind::output, "{} exists and is not a folder; it is kept", target.string());
    check_not_protected(target, options);
    if (fs::is_empty(target, ec) && !ec)
        return {};
    const Manifest written = read_marker(target);
    try {
        for (const fs::directory_entry& entry : fs::recursive_directory_iterator(target)) {
            const std::string name = entry.path().lexically_relative(target).generic_string();
            if (name == output_marker_name)
                continue;
            const auto it = written.find(name);
            if (it == written.end())
                fail(ErrorKind::output,
                     "{} holds {}, which facetween did not write, so --force does not replace "
                     "it; it is kept: move that away or choose a new folder",
                     target.string(), name);
            const fs::file_status type = entry.symlink_status();
            const bool same = it->second
                                  ? fs::is_regular_file(type) && entry.file_size() == *it->second
                                  : fs::is_directory(type);
            if (!same)
                fail(ErrorKind::output,
                     "{}: {} has changed since facetween wrote it, so --force does not replace "
                     "the folder; it is kept: move it away or choose a new folder",
                     target.string(), name);
        }
    } catch (const fs::filesystem_error& e) {
        fail(ErrorKind::output, "cannot look into {}: {}; it is kept", target.string(),
             e.code().message());
    }
    return written;
}

/// Writes the marker listing everything in `dir`.
void write_marker(const fs::path& dir) {
    nlohmann::json files = nlohmann::json::object();
    for (const auto& [name, size] : list_folder(dir)) {
        if (size)
            files[name] = *size;
        else
            files[name] = "folder";
    }
    const nlohmann::json doc = {{"written_by", "facetween"}, {"format", 1}, {"files", files}};
    write_text_atomic(dir / output_marker_name, doc.dump(1) + "\n");
}

/// Deletes from `dir` (an earlier output, swapped out) the files its marker listed, then the
/// folder; anything else in it (something that appeared after the check) is kept, in the
/// folder renamed to `target.kept-XXXX`.
void remove_replaced(const fs::path& dir, const Manifest& files, const fs::path& target) {
    std::error_code ec;
    for (auto it = files.rbegin(); it != files.rend(); ++it)  // a folder's files before it
        fs::remove(dir / it->first, ec);
    fs::remove(dir / output_marker_name, ec);
    if (fs::remove(dir, ec) || !fs::exists(fs::symlink_status(dir, ec)))
        return;
    fs::path kept = target;
    kept += ".kept-" + random_suffix();
    fs::rename(dir, kept, ec);
}

}  // namespace

namespace {

/// check_output_folder() but for the lock (which the StagedDirectory asking holds itself).
void check_target(const fs::path& target, const OutputFolderOptions& options) {
    std::error_code ec;
    if (!fs::exists(fs::symlink_status(target, ec)))
        return;
    if (!options.overwrite)
        fail(ErrorKind::output, "{} already exists; choose another folder or pass --force",
             target.string());
    replaceable_contents(target, options);
}

}  // namespace

void check_output_folder(const fs::path& target_path, const OutputFolderOptions& options) {
    const fs::path target = output_target(target_path);
    // A run holding the target's lock now (see StagedDirectory): refused before any slow work.
    const FileDescriptor lock(::open(lock_file_of(target).c_str(), O_RDONLY | O_CLOEXEC));
    if (lock.fd >= 0 && ::flock(lock.fd, LOCK_EX | LOCK_NB) != 0 && errno == EWOULDBLOCK)
        fail_busy(target);
    check_target(target, options);
}

bool remove_stale_output(const fs::path& target_path) {
    const fs::path target = output_target(target_path);
    fs::path parent = target.parent_path();
    if (parent.empty())
        parent = ".";
    const fs::path lock_path = lock_file_of(target);
    const FileDescriptor lock(::open(lock_path.c_str(), O_RDWR | O_CLOEXEC));
    if (lock.fd < 0)
        return errno == ENOENT && remove_stale_partials(parent, target);
    if (::flock(lock.fd, LOCK_EX | LOCK_NB) != 0)
        return false;  // a live run holds it (or it cannot be locked): nothing is touched
    const bool removed = remove_stale_partials(parent, target);
    // While locked, as StagedDirectory's release() does: no other run holds this file.
    struct stat held {
    }, named{};
    if (::fstat(lock.fd, &held) == 0 && ::stat(lock_path.c_str(), &named) == 0 &&
        held.st_dev == named.st_dev && held.st_ino == named.st_ino) {
        ::unlink(lock_path.c_str());
        return true;
    }
    return removed;
}

StagedDirectory::StagedDirectory(fs::path target, const OutputFolderOptions& options)
    : target_(output_target(std::move(target))), options_(options) {
    check_output_folder(target_, options_);
    fs::path parent = target_.parent_path();
    if (parent.empty())
        parent = ".";
    OutputRegistry& r = registry();
    try {
        // The missing parents, outermost first, each registered as it is made.
        std::vector<fs::path> missing;
        std::error_code ec;
        for (fs::path p = parent; !p.empty() && !fs::exists(fs::symlink_status(p, ec));
             p = p.parent_path()) {
            missing.push_back(p);
            if (p == p.parent_path())
                break;
        }
        for (auto it = missing.rbegin(); it != missing.rend(); ++it) {
            std::lock_guard lock(r.mutex);
            const std::uint64_t id = register_output_locked(r, *it);
            if (::mkdir(it->c_str(), 0777) != 0) {
                const int error = errno;
                r.entries.erase(id);
                fail(ErrorKind::output, "cannot create {}: {}", it->string(), std::strerror(error));
            }
            r.entries.at(id).pending = false;
            r.entries.at(id).only_if_empty = true;
            created_parents_.emplace_back(*it, id);
        }
        lock_target();
        // Again, now that no other run can commit the target meanwhile.
        check_target(target_, options_);
        remove_stale_partials(parent, target_);
        staging_ = hidden_sibling(parent / target_.filename(), ".partial-");
        std::lock_guard lock(r.mutex);
        // Registered and created in one step, so a discard_output() sees it or it is never made.
        const std::uint64_t id = register_output_locked(r, staging_);
        if (::mkdir(staging_.c_str(), 0777) != 0) {
            const int error = errno;
            r.entries.erase(id);
            fail(ErrorKind::output, "cannot write into {}: {}", parent.string(),
                 std::strerror(error));
        }
        registration_ = id;
    } catch (...) {
        release();
        throw;
    }
}

void StagedDirectory::lock_target() {
    lock_path_ = lock_file_of(target_);
    OutputRegistry& r = registry();
    // A lock file unlinked by the run that held it between our open and our flock is retried.
    for (int attempt = 0; attempt < 16; ++attempt) {
        std::unique_lock lock(r.mutex);
        const std::uint64_t id = register_output_locked(r, lock_path_);
        r.entries.at(id).pending = false;
        const int fd = ::open(lock_path_.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0666);
        if (fd < 0) {
            const int error = errno;
            r.entries.erase(id);
            fail(ErrorKind::output, "cannot write into {}: {}", lock_path_.parent_path().string(),
                 std::strerror(error));
        }
        lock.unlock();
        if (::flock(fd, LOCK_EX | LOCK_NB) != 0) {
            const int error = errno;
            ::close(fd);
            unregister_output(id);
            if (error == EWOULDBLOCK)
                fail_busy(target_);
            fail(ErrorKind::output, "cannot lock {}: {}", lock_path_.string(),
                 std::strerror(error));
        }
        struct stat held {
        }, named{};
        if (::fstat(fd, &held) == 0 && ::stat(lock_path_.c_str(), &named) == 0 &&
            held.st_dev == named.st_dev && held.st_ino == named.st_ino) {
            lock_fd_ = fd;
            lock_registration_ = id;
            return;
        }
        ::close(fd);
        unregister_output(id);
    }
    fail(ErrorKind::output, "cannot lock {}: it keeps being replaced", lock_path_.string());
}

void StagedDirectory::release() noexcept {
    if (lock_fd_ >= 0) {
        ::unlink(lock_path_.c_str());  // while still locked: no other run holds this file
        ::close(lock_fd_);
        lock_fd_ = -1;
    }
    unregister_output(lock_registration_);
    lock_registration_ = 0;
    std::error_code ec;
    for (auto it = created_parents_.rbegin(); it != created_parents_.rend(); ++it) {
        if (!committed_)
            fs::remove(it->first, ec);  // rmdir: only while empty
        unregister_output(it->second);
    }
    created_parents_.clear();
}

StagedDirectory::~StagedDirectory() {
    if (!committed_) {
        std::error_code ec;
        fs::remove_all(staging_, ec);
    }
    unregister_output(registration_);
    release();
}

void StagedDirectory::commit() {
    if (committed_)
        fail(ErrorKind::internal, "{} was already committed", target_.string());
    write_marker(staging_);
    std::error_code ec;
    const bool exists = fs::exists(fs::symlink_status(target_, ec));
    if (exists && !options_.overwrite)
        fail(ErrorKind::output, "{} already exists; choose another folder or pass --force",
             target_.string());
    const Manifest replaced = exists ? replaceable_contents(target_, options_) : Manifest{};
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
    if (exists) {
        // One atomic swap: readers see the old folder or the new one, never neither.
        if (::renameat2(AT_FDCWD, staging_.c_str(), AT_FDCWD, target_.c_str(), RENAME_EXCHANGE) ==
            0) {
            done();
            lock.unlock();
            remove_replaced(staging_, replaced, target_);  // now holds the earlier result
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
        // The old folder is no discard_output() matter any more: only its listed files go.
        r.entries.erase(old_id);
        done();
        lock.unlock();
        remove_replaced(old, replaced, target_);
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
