// The compact cache of dlib's shape predictor: one file, a header that names its source (size,
// modification time, inode, SHA-256) and a hash of the payload, then the payload: the initial
// shape, every tree's splits and leaf values, every level's anchors and deltas, as raw 32-bit
// little-endian numbers. Mapped, hashed and parsed in place (the trees are used where they lie);
// anything that does not check out is ignored and the cache made again from the source.

#include "compact_predictor.hpp"

#include <sys/stat.h>

#include <algorithm>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <sstream>

#include <dlib/revision.h>

#include <fmt/format.h>
#include <openssl/evp.h>

#include "facetween/core/error.hpp"
#include "facetween/io/files.hpp"

namespace facetween::landmarks::detail {
namespace fs = std::filesystem;

namespace {

// 2: the four-lane payload hash (a cache of version 1 is made again).
constexpr char magic[8] = {'F', 'T', 'S', 'P', 'R', 'E', 'D', '2'};

/// What identifies the source file: a cache made from another file, or from this path before it
/// was replaced, does not match.
struct SourceKey {
    std::uint64_t size = 0;
    std::int64_t mtime_ns = 0;
    std::uint64_t inode = 0;
    bool operator==(const SourceKey&) const = default;
};

struct Header {
    char magic[8];
    SourceKey source;
    unsigned char source_sha256[32];
    std::uint64_t payload_bytes;
    std::uint64_t payload_hash;
};

SourceKey source_key(const fs::path& source) {
    struct stat st {};
    if (::stat(source.c_str(), &st) != 0)
        return {};
    return {static_cast<std::uint64_t>(st.st_size),
            static_cast<std::int64_t>(st.st_mtim.tv_sec) * 1'000'000'000 + st.st_mtim.tv_nsec,
            static_cast<std::uint64_t>(st.st_ino)};
}

/// A fast 64-bit hash of the payload: four lanes of 8 bytes each per 32-byte step (independent
/// multiply chains, so the 65 MB payload hashes in a few milliseconds), then the tail a byte at
/// a time. It finds a damaged or truncated cache; it is not a defence against someone who can
/// write the cache folder.
std::uint64_t payload_hash(const std::uint8_t* data, std::size_t size) {
    std::uint64_t lanes[4] = {0x9E3779B97F4A7C15ull ^ size, 0xC2B2AE3D27D4EB4Full,
                              0x165667B19E3779F9ull, 0x27D4EB2F165667C5ull};
    std::size_t i = 0;
    for (; i + 32 <= size; i += 32) {
        for (int k = 0; k < 4; ++k) {
            std::uint64_t w;
            std::memcpy(&w, data + i + 8 * k, 8);
            lanes[k] = (lanes[k] ^ w) * 0xFF51AFD7ED558CCDull;
            lanes[k] ^= lanes[k] >> 29;
        }
    }
    std::uint64_t h = lanes[0];
    for (int k = 1; k < 4; ++k)
        h = (h ^ lanes[k]) * 0xFF51AFD7ED558CCDull ^ (h >> 31);
    for (; i < size; ++i)
        h = (h ^ data[i]) * 0x100000001B3ull;
    return h ^ (h >> 32);
}

// --- Writing ---------------------------------------------------------------------------------

struct Writer {
    std::vector<std::uint8_t> bytes;
    void u32(unsigned long v) {
        if (v > 0xFFFFFFFFul)
            fail(ErrorKind::model, "shape predictor value {} does not fit the cache", v);
        const auto w = static_cast<std::uint32_t>(v);
        append(&w, 4);
    }
    void f32(float v) { append(&v, 4); }
    void append(const void* p, std::size_t n) {
        const auto* b = static_cast<const std::uint8_t*>(p);
        bytes.insert(bytes.end(), b, b + n);
    }
};

/// dlib's shape predictor as its deserializers give it.
struct DlibParts {
    dlib::matrix<float, 0, 1> initial_shape;
    std::vector<std::vector<dlib::impl::regression_tree>> forests;
    std::vector<std::vector<unsigned long>> anchor_idx;
    std::vector<std::vector<dlib::vector<float, 2>>> deltas;
};

/// Appends the payload of `p` to `w`.
void append_payload(const DlibParts& p, Writer& w) {
    w.u32(static_cast<unsigned long>(p.initial_shape.size()));
    for (long i = 0; i < p.initial_shape.size(); ++i)
        w.f32(p.initial_shape(i));
    w.u32(p.forests.size());
    for (std::size_t level = 0; level < p.forests.size(); ++level) {
        w.u32(p.forests[level].size());
        for (const dlib::impl::regression_tree& tree : p.forests[level]) {
            w.u32(tree.splits.size());
            for (const auto& s : tree.splits) {
                w.u32(s.idx1);
                w.u32(s.idx2);
                w.f32(s.thresh);
            }
            w.u32(tree.leaf_values.size());
            for (const auto& leaf : tree.leaf_values) {
                if (leaf.size() != p.initial_shape.size())
                    fail(ErrorKind::model, "shape predictor leaf of {} values for a shape of {}",
                         leaf.size(), p.initial_shape.size());
                w.append(&leaf(0), sizeof(float) * std::size_t(leaf.size()));
            }
        }
        w.u32(p.anchor_idx[level].size());
        for (unsigned long a : p.anchor_idx[level])
            w.u32(a);
        for (const auto& d : p.deltas[level]) {
            w.f32(d.x());
            w.f32(d.y());
        }
    }
}

bool sha256(const fs::path& path, unsigned char out[32]) {
    std::ifstream in(path, std::ios::binary);
    EVP_MD_CTX* ctx = EVP_MD_CTX_new();
    bool ok = in && ctx && EVP_DigestInit_ex(ctx, EVP_sha256(), nullptr) == 1;
    std::vector<char> buffer(1 << 20);
    while (ok && in) {
        in.read(buffer.data(), static_cast<std::streamsize>(buffer.size()));
        ok = EVP_DigestUpdate(ctx, buffer.data(), static_cast<std::size_t>(in.gcount())) == 1;
    }
    unsigned int length = 0;
    ok = ok && in.eof() && EVP_DigestFinal_ex(ctx, out, &length) == 1 && length == 32;
    EVP_MD_CTX_free(ctx);
    return ok;
}

/// The cache file's bytes for `predictor`: a header (the source's `key`, the payload's size and
/// hash; the source's SHA-256 left to add_source_checksum), then the payload.
std::vector<std::uint8_t> cache_file(const SourceKey& key, const DlibParts& predictor) {
    Writer w;
    w.bytes.resize(sizeof(Header));
    append_payload(predictor, w);
    Header header{};
    std::memcpy(header.magic, magic, sizeof magic);
    header.source = key;
    header.payload_bytes = w.bytes.size() - sizeof header;
    header.payload_hash = payload_hash(w.bytes.data() + sizeof header, header.payload_bytes);
    std::memcpy(w.bytes.data(), &header, sizeof header);
    return std::move(w.bytes);
}

/// The SHA-256 of `source` into the header of cache `file` (it names the file the cache was
/// made from); false when it cannot be taken.
bool add_source_checksum(std::vector<std::uint8_t>& file, const fs::path& source) {
    Header header{};
    std::memcpy(&header, file.data(), sizeof header);
    if (!sha256(source, header.source_sha256))
        return false;
    std::memcpy(file.data(), &header, sizeof header);
    return true;
}

/// Writes the cache; false when it cannot be (a read-only cache folder: only slower starts).
bool write_cache(const fs::path& cache, const std::vector<std::uint8_t>& file) {
    try {
        std::error_code ec;
        fs::create_directories(cache.parent_path(), ec);
        io::write_file_atomic(cache, file);
        return true;
    } catch (const Error&) {
        return false;
    }
}

// --- Reading ---------------------------------------------------------------------------------

/// A bounds-checked cursor over the payload; any overrun makes the whole cache invalid.
struct Reader {
    const std::uint8_t* p;
    const std::uint8_t* end;
    bool ok = true;
    std::uint32_t u32() {
        std::uint32_t v = 0;
        take(&v, 4);
        return v;
    }
    float f32() {
        float v = 0;
        take(&v, 4);
        return v;
    }
    void take(void* out, std::size_t n) {
        if (!ok || std::size_t(end - p) < n) {
            ok = false;
            std::memset(out, 0, n);
            return;
        }
        std::memcpy(out, p, n);
        p += n;
    }
    /// Where the next `n` bytes are, passed over (nullptr, and the cache invalid, past the end).
    const std::uint8_t* skip(std::size_t n) {
        if (!ok || std::size_t(end - p) < n) {
            ok = false;
            return nullptr;
        }
        const std::uint8_t* here = p;
        p += n;
        return here;
    }
    /// A count that the rest of the payload can hold at `bytes_each` bytes per element.
    std::uint32_t count(std::size_t bytes_each) {
        const std::uint32_t n = u32();
        if (bytes_each > 0 && std::size_t(end - p) / bytes_each < n)
            ok = false;
        return ok ? n : 0;
    }
};

}  // namespace

std::unique_ptr<CompactPredictor> CompactPredictor::parse(std::shared_ptr<const void> storage,
                                                          std::span<const std::uint8_t> payload) {
    Reader r{payload.data(), payload.data() + payload.size()};
    auto p = std::make_unique<CompactPredictor>();
    p->storage_ = std::move(storage);
    const std::uint32_t dims = r.count(4);
    if (dims == 0 || dims % 2 != 0)
        return nullptr;
    p->initial_shape_.set_size(dims);
    for (std::uint32_t i = 0; i < dims; ++i)
        p->initial_shape_(i) = r.f32();
    const std::uint32_t levels = r.count(4);
    p->forests_.resize(levels);
    p->anchor_idx_.resize(levels);
    p->deltas_.resize(levels);
    for (std::uint32_t level = 0; level < levels && r.ok; ++level) {
        p->forests_[level].resize(r.count(8));
        std::uint32_t largest_feature = 0;
        bool any_split = false;
        for (Tree& tree : p->forests_[level]) {
            tree.split_count = r.count(12);
            tree.splits = r.skip(12 * std::size_t(tree.split_count));
            for (std::uint32_t i = 0; i < tree.split_count && r.ok; ++i) {
                std::uint32_t idx[2];
                std::memcpy(idx, tree.splits + 12 * std::size_t(i), 8);
                largest_feature = std::max({largest_feature, idx[0], idx[1]});
                any_split = true;
            }
            const std::uint32_t leaves = r.count(4 * std::size_t(dims));
            if (!r.ok || leaves != tree.split_count + 1)
                return nullptr;
            tree.leaves = r.skip(4 * std::size_t(dims) * leaves);
        }
        const std::uint32_t anchors = r.count(12);
        p->anchor_idx_[level].resize(anchors);
        for (unsigned long& a : p->anchor_idx_[level]) {
            a = r.u32();
            if (a >= dims / 2)
                return nullptr;
        }
        p->deltas_[level].resize(anchors);
        for (auto& d : p->deltas_[level]) {
            d.x() = r.f32();
            d.y() = r.f32();
        }
        // Every split must read features that exist.
        if (any_split && largest_feature >= anchors)
            return nullptr;
    }
    if (!r.ok || r.p != r.end)
        return nullptr;
    return p;
}

std::unique_ptr<CompactPredictor> CompactPredictor::parse(
    std::shared_ptr<const io::MappedFile> file, std::span<const std::uint8_t> payload) {
    std::unique_ptr<CompactPredictor> p = parse(std::shared_ptr<const void>(file), payload);
    if (p)
        p->mapped_ = std::move(file);
    return p;
}

namespace {

/// The cache at `cache`, mapped, when it is intact and made from the source with `key`.
std::unique_ptr<CompactPredictor> read_cache(const fs::path& cache, const SourceKey& key) {
    std::shared_ptr<io::MappedFile> file;
    try {
        file = std::make_shared<io::MappedFile>(cache);
    } catch (const Error&) {
        return nullptr;
    }
    const std::span<const std::uint8_t> bytes = file->bytes();
    Header header{};
    if (bytes.size() < sizeof header)
        return nullptr;
    std::memcpy(&header, bytes.data(), sizeof header);
    const std::span<const std::uint8_t> payload = bytes.subspan(sizeof header);
    if (std::memcmp(header.magic, magic, sizeof magic) != 0 || !(header.source == key) ||
        header.payload_bytes != payload.size() ||
        header.payload_hash != payload_hash(payload.data(), payload.size()))
        return nullptr;
    // The hash read all 65 MB; a detection needs the splits and one leaf per tree.
    file->release_pages();
    return CompactPredictor::parse(std::shared_ptr<const io::MappedFile>(std::move(file)), payload);
}

}  // namespace

namespace {

/// The cache folder: $FACETWEEN_PREDICTOR_CACHE ("0": none), else the user's cache.
fs::path cache_dir() {
    fs::path dir;
    if (const char* env = std::getenv("FACETWEEN_PREDICTOR_CACHE"); env && *env) {
        if (std::string_view(env) != "0")
            dir = env;
    } else if (const char* cache = std::getenv("XDG_CACHE_HOME"); cache && *cache) {
        dir = fs::path(cache) / "facetween" / "predictor";
    } else if (const char* home = std::getenv("HOME"); home && *home) {
        dir = fs::path(home) / ".cache" / "facetween" / "predictor";
    }
    return dir;
}

}  // namespace

fs::path cache_path(const fs::path& source) {
    const fs::path dir = cache_dir();
    if (dir.empty())
        return {};
    std::error_code ec;
    const std::string absolute = fs::absolute(source, ec).lexically_normal().string();
    const auto* bytes = reinterpret_cast<const std::uint8_t*>(absolute.data());
    return dir / fmt::format("{}-{:016x}.ftsp", source.stem().string(),
                             payload_hash(bytes, absolute.size()));
}

namespace {

/// dlib's file `source` through dlib's own deserializers; Error(model) when it is not one.
DlibParts read_dlib(const fs::path& source) {
    DlibParts p;
    try {
        std::ifstream in(source, std::ios::binary);
        if (!in)
            fail(ErrorKind::model, "cannot open {}", source.string());
        // dlib's own deserializers, in the order of dlib::deserialize(shape_predictor&).
        int version = 0;
        dlib::deserialize(version, in);
        if (version != 1)
            throw dlib::serialization_error(fmt::format("format version {}, expected 1", version));
        dlib::deserialize(p.initial_shape, in);
        dlib::deserialize(p.forests, in);
        dlib::deserialize(p.anchor_idx, in);
        dlib::deserialize(p.deltas, in);
    } catch (const Error&) {
        throw;
    } catch (const std::exception& e) {
        fail(ErrorKind::model,
             "{} is not a valid dlib shape predictor ({}); reinstall libdlib-data", source.string(),
             e.what());
    }
    if (p.initial_shape.size() % 2 != 0 || p.anchor_idx.size() != p.forests.size() ||
        p.deltas.size() != p.forests.size())
        fail(ErrorKind::model, "{} is not a valid dlib shape predictor (inconsistent parts)",
             source.string());
    for (std::size_t level = 0; level < p.forests.size(); ++level) {
        if (p.anchor_idx[level].size() != p.deltas[level].size())
            fail(ErrorKind::model, "{} is not a valid dlib shape predictor (level {})",
                 source.string(), level);
    }
    return p;
}

}  // namespace

std::unique_ptr<CompactPredictor> load_predictor(const fs::path& source, LoadNote* note) {
    const fs::path cache = cache_path(source);
    const SourceKey key = source_key(source);
    if (!cache.empty()) {
        if (auto predictor = read_cache(cache, key)) {
            if (note)
                note->how = fmt::format("landmark model from its compact cache {}", cache.string());
            return predictor;
        }
    }
    // The cache's bytes serve this process too: one format, one parser.
    auto file = std::make_shared<std::vector<std::uint8_t>>(cache_file(key, read_dlib(source)));
    const bool written =
        !cache.empty() && add_source_checksum(*file, source) && write_cache(cache, *file);
    const std::span<const std::uint8_t> payload =
        std::span<const std::uint8_t>(*file).subspan(sizeof(Header));
    auto predictor = CompactPredictor::parse(file, payload);
    if (!predictor)
        fail(ErrorKind::model, "{} is not a valid dlib shape predictor (inconsistent trees)",
             source.string());
    if (note)
        note->how = cache.empty()
                        ? fmt::format("landmark model read from {} (cache off)", source.string())
                    : written ? fmt::format(
                                    "landmark model read from {}; its compact cache {} "
                                    "written for the next start",
                                    source.string(), cache.string())
                              : fmt::format(
                                    "landmark model read from {}; its cache {} could "
                                    "not be written",
                                    source.string(), cache.string());
    return predictor;
}

dlib::frontal_face_detector load_face_detector() {
    const fs::path dir = cache_dir();
    const fs::path cache =
        dir.empty() ? fs::path()
                    : dir / fmt::format("frontal_face_detector-dlib{}.{}.{}.ftfd",
                                        DLIB_MAJOR_VERSION, DLIB_MINOR_VERSION, DLIB_PATCH_VERSION);
    // The file: the magic, the length and hash of the rest, then dlib's own serialization.
    constexpr char detector_magic[8] = {'F', 'T', 'F', 'D', 'E', 'T', 'C', '1'};
    constexpr std::size_t header = 8 + 8 + 8;
    dlib::frontal_face_detector detector;
    if (!cache.empty()) {
        try {
            const std::vector<std::uint8_t> file = io::read_file(cache, std::uintmax_t(64) << 20);
            std::uint64_t size = 0, hash = 0;
            if (file.size() > header && std::memcmp(file.data(), detector_magic, 8) == 0) {
                std::memcpy(&size, file.data() + 8, 8);
                std::memcpy(&hash, file.data() + 16, 8);
            }
            if (size == file.size() - header && size > 0 &&
                hash == payload_hash(file.data() + header, size)) {
                std::istringstream in(std::string(file.begin() + header, file.end()));
                dlib::deserialize(detector, in);
                return detector;
            }
        } catch (const std::exception&) {
            // missing or damaged: built below, and the cache written again
        }
    }
    detector = dlib::get_frontal_face_detector();
    if (cache.empty())
        return detector;
    std::ostringstream out;
    dlib::serialize(detector, out);
    const std::string bytes = out.str();
    std::vector<std::uint8_t> file(header + bytes.size());
    const std::uint64_t size = bytes.size();
    std::memcpy(file.data(), detector_magic, 8);
    std::memcpy(file.data() + 8, &size, 8);
    std::memcpy(file.data() + header, bytes.data(), bytes.size());
    const std::uint64_t hash = payload_hash(file.data() + header, size);
    std::memcpy(file.data() + 16, &hash, 8);
    try {
        std::error_code ec;
        fs::create_directories(cache.parent_path(), ec);
        io::write_file_atomic(cache, file);
    } catch (const Error&) {
        // a cache that cannot be written: only a slower next start
    }
    return detector;
}

}  // namespace facetween::landmarks::detail
