// Output folders and files as a user meets them (docs/HARDENING.md, "Output folders"): --force
// replaces only a folder facetween wrote and that holds nothing else; never a folder holding an
// input photo, the model, the current or the home folder; a failed run removes the folders it
// created; a second run into a folder being written fails at once; single-file outputs are not
// overwritten without --force.

#include <filesystem>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "facetween/io/files.hpp"
#include "test_support.hpp"

namespace facetween {
namespace {
namespace fs = std::filesystem;
using test::expect_one_error_line;
using test::run_cli;

fs::path photo(const std::string& name) {
    return test::faces_dir() / "pairs" / name;
}

/// A short morph of London pair 001 into `out`, with the shared model, plus `extra`.
std::vector<std::string> morph_args(const fs::path& a, const fs::path& b, const fs::path& out,
                                    std::vector<std::string> extra = {}) {
    std::vector<std::string> args{"morph",
                                  a.string(),
                                  b.string(),
                                  "-o",
                                  out.string(),
                                  "--model",
                                  test::model_dir().string(),
                                  "--frames",
                                  "2",
                                  "--size",
                                  "64",
                                  "--texture-size",
                                  "256",
                                  "--no-video",
                                  "--no-gif",
                                  "--no-glb",
                                  "--no-meshes"};
    args.insert(args.end(), extra.begin(), extra.end());
    return args;
}

/// A folder of the user's: a file and a subfolder with a file.
void fill_with_user_files(const fs::path& dir) {
    fs::create_directories(dir / "sub");
    test::write_bytes(dir / "keep.txt", "precious");
    test::write_bytes(dir / "sub" / "more.txt", "also precious");
}

void expect_user_files(const fs::path& dir) {
    EXPECT_EQ(test::read_bytes(dir / "keep.txt"), "precious");
    EXPECT_EQ(test::read_bytes(dir / "sub" / "more.txt"), "also precious");
}

class OutputCli : public ::testing::Test {
protected:
    void SetUp() override {
        a_ = photo("london_001_neutral.jpg");
        b_ = photo("london_001_smile.jpg");
        FACETWEEN_REQUIRE_DATA(a_);
        FACETWEEN_REQUIRE_DATA(test::model_dir());
    }
    fs::path a_, b_;
    test::TempDir dir_;
};

TEST_F(OutputCli, ForceRefusesAFolderFacetweenDidNotWrite) {
    fill_with_user_files(dir_ / "v");
    const auto r = run_cli(morph_args(a_, b_, dir_ / "v", {"--force"}));
    EXPECT_EQ(r.exit_code, 6);
    expect_one_error_line(r, "not written by facetween");
    expect_user_files(dir_ / "v");
    for (const char* command : {"fit", "morph2d"}) {
        SCOPED_TRACE(command);
        std::vector<std::string> args{command, a_.string(),           b_.string(),
                                      "-o",    (dir_ / "v").string(), "--force"};
        const auto other = run_cli(args);
        EXPECT_EQ(other.exit_code, 6);
        expect_one_error_line(other, "not written by facetween");
        expect_user_files(dir_ / "v");
    }
    EXPECT_EQ(std::distance(fs::directory_iterator(dir_.path()), fs::directory_iterator()), 1)
        << "nothing beside v";
}

TEST_F(OutputCli, ForceReplacesItsOwnFolderButNotOneWithAFileAdded) {
    const fs::path out = dir_ / "out";
    ASSERT_EQ(run_cli(morph_args(a_, b_, out)).exit_code, 0);
    ASSERT_TRUE(fs::exists(out / io::output_marker_name));
    test::write_bytes(out / "notes.txt", "my notes");
    auto r = run_cli(morph_args(a_, b_, out, {"--force"}));
    EXPECT_EQ(r.exit_code, 6);
    expect_one_error_line(r, "notes.txt");
    EXPECT_EQ(test::read_bytes(out / "notes.txt"), "my notes");
    fs::remove(out / "notes.txt");
    r = run_cli(morph_args(a_, b_, out, {"--force", "--quiet"}));
    EXPECT_EQ(r.exit_code, 0) << r.err;
    EXPECT_TRUE(fs::exists(out / "report.json"));
}

TEST_F(OutputCli, ForceRefusesTheFolderOfThePhotos) {
    const fs::path photos = dir_ / "photos";
    fs::create_directory(photos);
    fs::copy_file(a_, photos / "a.jpg");
    fs::copy_file(b_, photos / "b.jpg");
    const auto r = run_cli(morph_args(photos / "a.jpg", photos / "b.jpg", photos, {"--force"}));
    EXPECT_EQ(r.exit_code, 6);
    expect_one_error_line(r, "a.jpg, which this run reads");
    EXPECT_EQ(fs::file_size(photos / "a.jpg"), fs::file_size(a_));
    // The same for a folder above them.
    const auto above =
        run_cli(morph_args(photos / "a.jpg", photos / "b.jpg", dir_.path(), {"--force"}));
    EXPECT_EQ(above.exit_code, 6);
    expect_one_error_line(above, "which this run reads");
    EXPECT_TRUE(fs::exists(photos / "b.jpg"));
}

TEST_F(OutputCli, ForceRefusesTheModelFolder) {
    const fs::path model = dir_ / "model";
    fs::copy(test::model_dir(), model);
    std::vector<std::string> args = morph_args(a_, b_, model, {"--force"});
    for (std::size_t i = 0; i + 1 < args.size(); ++i)
        if (args[i] == "--model")
            args[i + 1] = model.string();
    const auto r = run_cli(args);
    EXPECT_EQ(r.exit_code, 6);
    expect_one_error_line(r, "which this run reads");
    EXPECT_TRUE(fs::exists(model / "sfm_shape_3448.bin"));
    const auto fit =
        run_cli({"fit", a_.string(), "-o", model.string(), "--model", model.string(), "--force"});
    EXPECT_EQ(fit.exit_code, 6);
    expect_one_error_line(fit, "which this run reads");
    EXPECT_TRUE(fs::exists(model / "sfm_shape_3448.bin"));
}

TEST_F(OutputCli, ForceRefusesTheHomeAndTheCurrentFolder) {
    const fs::path home = dir_ / "home";
    fill_with_user_files(home);
    {
        const test::ScopedEnv env("HOME", home.string());
        const auto r = run_cli(morph_args(a_, b_, home, {"--force"}));
        EXPECT_EQ(r.exit_code, 6);
        expect_one_error_line(r, "your home folder");
        const auto trailing = run_cli(morph_args(a_, b_, home.string() + "/", {"--force"}));
        EXPECT_EQ(trailing.exit_code, 6);
        expect_one_error_line(trailing, "your home folder");
    }
    expect_user_files(home);
    // The current folder: the CLI runs in the test's; a folder above it is refused too.
    const auto cwd = run_cli(morph_args(a_, b_, fs::current_path(), {"--force"}));
    EXPECT_EQ(cwd.exit_code, 6);
    expect_one_error_line(cwd, "the current folder");
    const auto dot = run_cli(morph_args(a_, b_, ".", {"--force"}));
    EXPECT_EQ(dot.exit_code, 6);
    expect_one_error_line(dot, "cannot be an output folder");
}

TEST_F(OutputCli, AFailedRunRemovesTheFoldersItCreated) {
    const fs::path out = dir_ / "new" / "deeper" / "out";
    const auto r = run_cli(morph_args(dir_ / "missing.jpg", b_, out));
    EXPECT_EQ(r.exit_code, 3);
    expect_one_error_line(r, "missing.jpg");
    EXPECT_TRUE(fs::is_empty(dir_.path())) << "new/deeper left behind";
    for (const char* command : {"fit", "morph2d"}) {
        SCOPED_TRACE(command);
        const auto other =
            run_cli({command, (dir_ / "missing.jpg").string(), b_.string(), "-o", out.string()});
        EXPECT_EQ(other.exit_code, 3);
        EXPECT_TRUE(fs::is_empty(dir_.path()));
    }
}

TEST_F(OutputCli, ASecondRunIntoAFolderBeingWrittenFailsAtOnce) {
    const fs::path out = dir_ / "out";
    // This process is the first run: it holds the folder while the CLI is started.
    io::StagedDirectory first(out, {});
    for (const bool force : {false, true}) {
        const auto r = run_cli(morph_args(
            a_, b_, out, force ? std::vector<std::string>{"--force"} : std::vector<std::string>{}));
        EXPECT_EQ(r.exit_code, 6);
        expect_one_error_line(r, "another facetween run is writing");
    }
    const auto fit = run_cli({"fit", a_.string(), "-o", out.string()});
    EXPECT_EQ(fit.exit_code, 6);
    expect_one_error_line(fit, "another facetween run is writing");
    first.commit();
    EXPECT_TRUE(fs::exists(out / io::output_marker_name));
}

TEST_F(OutputCli, LandmarksFilesAreNotOverwrittenWithoutForce) {
    const fs::path pts = dir_ / "f.pts", overlay = dir_ / "f.png";
    test::write_bytes(pts, "mine");
    auto r = run_cli({"landmarks", a_.string(), "-o", pts.string()});
    EXPECT_EQ(r.exit_code, 6);
    expect_one_error_line(r, "f.pts already exists");
    EXPECT_EQ(test::read_bytes(pts), "mine");
    // The overlay exists: neither file is written.
    fs::remove(pts);
    test::write_bytes(overlay, "my picture");
    r = run_cli({"landmarks", a_.string(), "-o", pts.string(), "--overlay", overlay.string()});
    EXPECT_EQ(r.exit_code, 6);
    expect_one_error_line(r, "f.png already exists");
    EXPECT_EQ(test::read_bytes(overlay), "my picture");
    EXPECT_FALSE(fs::exists(pts));
    // --force replaces both.
    r = run_cli(
        {"landmarks", a_.string(), "-o", pts.string(), "--overlay", overlay.string(), "--force"});
    EXPECT_EQ(r.exit_code, 0) << r.err;
    EXPECT_EQ(test::read_bytes(pts).rfind("version: 1", 0), 0u);
    EXPECT_EQ(test::read_bytes(overlay).substr(1, 3), "PNG");
}

}  // namespace
}  // namespace facetween
