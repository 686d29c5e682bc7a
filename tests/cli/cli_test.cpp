// The command line as a user meets it: help, version, and every error path with its message and
// exit code (ARCHITECTURE.md: 2 usage, 3 input, 4 no face, 5 model, 6 output).

#include <filesystem>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "facetween/core/image.hpp"
#include "facetween/io/image_io.hpp"
#include "facetween/io/pts.hpp"
#include "test_support.hpp"

namespace facetween {
namespace {
namespace fs = std::filesystem;
using test::expect_one_error_line;
using test::run_cli;

std::uint32_t crc32(const std::string& bytes) {
    std::uint32_t crc = 0xffffffffu;
    for (unsigned char c : bytes) {
        crc ^= c;
        for (int k = 0; k < 8; ++k)
            crc = (crc >> 1) ^ (0xedb88320u & (0u - (crc & 1u)));
    }
    return ~crc;
}

std::string be32(std::uint32_t v) {
    return {char(v >> 24), char(v >> 16), char(v >> 8), char(v)};
}

std::string png_chunk(const std::string& type, const std::string& data) {
    return be32(static_cast<std::uint32_t>(data.size())) + type + data + be32(crc32(type + data));
}

/// A well-formed PNG header declaring width x height pixels (with no real pixel data).
std::string png_declaring(std::uint32_t width, std::uint32_t height) {
    const std::string ihdr = be32(width) + be32(height) + std::string("\x08\x02\x00\x00\x00", 5);
    return std::string("\x89PNG\r\n\x1a\n", 8) + png_chunk("IHDR", ihdr) +
           png_chunk("IDAT", std::string("\x78\x9c\x03\x00\x00\x00\x00\x01", 8)) +
           png_chunk("IEND", "");
}

fs::path photo(const std::string& relative) {
    return test::faces_dir() / relative;
}

TEST(Cli, HelpListsTheSubcommands) {
    const auto r = run_cli({"--help"});
    EXPECT_EQ(r.exit_code, 0);
    EXPECT_NE(r.out.find("landmarks"), std::string::npos) << r.out;
    const auto sub = run_cli({"landmarks", "--help"});
    EXPECT_EQ(sub.exit_code, 0);
    EXPECT_NE(sub.out.find("--overlay"), std::string::npos);
    EXPECT_NE(sub.out.find("Exit codes"), std::string::npos);
}

TEST(Cli, VersionNamesTheGitRevision) {
    const auto r = run_cli({"--version"});
    EXPECT_EQ(r.exit_code, 0);
    EXPECT_EQ(r.out.rfind("facetween 0.", 0), 0u) << r.out;
    EXPECT_NE(r.out.find("(git "), std::string::npos) << r.out;
}

TEST(Cli, UsageErrorsAreExitCode2) {
    auto r = run_cli({"frobnicate"});
    EXPECT_EQ(r.exit_code, 2);
    expect_one_error_line(r, "frobnicate");
    r = run_cli({"landmarks"});
    EXPECT_EQ(r.exit_code, 2);
    expect_one_error_line(r, "IMG");
    r = run_cli({"landmarks", "x.jpg", "--threads", "-3"});
    EXPECT_EQ(r.exit_code, 2);
    r = run_cli({"landmarks", "x.jpg", "-o", "x.txt"});
    EXPECT_EQ(r.exit_code, 2);
    expect_one_error_line(r, ".pts");
}

TEST(Cli, MissingFileIsExitCode3) {
    const auto r = run_cli({"landmarks", "/nonexistent/photo.jpg"});
    EXPECT_EQ(r.exit_code, 3);
    expect_one_error_line(r, "/nonexistent/photo.jpg");
}

TEST(Cli, EmptyFileIsExitCode3) {
    test::TempDir dir;
    test::write_bytes(dir / "empty.jpg", "");
    const auto r = run_cli({"landmarks", (dir / "empty.jpg").string()});
    EXPECT_EQ(r.exit_code, 3);
    expect_one_error_line(r, "empty.jpg");
    EXPECT_NE(r.err.find("empty"), std::string::npos);
}

TEST(Cli, TextNamedJpgIsExitCode3) {
    test::TempDir dir;
    test::write_bytes(dir / "notes.jpg", "these are my holiday notes, not a photo\n");
    const auto r = run_cli({"landmarks", (dir / "notes.jpg").string()});
    EXPECT_EQ(r.exit_code, 3);
    expect_one_error_line(r, "notes.jpg");
    EXPECT_NE(r.err.find("not an image"), std::string::npos);
}

TEST(Cli, TruncatedJpegIsExitCode3) {
    FACETWEEN_REQUIRE_DATA(photo("pairs/webcam_C_neutral.jpg"));
    test::TempDir dir;
    const std::string whole = test::read_bytes(photo("pairs/webcam_C_neutral.jpg"));
    for (const double fraction : {0.1, 0.5, 0.9, 0.999}) {
        test::write_bytes(dir / "cut.jpg",
                          whole.substr(0, static_cast<std::size_t>(whole.size() * fraction)));
        const auto r = run_cli({"landmarks", (dir / "cut.jpg").string()});
        EXPECT_EQ(r.exit_code, 3) << fraction;
        expect_one_error_line(r, "cut.jpg");
        EXPECT_NE(r.err.find("truncated"), std::string::npos) << r.err;
    }
}

TEST(Cli, HugeDeclaredPngIsRefusedBeforeDecoding) {
    test::TempDir dir;
    test::write_bytes(dir / "huge.png", png_declaring(200000, 200000));
    const auto r = run_cli({"landmarks", (dir / "huge.png").string()});
    EXPECT_EQ(r.exit_code, 3);
    expect_one_error_line(r, "huge.png");
    EXPECT_NE(r.err.find("200000 x 200000"), std::string::npos) << r.err;
}

TEST(Cli, DirectoryIsExitCode3) {
    test::TempDir dir;
    const auto r = run_cli({"landmarks", dir.path().string()});
    EXPECT_EQ(r.exit_code, 3);
    expect_one_error_line(r, "directory");
}

TEST(Cli, NoFaceIsExitCode4AndWritesNothing) {
    for (const char* name :
         {"bad/nofaces_stim_mountains_640.jpg", "bad/nofaces_faceapi_white.png"}) {
        FACETWEEN_REQUIRE_DATA(photo(name));
        test::TempDir dir;
        const auto r = run_cli({"landmarks", photo(name).string(), "-o", (dir / "x.pts").string(),
                                "--overlay", (dir / "x.png").string()});
        EXPECT_EQ(r.exit_code, 4) << name;
        expect_one_error_line(r, std::string("no face found in ") + photo(name).string());
        EXPECT_TRUE(fs::is_empty(dir.path())) << "output left behind for " << name;
    }
}

TEST(Cli, SeveralFacesUsesTheLargestAndSaysSo) {
    const fs::path path = photo("bad/multi2_3ddfa_trump_hillary.jpg");
    FACETWEEN_REQUIRE_DATA(path);
    test::TempDir dir;
    auto r = run_cli({"landmarks", path.string(), "-o", (dir / "f.pts").string()});
    EXPECT_EQ(r.exit_code, 0) << r.err;
    EXPECT_NE(r.err.find("found 2 faces"), std::string::npos) << r.err;
    EXPECT_EQ(io::read_pts(dir / "f.pts").size(), 68u);
    // --quiet silences the note.
    r = run_cli({"landmarks", path.string(), "-o", (dir / "g.pts").string(), "--quiet"});
    EXPECT_EQ(r.exit_code, 0);
    EXPECT_TRUE(r.err.empty()) << r.err;
    // --all-faces writes both; --face 3 does not exist.
    r = run_cli({"landmarks", path.string(), "--all-faces", "-o", (dir / "all.pts").string()});
    EXPECT_EQ(r.exit_code, 0) << r.err;
    EXPECT_TRUE(fs::exists(dir / "all.pts"));
    EXPECT_TRUE(fs::exists(dir / "all.2.pts"));
    r = run_cli({"landmarks", path.string(), "--face", "3"});
    EXPECT_EQ(r.exit_code, 4);
    expect_one_error_line(r, "face 3");
}

TEST(Cli, PointsOverlayAndJson) {
    const fs::path path = photo("pairs/london_001_neutral.jpg");
    FACETWEEN_REQUIRE_DATA(path);
    test::TempDir dir;
    auto r = run_cli({"landmarks", path.string(), "-o", (dir / "a.pts").string(), "--overlay",
                      (dir / "a.png").string()});
    ASSERT_EQ(r.exit_code, 0) << r.err;
    const auto points = io::read_pts(dir / "a.pts");
    ASSERT_EQ(points.size(), 68u);
    const Image overlay = io::load_image(dir / "a.png");
    EXPECT_EQ(overlay.width, 1350);
    EXPECT_EQ(overlay.height, 1350);
    // JSON on stdout carries the same points (0-based, the .pts file is 1-based on disk).
    r = run_cli({"landmarks", path.string(), "--json"});
    ASSERT_EQ(r.exit_code, 0) << r.err;
    const auto doc = nlohmann::json::parse(r.out);
    EXPECT_EQ(doc["faces_found"], 1);
    const auto& json_points = doc["faces"][0]["landmarks"];
    ASSERT_EQ(json_points.size(), 68u);
    for (std::size_t i = 0; i < 68; ++i) {
        EXPECT_NEAR(json_points[i][0].get<float>(), points[i].x(), 1e-2);
        EXPECT_NEAR(json_points[i][1].get<float>(), points[i].y(), 1e-2);
    }
    // Without -o the .pts text goes to stdout.
    r = run_cli({"landmarks", path.string()});
    EXPECT_EQ(r.out.rfind("version: 1\nn_points: 68\n{\n", 0), 0u);
}

TEST(Cli, UnwritableOutputIsExitCode6) {
    const fs::path path = photo("pairs/webcam_C_neutral.jpg");
    FACETWEEN_REQUIRE_DATA(path);
    const auto r = run_cli({"landmarks", path.string(), "-o", "/nonexistent/folder/a.pts"});
    EXPECT_EQ(r.exit_code, 6);
    expect_one_error_line(r, "/nonexistent/folder/a.pts");
}

}  // namespace
}  // namespace facetween
