#include "facetween/model/checksums.hpp"

#include <openssl/evp.h>

#include <algorithm>
#include <memory>

#include "facetween/core/error.hpp"
#include "facetween/io/files.hpp"

namespace facetween::model {
namespace fs = std::filesystem;
namespace {

constexpr std::size_t digest_hex_length = 64;

/// A line of an untrusted file, shortened and with control bytes replaced, for a message that
/// must stay on one line.
std::string printable(std::string_view line) {
    constexpr std::size_t shown = 80;
    std::string out;
    for (std::size_t i = 0; i < line.size() && i < shown; ++i) {
        const auto c = static_cast<unsigned char>(line[i]);
        out += c < 0x20 || c >= 0x7f ? '?' : static_cast<char>(c);
    }
    if (line.size() > shown)
        out += "...";
    return "\"" + out + "\"";
}

bool is_hex(char c) {
    return (c >= '0' && c <= '9') || (c >= 'a' && c <= 'f') || (c >= 'A' && c <= 'F');
}

std::string lowercase(std::string_view hex) {
    std::string out(hex);
    for (char& c : out)
        if (c >= 'A' && c <= 'F')
            c = static_cast<char>(c - 'A' + 'a');
    return out;
}

}  // namespace

std::string sha256_hex(std::span<const std::uint8_t> bytes) {
    const std::unique_ptr<EVP_MD_CTX, decltype(&EVP_MD_CTX_free)> context(EVP_MD_CTX_new(),
                                                                          &EVP_MD_CTX_free);
    unsigned char digest[EVP_MAX_MD_SIZE];
    unsigned int length = 0;
    if (!context || EVP_DigestInit_ex(context.get(), EVP_sha256(), nullptr) != 1 ||
        EVP_DigestUpdate(context.get(), bytes.data(), bytes.size()) != 1 ||
        EVP_DigestFinal_ex(context.get(), digest, &length) != 1 || length != 32)
        fail(ErrorKind::internal, "SHA-256: OpenSSL's digest failed");
    static constexpr char digits[] = "0123456789abcdef";
    std::string hex;
    hex.reserve(2 * length);
    for (unsigned int i = 0; i < length; ++i) {
        hex += digits[digest[i] >> 4];
        hex += digits[digest[i] & 0xf];
    }
    return hex;
}

Checksums parse_checksums(std::string_view text, const fs::path& file) {
    Checksums sums;
    sums.file = file;
    std::size_t line_number = 0;
    while (!text.empty()) {
        const std::size_t end = text.find('\n');
        std::string_view line = text.substr(0, end);
        text = end == std::string_view::npos ? std::string_view() : text.substr(end + 1);
        ++line_number;
        if (line.ends_with('\r'))
            line.remove_suffix(1);
        if (line.find_first_not_of(" \t") == std::string_view::npos)
            continue;
        // "<64 hex><space><space or *><name>": sha256sum's text and binary modes.
        const bool well_formed =
            line.size() > digest_hex_length + 2 &&
            std::all_of(line.begin(), line.begin() + digest_hex_length, is_hex) &&
            line[digest_hex_length] == ' ' &&
            (line[digest_hex_length + 1] == ' ' || line[digest_hex_length + 1] == '*');
        if (!well_formed)
            fail(ErrorKind::model,
                 "{}: line {}: expected \"<64 hex digits>  <file name>\" (sha256sum's format), "
                 "found {}; run scripts/setup.sh to write it again",
                 file.string(), line_number, printable(line));
        std::string name(line.substr(digest_hex_length + 2));
        if (name.starts_with("./"))  // as `sha256sum ./*` writes it
            name.erase(0, 2);
        const std::string digest = lowercase(line.substr(0, digest_hex_length));
        const auto [at, inserted] = sums.sha256.emplace(name, digest);
        if (!inserted && at->second != digest)
            fail(ErrorKind::model,
                 "{}: line {}: {} is listed twice with different checksums; run scripts/setup.sh "
                 "to write it again",
                 file.string(), line_number, printable(name));
    }
    if (sums.sha256.empty())
        fail(ErrorKind::model,
             "{}: lists no file (expected lines \"<64 hex digits>  <file name>\"); run "
             "scripts/setup.sh to write it again",
             file.string());
    return sums;
}

std::optional<Checksums> read_checksums(const fs::path& dir) {
    const fs::path file = dir / "SHA256SUMS";
    std::error_code ec;
    if (!fs::exists(fs::symlink_status(file, ec)))
        return std::nullopt;
    std::vector<std::uint8_t> bytes;
    try {
        bytes = io::read_file(file, std::uintmax_t(1) << 20);
    } catch (const Error& e) {
        fail(ErrorKind::model, "{} (the model's checksum file)", e.what());
    }
    return parse_checksums(
        std::string_view(reinterpret_cast<const char*>(bytes.data()), bytes.size()), file);
}

std::vector<std::uint8_t> read_model_file(const fs::path& path, std::uintmax_t max_bytes) {
    // The checksums first: a malformed SHA256SUMS is reported even when the file is missing.
    const std::optional<Checksums> sums = read_checksums(path.parent_path());
    std::vector<std::uint8_t> bytes;
    try {
        bytes = io::read_file(path, max_bytes);
    } catch (const Error& e) {
        fail(ErrorKind::model, "{} (model file; run scripts/setup.sh to install it)", e.what());
    }
    if (!sums)
        return bytes;
    const auto listed = sums->sha256.find(path.filename().string());
    if (listed == sums->sha256.end())
        return bytes;
    const std::string found = sha256_hex(bytes);
    if (found != listed->second)
        fail(ErrorKind::model,
             "{}: checksum mismatch (expected {}, found {}): the file is corrupt; run "
             "scripts/setup.sh to fetch it again (or, if it was changed on purpose, update its "
             "line in {})",
             path.string(), listed->second, found, sums->file.string());
    return bytes;
}

std::string describe(const ModelIntegrity& integrity) {
    std::string unlisted;
    for (const fs::path& path : integrity.unchecked)
        unlisted += (unlisted.empty() ? "" : ", ") + path.filename().string();
    if (integrity.checksums.empty())
        return fmt::format(
            "model folder {} has no SHA256SUMS: its {} files were not checked for corruption, "
            "only their values for plausibility (scripts/setup.sh installs the model with one)",
            integrity.unchecked.empty() ? std::string("?")
                                        : integrity.unchecked.front().parent_path().string(),
            integrity.unchecked.size());
    std::string line = fmt::format("model files checked against {}: {} matched",
                                   integrity.checksums.string(), integrity.verified.size());
    if (!unlisted.empty())
        line += fmt::format("; not listed there, so not checked: {}", unlisted);
    return line;
}

}  // namespace facetween::model
