// `facetween morph` as a user meets it: the exit codes of ARCHITECTURE.md, one error line, and
// no OUT left behind by a failed run.

#include <link.h>
#include <sys/auxv.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "test_support.hpp"

namespace facetween {
namespace {
namespace fs = std::filesystem;
using test::expect_one_error_line;
using test::run_cli;

fs::path photo(const std::string& relative) {
    return test::faces_dir() / relative;
}

TEST(MorphCli, HelpDescribesTheJob) {
    const auto r = run_cli({"morph", "--help"});
    EXPECT_EQ(r.exit_code, 0);
    for (const char* option :
         {"--frames", "--fps", "--size", "--texture-size", "--easing", "--views", "--no-video",
          "--no-gif", "--no-glb", "--model", "--identity", "--identity-prior", "--force"}) {
        EXPECT_NE(r.out.find(option), std::string::npos) << option;
    }
}

TEST(MorphCli, WritesTheOutputFolder) {
    const fs::path a = photo("pairs/webcam_C_neutral.jpg"), b = photo("pairs/webcam_C_smile.jpg");
    FACETWEEN_REQUIRE_DATA(a);
    test::TempDir dir;
    const auto r =
        run_cli({"morph", a.string(), b.string(), "-o", (dir / "out").string(), "--frames", "6",
                 "--size", "256", "--texture-size", "512", "--no-gif", "--identity-prior", "3"});
    ASSERT_EQ(r.exit_code, 0) << r.err;
    EXPECT_NE(r.err.find("wrote"), std::string::npos) << r.err;
    EXPECT_TRUE(fs::exists(dir / "out" / "sheet.png"));
    EXPECT_TRUE(fs::exists(dir / "out" / "morph.mp4"));
    EXPECT_FALSE(fs::exists(dir / "out" / "morph.gif"));
    const auto report = nlohmann::json::parse(test::read_bytes(dir / "out" / "report.json"));
    EXPECT_EQ(report["animation"]["frames"], 6);
    EXPECT_EQ(report["fit"]["identity_prior_weight"].get<double>(), 3.0);
    EXPECT_EQ(report["fit"]["refine"], true);
    EXPECT_EQ(report["parts"].size(), 8u);
    EXPECT_EQ(report["inputs"][0]["eyes"].size(), 2u);
    EXPECT_TRUE(report["inputs"][1].contains("mouth"));
    // Run again: OUT exists, refused with exit 6 and kept; --force replaces it.
    auto again =
        run_cli({"morph", a.string(), b.string(), "-o", (dir / "out").string(), "--frames", "3"});
    EXPECT_EQ(again.exit_code, 6);
    expect_one_error_line(again, "--force");
    again = run_cli({"morph", a.string(), b.string(), "-o", (dir / "out").string(), "--frames", "3",
                     "--size", "128", "--texture-size", "256", "--force", "--quiet", "--no-eyes",
                     "--no-mouth"});
    EXPECT_EQ(again.exit_code, 0) << again.err;
    EXPECT_TRUE(again.err.empty()) << again.err;
    const auto plain = nlohmann::json::parse(test::read_bytes(dir / "out" / "report.json"));
    EXPECT_TRUE(plain["parts"].empty());
    EXPECT_FALSE(plain["inputs"][0].contains("eyes"));
}

/// The width x height of a video's first stream, by ffprobe.
std::string video_size(const fs::path& video) {
    const std::string command =
        "ffprobe -v error -select_streams v:0 -show_entries "
        "stream=width,height -of csv=s=x:p=0 '" +
        video.string() + "'";
    std::string out;
    if (FILE* pipe = ::popen(command.c_str(), "r")) {
        char buffer[128];
        while (std::fgets(buffer, sizeof buffer, pipe))
            out += buffer;
        ::pclose(pipe);
    }
    while (!out.empty() && (out.back() == '\n' || out.back() == '\r'))
        out.pop_back();
    return out;
}

TEST(MorphCli, ThePhotoViewIsThePhotoAtItsAspect) {
    const fs::path a = photo("pairs/webcam_C_neutral.jpg"), b = photo("pairs/webcam_C_smile.jpg");
    FACETWEEN_REQUIRE_DATA(a);
    test::TempDir dir;
    for (const char* base : {"a", "b"}) {
        const fs::path out = dir / base;
        const auto r =
            run_cli({"morph", a.string(), b.string(), "-o", out.string(), "--frames", "4", "--size",
                     "128", "--texture-size", "256", "--views", "front,photo", "--photo", base,
                     "--no-gif", "--no-glb", "--no-meshes"});
        ASSERT_EQ(r.exit_code, 0) << r.err;
        // 128 for the front view, then the 200 x 250 photo at 128 high: 102 wide (even).
        EXPECT_EQ(video_size(out / "morph.mp4"), "230x128");
        EXPECT_TRUE(fs::exists(out / "sheet.png"));
    }
}

TEST(MorphCli, NoFaceInBIsExit4WithNoOutput) {
    const fs::path a = photo("pairs/webcam_C_neutral.jpg"),
                   b = photo("bad/nofaces_faceapi_white.png");
    FACETWEEN_REQUIRE_DATA(b);
    test::TempDir dir;
    const auto r = run_cli({"morph", a.string(), b.string(), "-o", (dir / "out").string()});
    EXPECT_EQ(r.exit_code, 4);
    expect_one_error_line(r, "no face found in " + b.string());
    EXPECT_TRUE(fs::is_empty(dir.path())) << "partial output left behind";
}

TEST(MorphCli, MissingPhotoIsExit3) {
    test::TempDir dir;
    const auto r = run_cli(
        {"morph", "/nonexistent/a.jpg", "/nonexistent/b.jpg", "-o", (dir / "out").string()});
    EXPECT_EQ(r.exit_code, 3);
    expect_one_error_line(r, "/nonexistent/a.jpg");
    EXPECT_TRUE(fs::is_empty(dir.path()));
}

TEST(MorphCli, UnwritableOutIsExit6) {
    const fs::path a = photo("pairs/webcam_C_neutral.jpg");
    FACETWEEN_REQUIRE_DATA(a);
    test::TempDir dir;
    test::write_bytes(dir / "file", "x");
    const auto r =
        run_cli({"morph", a.string(), a.string(), "-o", (dir / "file" / "out").string()});
    EXPECT_EQ(r.exit_code, 6);
    expect_one_error_line(r, "file");
}

TEST(MorphCli, MissingModelIsExit5) {
    const fs::path a = photo("pairs/webcam_C_neutral.jpg");
    FACETWEEN_REQUIRE_DATA(a);
    test::TempDir dir;
    const auto r = run_cli({"morph", a.string(), a.string(), "-o", (dir / "out").string(),
                            "--model", (dir / "nothing-here").string()});
    EXPECT_EQ(r.exit_code, 5);
    expect_one_error_line(r, "nothing-here");
}

TEST(MorphCli, BadOptionValuesAreExit2) {
    for (const std::vector<std::string>& extra : {std::vector<std::string>{"--frames", "1"},
                                                  {"--texture-size", "100"},
                                                  {"--easing", "bouncy"},
                                                  {"--views", "front,up"},
                                                  {"--views", "photo,photo"},
                                                  {"--photo", "c"},
                                                  {"--identity", "both"},
                                                  {"--shading", "flat"},
                                                  {"--transfer", "gamma"},
                                                  {"--shading", "relit", "--no-light"}}) {
        std::vector<std::string> args{"morph", "a.jpg", "b.jpg", "-o", "/tmp/never-written"};
        args.insert(args.end(), extra.begin(), extra.end());
        const auto r = run_cli(args);
        EXPECT_EQ(r.exit_code, 2) << extra[0] << " " << extra[1] << ": " << r.err;
        EXPECT_FALSE(fs::exists("/tmp/never-written"));
        // The library names its fields ("frames 1: ..."); the command line its flags.
        test::expect_one_error_line(
            r, extra[0] == "--easing" ? "'" + extra[1] + "'" : extra[0] + " " + extra[1]);
    }
}

/// The command executes itself again with glibc's huge-page tunable where the system has
/// transparent huge pages (apps/facetween/memory.hpp): -v says so, the user's own tunables are
/// kept, FACETWEEN_HUGE_PAGES=0 turns it off, and the output is the same byte for byte.
TEST(MorphCli, HeapsOnHugePagesWhereTheSystemHasThem) {
    const fs::path a = photo("pairs/webcam_C_neutral.jpg"), b = photo("pairs/webcam_C_smile.jpg");
    FACETWEEN_REQUIRE_DATA(a);
    test::TempDir dir;
    const auto morph = [&](const std::string& out, std::vector<std::string> global = {}) {
        for (const std::string& word :
             {std::string("morph"), a.string(), b.string(), std::string("-o"), (dir / out).string(),
              std::string("--frames=2"), std::string("--size=128"),
              std::string("--texture-size=256"), std::string("--no-gif"), std::string("--no-video"),
              std::string("--no-glb"), std::string("--no-meshes"), std::string("-v")})
            global.push_back(word);
        return run_cli(global);
    };
    std::string modes;
    std::getline(std::ifstream("/sys/kernel/mm/transparent_hugepage/enabled"), modes);
    const bool system_has_them =
        modes.find("[always]") != std::string::npos || modes.find("[madvise]") != std::string::npos;
#if defined(__SANITIZE_ADDRESS__)
    const bool expected = false;
#else
    const bool expected = system_has_them;
#endif
    const auto plain = morph("plain");
    ASSERT_EQ(plain.exit_code, 0) << plain.err;
    const std::string on = "memory: glibc's heaps on huge pages (GLIBC_TUNABLES=";
    EXPECT_EQ(plain.err.find(on + "glibc.malloc.hugetlb=1)") != std::string::npos, expected)
        << plain.err;
    // The subcommand found after the global flags.
    const auto after_flags = morph("after_flags", {"--threads", "2", "-v"});
    ASSERT_EQ(after_flags.exit_code, 0) << after_flags.err;
    EXPECT_EQ(after_flags.err.find(on + "glibc.malloc.hugetlb=1)") != std::string::npos, expected)
        << after_flags.err;
    {
        test::ScopedEnv tunables("GLIBC_TUNABLES", "glibc.malloc.trim_threshold=131072");
        const auto kept = morph("kept");
        ASSERT_EQ(kept.exit_code, 0) << kept.err;
        EXPECT_EQ(
            kept.err.find(on + "glibc.malloc.trim_threshold=131072:glibc.malloc.hugetlb=1)") !=
                std::string::npos,
            expected)
            << kept.err;
    }
    test::ScopedEnv off("FACETWEEN_HUGE_PAGES", "0");
    const auto small = morph("small");
    ASSERT_EQ(small.exit_code, 0) << small.err;
    EXPECT_EQ(small.err.find(on), std::string::npos) << small.err;
#if !defined(__SANITIZE_ADDRESS__)
    EXPECT_NE(small.err.find("(FACETWEEN_HUGE_PAGES=0)"), std::string::npos) << small.err;
#endif
    EXPECT_EQ(test::read_bytes(dir / "plain" / "sheet.png"),
              test::read_bytes(dir / "small" / "sheet.png"));
}

/// Started through the dynamic loader (`ld.so facetween morph ...`), /proc/self/exe is the loader:
/// the command must not execute that again, and runs on as it was started.
TEST(MorphCli, RunsThroughTheDynamicLoader) {
    const fs::path a = photo("pairs/webcam_C_neutral.jpg"), b = photo("pairs/webcam_C_smile.jpg");
    FACETWEEN_REQUIRE_DATA(a);
    // This test's own loader: the object mapped at AT_BASE.
    struct Search {
        ElfW(Addr) base;
        std::string path;
    } search{static_cast<ElfW(Addr)>(::getauxval(AT_BASE)), {}};
    ::dl_iterate_phdr(
        [](dl_phdr_info* info, std::size_t, void* data) {
            auto* s = static_cast<Search*>(data);
            if (info->dlpi_addr == s->base && info->dlpi_name)
                s->path = info->dlpi_name;
            return 0;
        },
        &search);
    ASSERT_FALSE(search.path.empty()) << "no dynamic loader found";
    const char* cli = std::getenv("FACETWEEN_CLI");  // set by CTest (cmake/FacetweenModule.cmake)
    ASSERT_TRUE(cli && *cli) << "FACETWEEN_CLI is not set";
    const std::string program = cli;
    test::TempDir dir;
    test::ScopedEnv loader("FACETWEEN_CLI", search.path);
    const auto r =
        run_cli({program, "morph", a.string(), b.string(), "-o", (dir / "out").string(), "--frames",
                 "2", "--size", "128", "--texture-size", "256", "--no-gif", "--no-video", "-v"});
    ASSERT_EQ(r.exit_code, 0) << r.err;
    EXPECT_TRUE(fs::exists(dir / "out" / "sheet.png"));
    EXPECT_EQ(r.err.find("heaps on huge pages"), std::string::npos) << r.err;
}

}  // namespace
}  // namespace facetween
