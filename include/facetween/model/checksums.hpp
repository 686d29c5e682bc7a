#pragma once
// Integrity of the model files: a model folder's SHA256SUMS (the format of sha256sum, written by
// scripts/setup.sh and shipped with the shared model folder) and the reader that checks every
// model file against it as it is loaded.

#include <cstdint>
#include <filesystem>
#include <map>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace facetween::model {

/// The SHA-256 digest of `bytes` as 64 lowercase hexadecimal digits (OpenSSL's EVP
/// implementation). Throws Error(internal) only if OpenSSL itself fails.
std::string sha256_hex(std::span<const std::uint8_t> bytes);

/// The expected digests of a model folder's files, as listed by its SHA256SUMS.
struct Checksums {
    std::filesystem::path file;                 ///< the SHA256SUMS they were read from
    std::map<std::string, std::string> sha256;  ///< file name -> 64 lowercase hex digits
};

/// Parses the text of a SHA256SUMS file in sha256sum's format: one "<64 hex digits>  <name>"
/// line per file ("<hex> *<name>" for binary mode also accepted; CRLF line ends and blank lines
/// are allowed). Names are plain file names of the folder (a leading "./" is dropped) and are
/// matched exactly; lines with sha256sum's backslash escaping are refused. `file` is used in
/// messages. Throws Error(model) naming `file` on a malformed line (with its number), a name
/// listed twice with different digests, or a text listing no file.
Checksums parse_checksums(std::string_view text, const std::filesystem::path& file);

/// The parsed `dir`/SHA256SUMS, or nullopt when the folder has none. Throws Error(model) naming
/// it when it exists but cannot be read, is larger than 1 MiB, or is malformed (parse_checksums).
std::optional<Checksums> read_checksums(const std::filesystem::path& dir);

/// Reads the model file `path` (at most `max_bytes`) and, when the SHA256SUMS of its folder lists
/// its name, compares the SHA-256 of the bytes read with the listed one. The bytes are hashed
/// as read (no second read), so what is parsed is what was checked. A folder without SHA256SUMS,
/// or a file it does not list, is read unchecked (FaceModel::integrity records which). Throws
/// Error(model) naming the file when it is missing or unreadable, when the folder's SHA256SUMS
/// is malformed, and on a mismatch: "<path>: checksum mismatch (expected ..., found ...): the
/// file is corrupt; ...".
std::vector<std::uint8_t> read_model_file(const std::filesystem::path& path,
                                          std::uintmax_t max_bytes = std::uintmax_t(1) << 30);

/// How the files of a loaded model folder were checked (load_face_model fills it).
struct ModelIntegrity {
    std::filesystem::path checksums;               ///< the SHA256SUMS used; empty when none
    std::vector<std::filesystem::path> verified;   ///< files read whose SHA-256 matched it
    std::vector<std::filesystem::path> unchecked;  ///< files read that no SHA256SUMS lists
};

/// One line for the user saying what was checked: "model files checked against DIR/SHA256SUMS:
/// 5 matched", or that the folder has no SHA256SUMS (the values were only checked for
/// plausibility; scripts/setup.sh writes one), naming any unlisted file.
std::string describe(const ModelIntegrity& integrity);

}  // namespace facetween::model
