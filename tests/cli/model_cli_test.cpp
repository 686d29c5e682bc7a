// A corrupt model as a user meets it: `facetween fit` and `facetween morph` on a copy of the model
// folder with one byte flipped exit 5 with one error line naming the file, whether the folder has
// a SHA256SUMS (checksum mismatch) or not (an impossible value); a folder without SHA256SUMS
// still works and says so under -v.

#include <filesystem>
#include <string>

#include <gtest/gtest.h>

#include "test_support.hpp"

namespace facetween {
namespace {
namespace fs = std::filesystem;
using test::expect_one_error_line;
using test::run_cli;

/// The most significant byte of the float in the middle of sfm_shape_3448.bin (a basis entry
/// of 0.0077, component 32 at vertex 2230 z): flipped (xor 0xff), the entry becomes -2020.07.
constexpr std::size_t basis_at = 4 + 8 + 10344 * 4 + 8;
constexpr std::size_t middle_float_top_byte = 2784392 / 2 - (2784392 / 2 - basis_at) % 4 + 3;

class ModelCli : public ::testing::Test {
protected:
    void SetUp() override {
        FACETWEEN_REQUIRE_DATA(test::model_dir() / "SHA256SUMS");
        FACETWEEN_REQUIRE_DATA(photo_a);
        fs::create_directory(model);
        for (const char* name :
             {"sfm_shape_3448.bin", "expression_blendshapes_3448.bin", "ibug_to_sfm.txt",
              "sfm_model_contours.json", "sfm_3448_edge_topology.json", "SHA256SUMS"})
            fs::copy_file(test::model_dir() / name, model / name);
    }
    void flip(const std::string& name, std::size_t at) {
        std::string bytes = test::read_bytes(model / name);
        ASSERT_LT(at, bytes.size());
        bytes[at] = static_cast<char>(bytes[at] ^ 0xff);
        test::write_bytes(model / name, bytes);
    }
    void restore(const std::string& name) {
        fs::copy_file(test::model_dir() / name, model / name, fs::copy_options::overwrite_existing);
    }
    test::CliResult fit(const std::string& flag = "--quiet") {
        return run_cli(
            {"fit", photo_a.string(), "-o", out.string(), "--model", model.string(), flag});
    }
    /// `facetween morph` with the smallest settings (it fails while loading anyway).
    test::CliResult morph() {
        return run_cli({"morph", photo_a.string(), photo_b.string(), "-o", out.string(), "--model",
                        model.string(), "--frames", "2", "--size", "64", "--texture-size", "256",
                        "--no-video", "--no-gif"});
    }
    const fs::path photo_a = test::faces_dir() / "pairs" / "london_001_neutral.jpg";
    const fs::path photo_b = test::faces_dir() / "pairs" / "london_001_smile.jpg";
    test::TempDir dir;
    const fs::path model = dir / "sfm", out = dir / "out";
};

TEST_F(ModelCli, AFlippedByteIsExit5NamingTheCorruptFile) {
    flip("sfm_shape_3448.bin", middle_float_top_byte);
    const std::string shape = (model / "sfm_shape_3448.bin").string();
    auto r = fit();
    EXPECT_EQ(r.exit_code, 5) << r.err;
    expect_one_error_line(r, shape + ": checksum mismatch");
    EXPECT_NE(r.err.find("scripts/setup.sh"), std::string::npos) << r.err;
    EXPECT_FALSE(fs::exists(out));
    r = morph();
    EXPECT_EQ(r.exit_code, 5) << r.err;
    expect_one_error_line(r, shape + ": checksum mismatch");
    EXPECT_FALSE(fs::exists(out));
    restore("sfm_shape_3448.bin");

    flip("expression_blendshapes_3448.bin", 248400 / 2);
    r = fit();
    EXPECT_EQ(r.exit_code, 5) << r.err;
    expect_one_error_line(r, "expression_blendshapes_3448.bin: checksum mismatch");
    restore("expression_blendshapes_3448.bin");

    flip("sfm_3448_edge_topology.json", 1861240 / 2);
    r = morph();
    EXPECT_EQ(r.exit_code, 5) << r.err;
    expect_one_error_line(r, "sfm_3448_edge_topology.json: checksum mismatch");
    EXPECT_FALSE(fs::exists(out));
}

TEST_F(ModelCli, WithoutSha256sumsAnImpossibleValueIsExit5) {
    fs::remove(model / "SHA256SUMS");
    flip("sfm_shape_3448.bin", middle_float_top_byte);
    for (const auto& r : {fit(), morph()}) {
        EXPECT_EQ(r.exit_code, 5) << r.err;
        expect_one_error_line(r, (model / "sfm_shape_3448.bin").string() +
                                     ": shape.basis: component 32 has -2020.07");
        EXPECT_FALSE(fs::exists(out));
    }
}

TEST_F(ModelCli, AMalformedSha256sumsIsExit5NamingIt) {
    test::write_bytes(model / "SHA256SUMS", "not a checksum\n");
    const auto r = fit();
    EXPECT_EQ(r.exit_code, 5) << r.err;
    expect_one_error_line(r, (model / "SHA256SUMS").string() + ": line 1");
    EXPECT_FALSE(fs::exists(out));
}

TEST_F(ModelCli, VerboseSaysWhatWasChecked) {
    auto r = fit("-v");
    ASSERT_EQ(r.exit_code, 0) << r.err;
    EXPECT_NE(r.err.find("model files checked against " + (model / "SHA256SUMS").string() +
                         ": 5 matched"),
              std::string::npos)
        << r.err;
    // Without SHA256SUMS the model still loads; -v says it was not checked, a plain run nothing.
    fs::remove(model / "SHA256SUMS");
    fs::remove_all(out);
    r = fit("-v");
    ASSERT_EQ(r.exit_code, 0) << r.err;
    EXPECT_NE(r.err.find("model folder " + model.string() + " has no SHA256SUMS"),
              std::string::npos)
        << r.err;
    fs::remove_all(out);
    r = run_cli({"fit", photo_a.string(), "-o", out.string(), "--model", model.string()});
    ASSERT_EQ(r.exit_code, 0) << r.err;
    EXPECT_EQ(r.err.find("SHA256SUMS"), std::string::npos) << r.err;
}

}  // namespace
}  // namespace facetween
