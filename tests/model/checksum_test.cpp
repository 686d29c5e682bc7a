// Integrity of the model files: SHA256SUMS parsing, every file the model loader reads checked
// against it (one byte flipped at several places is Error(model) naming the file), a folder
// without it loading with the values still checked for plausibility, and those checks on each
// field of the shape and blendshape files.

#include <cstring>
#include <limits>

#include <gtest/gtest.h>

#include "facetween/core/error.hpp"
#include "facetween/model/checksums.hpp"
#include "facetween/model/face_model.hpp"
#include "test_support.hpp"

namespace facetween::model {
namespace {
namespace fs = std::filesystem;
using test::model_dir;

/// Expects `body` to throw Error(model) whose message contains every one of `needles`.
template <typename F>
void expect_model_error(F&& body, std::initializer_list<std::string> needles) {
    try {
        body();
        ADD_FAILURE() << "no error thrown (expected one mentioning '" << *needles.begin() << "')";
    } catch (const Error& e) {
        EXPECT_EQ(e.kind(), ErrorKind::model) << e.what();
        const std::string what = e.what();
        EXPECT_EQ(what.find('\n'), std::string::npos) << "more than one line: " << what;
        for (const std::string& needle : needles)
            EXPECT_NE(what.find(needle), std::string::npos) << "no '" << needle << "' in " << what;
    }
}

std::span<const std::uint8_t> span_of(const std::string& s) {
    return {reinterpret_cast<const std::uint8_t*>(s.data()), s.size()};
}

TEST(Sha256, MatchesTheStandardTestVectors) {
    EXPECT_EQ(sha256_hex({}), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
    EXPECT_EQ(sha256_hex(span_of("abc")),
              "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
    EXPECT_EQ(sha256_hex(span_of(std::string(1000000, 'a'))),
              "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0");
}

const std::string digest_a(64, 'a');
const std::string digest_b = "0123456789ABCDEF0123456789abcdef0123456789abcdef0123456789abcdef";

TEST(ParseChecksums, ReadsSha256sumsTextAndBinaryLines) {
    const Checksums sums =
        parse_checksums(digest_a + "  one.bin\r\n\n   \n" + digest_b + " *two words.txt\n" +
                            digest_a + "  one.bin\n" + digest_b + "  ./three.json\n",
                        "dir/SHA256SUMS");
    EXPECT_EQ(sums.file, fs::path("dir/SHA256SUMS"));
    ASSERT_EQ(sums.sha256.size(), 3u);
    EXPECT_EQ(sums.sha256.count("three.json"), 1u);
    EXPECT_EQ(sums.sha256.at("one.bin"), digest_a);
    // Upper-case digits are read as lower case, the name taken as it stands.
    EXPECT_EQ(sums.sha256.at("two words.txt"),
              "0123456789abcdef0123456789abcdef0123456789abcdef0123456789abcdef");
}

TEST(ParseChecksums, RefusesMalformedTextNamingTheFileAndLine) {
    const std::string ok = digest_a + "  one.bin\n";
    for (const std::string& bad : {
             std::string("garbage\n"),
             digest_a.substr(1) + "  short.bin\n",    // 63 digits
             digest_a + " one_space.bin\n",           // one space
             digest_a + "  \n",                       // no name
             digest_a.substr(1) + "g  nonhex.bin\n",  // not a hex digit
             "\\" + digest_a + "  escaped\\nname\n",  // sha256sum's escaping
             std::string("\x01\xff binary\n"),
         })
        expect_model_error([&] { parse_checksums(ok + bad, "d/SHA256SUMS"); },
                           {"d/SHA256SUMS: line 2", "sha256sum"});
    expect_model_error([&] { parse_checksums(ok + digest_b + "  one.bin\n", "d/SHA256SUMS"); },
                       {"d/SHA256SUMS: line 2", "listed twice"});
    expect_model_error([&] { parse_checksums("\n\n", "d/SHA256SUMS"); },
                       {"d/SHA256SUMS", "lists no file"});
    expect_model_error([&] { parse_checksums("", "d/SHA256SUMS"); }, {"lists no file"});
}

/// The files load_face_model reads.
const std::vector<std::string> model_files = {
    "sfm_shape_3448.bin", "expression_blendshapes_3448.bin", "ibug_to_sfm.txt",
    "sfm_model_contours.json", "sfm_3448_edge_topology.json"};

/// Byte offset of the float in the middle of sfm_shape_3448.bin (a basis entry, 0.0077) and of
/// its most significant byte: flipping that one (xor 0xff) makes it -2020.07.
constexpr std::size_t basis_at = 4 + 8 + 10344 * 4 + 8;
constexpr std::size_t middle_float = 2784392 / 2 - (2784392 / 2 - basis_at) % 4;
constexpr std::size_t middle_float_top_byte = middle_float + 3;

/// A copy of the model folder with the shared SHA256SUMS (which also lists files the loader
/// does not need and that are not copied), to corrupt one byte at a time.
class ModelIntegrityTest : public ::testing::Test {
protected:
    void SetUp() override {
        FACETWEEN_REQUIRE_DATA(model_dir() / "SHA256SUMS");
        for (const std::string& name : model_files)
            fs::copy_file(model_dir() / name, dir / name);
        fs::copy_file(model_dir() / "SHA256SUMS", dir / "SHA256SUMS");
    }
    /// Flips (xor 0xff) the byte at `at` of the copy of `name`.
    void flip(const std::string& name, std::size_t at) {
        std::string bytes = test::read_bytes(dir / name);
        ASSERT_LT(at, bytes.size());
        bytes[at] = static_cast<char>(bytes[at] ^ 0xff);
        test::write_bytes(dir / name, bytes);
    }
    /// Replaces the first `from` in the copy of `name` by `to` (same length: the file stays
    /// well-formed).
    void change(const std::string& name, const std::string& from, const std::string& to) {
        std::string text = test::read_bytes(dir / name);
        const std::size_t at = text.find(from);
        ASSERT_NE(at, std::string::npos) << from;
        text.replace(at, from.size(), to);
        test::write_bytes(dir / name, text);
    }
    void restore(const std::string& name) {
        fs::copy_file(model_dir() / name, dir / name, fs::copy_options::overwrite_existing);
    }
    test::TempDir dir;
};

TEST_F(ModelIntegrityTest, TheIntactCopyLoadsWithEveryFileVerified) {
    // A file listed but not needed is not read: a corrupt one is no error.
    test::write_bytes(dir / "sfm_reference_symmetry.txt", "not what SHA256SUMS says\n");
    const FaceModel face = load_face_model(dir.path());
    EXPECT_EQ(face.model.vertex_count(), 3448);
    EXPECT_EQ(face.integrity.checksums, dir / "SHA256SUMS");
    EXPECT_EQ(face.integrity.verified.size(), model_files.size());
    EXPECT_TRUE(face.integrity.unchecked.empty());
    const std::string line = describe(face.integrity);
    EXPECT_NE(line.find("5 matched"), std::string::npos) << line;
    EXPECT_NE(line.find((dir / "SHA256SUMS").string()), std::string::npos) << line;
}

TEST_F(ModelIntegrityTest, OneByteFlippedAnywhereIsACorruptFileNamed) {
    struct Case {
        std::string file;
        std::size_t at;
    };
    // The basis entry that became -2020; the middle of the blendshapes (a low mantissa byte:
    // a small change no plausibility check can see); the ends of both files; a byte of the
    // landmark mapping's comment and one of the topology JSON.
    const std::vector<Case> cases = {
        {"sfm_shape_3448.bin", middle_float_top_byte},
        {"sfm_shape_3448.bin", 2784392 - 1},
        {"expression_blendshapes_3448.bin", 248400 / 2},
        {"expression_blendshapes_3448.bin", 248400 - 1},
        {"ibug_to_sfm.txt", 0},
        {"sfm_model_contours.json", 100},
        {"sfm_3448_edge_topology.json", 1861240 / 2},
    };
    for (const Case& c : cases) {
        SCOPED_TRACE(c.file + " byte " + std::to_string(c.at));
        flip(c.file, c.at);
        expect_model_error([&] { load_face_model(dir.path()); },
                           {(dir / c.file).string() + ": checksum mismatch", "expected ", "found ",
                            "corrupt", "scripts/setup.sh"});
        restore(c.file);
    }
    // Changes that leave a valid file with other values: only the checksum sees them.
    change("ibug_to_sfm.txt", "31 =   114", "31 =   115");
    expect_model_error([&] { load_face_model(dir.path()); },
                       {(dir / "ibug_to_sfm.txt").string() + ": checksum mismatch"});
    restore("ibug_to_sfm.txt");
    change("sfm_3448_edge_topology.json", "\"value0\": 193", "\"value0\": 194");
    expect_model_error([&] { load_face_model(dir.path()); },
                       {"sfm_3448_edge_topology.json: checksum mismatch"});
    restore("sfm_3448_edge_topology.json");
    EXPECT_NO_THROW(load_face_model(dir.path()));
}

TEST_F(ModelIntegrityTest, TheSingleFileReadersCheckTheirFolderToo) {
    // bench loads other resolutions file by file.
    flip("expression_blendshapes_3448.bin", 1000);
    expect_model_error([&] { load_blendshapes(dir / "expression_blendshapes_3448.bin"); },
                       {"expression_blendshapes_3448.bin: checksum mismatch"});
    flip("sfm_shape_3448.bin", 5000);
    expect_model_error([&] { load_morphable_model(dir / "sfm_shape_3448.bin"); },
                       {"sfm_shape_3448.bin: checksum mismatch"});
}

TEST_F(ModelIntegrityTest, WithoutSha256sumsTheFolderLoadsUnchecked) {
    fs::remove(dir / "SHA256SUMS");
    const FaceModel face = load_face_model(dir.path());
    EXPECT_EQ(face.model.vertex_count(), 3448);
    EXPECT_TRUE(face.integrity.checksums.empty());
    EXPECT_TRUE(face.integrity.verified.empty());
    EXPECT_EQ(face.integrity.unchecked.size(), model_files.size());
    const std::string line = describe(face.integrity);
    EXPECT_NE(line.find("no SHA256SUMS"), std::string::npos) << line;
    EXPECT_NE(line.find(dir.path().string()), std::string::npos) << line;
}

TEST_F(ModelIntegrityTest, WithoutSha256sumsAnImpossibleValueIsStillRefused) {
    fs::remove(dir / "SHA256SUMS");
    flip("sfm_shape_3448.bin", middle_float_top_byte);
    // Basis entry 337700 = component 32, row 6692 = vertex 2230, z.
    expect_model_error(
        [&] { load_face_model(dir.path()); },
        {(dir / "sfm_shape_3448.bin").string() + ": shape.basis: component 32",
         "-2020.07 at vertex 2230 z", "orthonormal", "at byte " + std::to_string(middle_float)});
}

TEST_F(ModelIntegrityTest, AFileSha256sumsDoesNotListIsReadUncheckedAndNamed) {
    test::write_bytes(dir / "SHA256SUMS",
                      sha256_hex(span_of(test::read_bytes(dir / "sfm_shape_3448.bin"))) +
                          "  sfm_shape_3448.bin\n");
    const FaceModel face = load_face_model(dir.path());
    ASSERT_EQ(face.integrity.verified.size(), 1u);
    EXPECT_EQ(face.integrity.verified.front(), dir / "sfm_shape_3448.bin");
    EXPECT_EQ(face.integrity.unchecked.size(), model_files.size() - 1);
    const std::string line = describe(face.integrity);
    EXPECT_NE(line.find("1 matched"), std::string::npos) << line;
    EXPECT_NE(line.find("not checked: expression_blendshapes_3448.bin"), std::string::npos) << line;
}

TEST_F(ModelIntegrityTest, AMalformedSha256sumsIsAModelErrorNamingIt) {
    test::write_bytes(dir / "SHA256SUMS", "this is not a checksum list\n");
    expect_model_error([&] { load_face_model(dir.path()); },
                       {(dir / "SHA256SUMS").string() + ": line 1", "scripts/setup.sh"});
    // Also from the single-file readers.
    expect_model_error([&] { load_morphable_model(dir / "sfm_shape_3448.bin"); },
                       {(dir / "SHA256SUMS").string()});
    fs::remove(dir / "SHA256SUMS");
    fs::create_directory(dir / "SHA256SUMS");
    expect_model_error([&] { load_face_model(dir.path()); }, {"SHA256SUMS", "checksum file"});
}

// --- Plausibility of the values, on the bytes of the real files ------------------------------

class ModelPlausibility : public ::testing::Test {
protected:
    void SetUp() override {
        FACETWEEN_REQUIRE_DATA(model_dir() / "sfm_shape_3448.bin");
        const std::string s = test::read_bytes(model_dir() / "sfm_shape_3448.bin");
        shape.assign(s.begin(), s.end());
        const std::string b = test::read_bytes(model_dir() / "expression_blendshapes_3448.bin");
        blend.assign(b.begin(), b.end());
    }
    template <typename T>
    static void put(std::vector<std::uint8_t>& bytes, std::size_t at, T value) {
        std::memcpy(bytes.data() + at, &value, sizeof(T));
    }
    std::vector<std::uint8_t> shape, blend;
    static constexpr std::size_t mean_at = 4 + 8;
    static constexpr std::size_t eigenvalues_at = basis_at + 10344 * 63 * 4 + 8;
    static constexpr std::size_t uvs_at = 2784392 - 3448 * 16;
    static constexpr std::size_t first_offset_at = 8 + 8 + 5 + 8;  // after the name "anger"
};

TEST_F(ModelPlausibility, TheRealFilesPass) {
    EXPECT_NO_THROW(parse_morphable_model(shape, "shape.bin"));
    EXPECT_NO_THROW(parse_blendshapes(blend, "blend.bin"));
}

TEST_F(ModelPlausibility, EachFieldOutsideItsBoundIsNamed) {
    const auto expect_shape_error = [&](std::size_t at, auto value,
                                        std::initializer_list<std::string> needles) {
        std::vector<std::uint8_t> b = shape;
        put(b, at, value);
        expect_model_error([&] { parse_morphable_model(b, "s.bin"); }, needles);
    };
    // Mean vertex 1234's y, then the same in the basis, a whole basis column halved, variances.
    expect_shape_error(
        mean_at + (3 * 1234 + 1) * 4, -2020.0f,
        {"s.bin: shape.mean: vertex 1234 has coordinate y = -2020 mm", "plausible +-1000 mm"});
    {  // within the bound: accepted
        std::vector<std::uint8_t> b = shape;
        put(b, mean_at + 4 * 7, 999.0f);
        EXPECT_NO_THROW(parse_morphable_model(b, "s.bin"));
    }
    {
        std::vector<std::uint8_t> b = shape;
        for (std::size_t i = 0; i < 10344; ++i) {
            float v;
            std::memcpy(&v, b.data() + basis_at + (5 * 10344 + i) * 4, 4);
            put(b, basis_at + (5 * 10344 + i) * 4, 0.5f * v);
        }
        expect_model_error([&] { parse_morphable_model(b, "s.bin"); },
                           {"shape.basis: component 5 has length 0.5", "orthonormal"});
    }
    expect_shape_error(eigenvalues_at + 4 * 3, 0.0f, {"shape.eigenvalues: component 3", "> 0"});
    expect_shape_error(eigenvalues_at + 4 * 3, -1.0f, {"shape.eigenvalues: component 3"});
    expect_shape_error(eigenvalues_at, 2e6f, {"shape.eigenvalues: component 0", "1000 mm"});
    expect_shape_error(uvs_at + 16 * 10 + 8, 1.5, {"texture_coordinates: vertex 10 has v = 1.5"});
    expect_shape_error(uvs_at + 16 * 11, -0.25, {"texture_coordinates: vertex 11 has u = -0.25"});
    expect_shape_error(uvs_at, std::numeric_limits<double>::quiet_NaN(),
                       {"texture_coordinates: vertex 0"});

    std::vector<std::uint8_t> b = blend;
    put(b, first_offset_at + 4 * 30, 5000.0f);
    expect_model_error([&] { parse_blendshapes(b, "b.bin"); },
                       {"b.bin: blendshapes[0].deformation: vertex 10 has offset x = 5000 mm",
                        "at byte " + std::to_string(first_offset_at + 4 * 30)});
}

}  // namespace
}  // namespace facetween::model
