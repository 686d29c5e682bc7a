#include "facetween/io/files.hpp"

#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <random>
#include <system_error>

#include "facetween/core/error.hpp"

namespace facetween::io {
namespace fs = std::filesystem;

namespace {

std::string random_suffix() {
    static thread_local std::mt19937_64 rng{std::random_device{}() ^
                                            static_cast<std::uint64_t>(::getpid())};
    return fmt::format("{:012x}", rng() & 0xffffffffffffULL);
}

}  // namespace

std::vector<std::uint8_t> read_file(const fs::path& path, std::uintmax_t max_bytes) {
    std::error_code ec;
    const fs::file_status status = fs::status(path, ec);
    if (ec || !fs::exists(status)) {
        if (ec && ec != std::errc::no_such_file_or_directory) {
            fail(ErrorKind::input, "cannot open {}: {}", path.string(), ec.message());
        }
        fail(ErrorKind::input, "{}: no such file", path.string());
    }
    if (fs::is_directory(status)) {
        fail(ErrorKind::input, "{} is a directory, not a file", path.string());
    }
    std::FILE* file = std::fopen(path.c_str(), "rb");
    if (!file) {
        fail(ErrorKind::input, "cannot open {}: {}", path.string(), std::strerror(errno));
    }
    std::vector<std::uint8_t> bytes;
    std::uint8_t buffer[1 << 16];
    std::size_t got = 0;
    while ((got = std::fread(buffer, 1, sizeof buffer, file)) > 0) {
        if (bytes.size() + got > max_bytes) {
            std::fclose(file);
            fail(ErrorKind::input, "{} is larger than {} bytes", path.string(), max_bytes);
        }
        bytes.insert(bytes.end(), buffer, buffer + got);
    }
    const bool failed = std::ferror(file) != 0;
    std::fclose(file);
    if (failed) {
        fail(ErrorKind::input, "cannot read {}: {}", path.string(), std::strerror(errno));
    }
    return bytes;
}

void write_file_atomic(const fs::path& path, std::span<const std::uint8_t> bytes) {
    const fs::path temp = path.parent_path() / (path.filename().string() + ".tmp-" + random_suffix());
    std::FILE* file = std::fopen(temp.c_str(), "wb");
    if (!file) {
        fail(ErrorKind::output, "cannot write {}: {}", path.string(), std::strerror(errno));
    }
    const bool wrote = bytes.empty() || std::fwrite(bytes.data(), 1, bytes.size(), file) == bytes.size();
    const int saved_errno = errno;
    const bool closed = std::fclose(file) == 0;
    if (!wrote || !closed) {
        std::remove(temp.c_str());
        fail(ErrorKind::output, "cannot write {}: {}", path.string(), std::strerror(saved_errno));
    }
    std::error_code ec;
    fs::rename(temp, path, ec);
    if (ec) {
        std::remove(temp.c_str());
        fail(ErrorKind::output, "cannot write {}: {}", path.string(), ec.message());
    }
}

void write_text_atomic(const fs::path& path, const std::string& text) {
    write_file_atomic(path, std::span(reinterpret_cast<const std::uint8_t*>(text.data()), text.size()));
}

StagedDirectory::StagedDirectory(fs::path target, bool overwrite)
    : target_(std::move(target)), overwrite_(overwrite) {
    std::error_code ec;
    if (target_.filename().empty()) {
        target_ = target_.parent_path();
    }
    if (fs::exists(target_, ec) && !overwrite_) {
        fail(ErrorKind::output, "{} already exists; choose another folder or pass --force",
             target_.string());
    }
    fs::path parent = target_.parent_path();
    if (parent.empty()) {
        parent = ".";
    }
    if (!fs::is_directory(parent, ec)) {
        fs::create_directories(parent, ec);
        if (ec) {
            fail(ErrorKind::output, "cannot create {}: {}", parent.string(), ec.message());
        }
    }
    staging_ = parent / ("." + target_.filename().string() + ".partial-" + random_suffix());
    if (!fs::create_directory(staging_, ec) || ec) {
        fail(ErrorKind::output, "cannot write into {}: {}", parent.string(),
             ec ? ec.message() : std::string("folder exists"));
    }
}

StagedDirectory::~StagedDirectory() {
    if (!committed_) {
        std::error_code ec;
        fs::remove_all(staging_, ec);
    }
}

void StagedDirectory::commit() {
    std::error_code ec;
    fs::path old;
    if (fs::exists(target_, ec)) {
        if (!overwrite_) {
            fail(ErrorKind::output, "{} already exists; choose another folder or pass --force",
                 target_.string());
        }
        // Keep the earlier result until the new one is in place.
        old = target_.parent_path() / ("." + target_.filename().string() + ".old-" + random_suffix());
        fs::rename(target_, old, ec);
        if (ec) {
            fail(ErrorKind::output, "cannot replace {}: {}", target_.string(), ec.message());
        }
    }
    fs::rename(staging_, target_, ec);
    if (ec) {
        if (!old.empty()) {
            std::error_code restore_ec;
            fs::rename(old, target_, restore_ec);
        }
        fail(ErrorKind::output, "cannot move results into {}: {}", target_.string(), ec.message());
    }
    committed_ = true;
    if (!old.empty()) {
        fs::remove_all(old, ec);
    }
}

}  // namespace facetween::io
