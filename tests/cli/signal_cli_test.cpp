// `facetween morph` stopped by SIGINT / SIGTERM part way (README, "Stopping a run"): exit code
// 128 + signal, one error line, no OUT (or, past the commit, a complete one), no temporary
// sibling left, an earlier OUT untouched. And two morphs at once beside each other.

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "child_process.hpp"
#include "facetween/io/files.hpp"
#include "test_support.hpp"

namespace facetween {
namespace {
namespace fs = std::filesystem;
using test::Child;
using test::cli_path;
using test::wait_for;
using Clock = std::chrono::steady_clock;
using namespace std::chrono_literals;

fs::path photo(const std::string& name) {
    return test::faces_dir() / "pairs" / name;
}

/// Hidden entries of `dir` belonging to OUT `name` (".NAME.partial-*", ".NAME.old-*", ...).
std::vector<std::string> leftovers(const fs::path& dir, const std::string& name) {
    std::vector<std::string> found;
    std::error_code ec;
    for (const auto& e : fs::directory_iterator(dir, ec)) {
        const std::string f = e.path().filename().string();
        if (f.rfind("." + name + ".", 0) == 0)
            found.push_back(f);
    }
    return found;
}

/// The staging folder of OUT `name` in `dir`, or an empty path.
fs::path staging_folder(const fs::path& dir, const std::string& name) {
    for (const std::string& f : leftovers(dir, name)) {
        if (f.find(".partial-") != std::string::npos)
            return dir / f;
    }
    return {};
}

/// True when a file whose name contains `part` is (directly) in the staging folder.
bool staged_file(const fs::path& dir, const std::string& name, const std::string& part) {
    const fs::path staging = staging_folder(dir, name);
    if (staging.empty())
        return false;
    std::error_code ec;
    for (const auto& e : fs::directory_iterator(staging, ec)) {
        if (e.path().filename().string().find(part) != std::string::npos)
            return true;
    }
    return false;
}

/// True once the process blocks SIGINT and SIGTERM (its signal watcher is installed), read from
/// /proc/PID/status.
bool watcher_installed(pid_t pid) {
    std::ifstream status("/proc/" + std::to_string(pid) + "/status");
    std::string line;
    while (std::getline(status, line)) {
        if (line.rfind("SigBlk:", 0) == 0) {
            const unsigned long long mask = std::stoull(line.substr(7), nullptr, 16);
            const auto bit = [](int s) { return 1ULL << (s - 1); };
            return (mask & bit(SIGINT)) && (mask & bit(SIGTERM));
        }
    }
    return false;
}

/// Every file below `dir` (relative paths).
std::set<std::string> listing(const fs::path& dir) {
    std::set<std::string> files;
    for (const auto& e : fs::recursive_directory_iterator(dir)) {
        if (e.is_regular_file())
            files.insert(fs::relative(e.path(), dir).string());
    }
    return files;
}

/// Checks a complete OUT of `facetween morph`.
void expect_complete_out(const fs::path& out) {
    const std::set<std::string> files = listing(out);
    for (const char* f : {"report.json", "sheet.png", "morph.mp4", "morph.gif", "morph.glb",
                          "landmarks_a.png", "landmarks_b.png", "fit_a.png", "fit_b.png",
                          "meshes/t0.0.obj", "meshes/t1.0.obj", "viewer/scene.json"}) {
        EXPECT_TRUE(files.count(f)) << out << " lacks " << f;
    }
    EXPECT_TRUE(files.count(io::output_marker_name)) << out << " lacks its marker";
    for (const std::string& f : files)
        EXPECT_TRUE(f == io::output_marker_name ||
                    (f[0] != '.' && f.find("/.") == std::string::npos))
            << "hidden (temporary) file " << f << " in " << out;
    std::ifstream in(out / "report.json");
    const nlohmann::json report = nlohmann::json::parse(in, nullptr, false);
    ASSERT_FALSE(report.is_discarded()) << out / "report.json";
    EXPECT_EQ(report["inputs"].size(), 2u);
    for (const std::string& f : files) {
        EXPECT_GT(fs::file_size(out / f), 0u) << f;
    }
}

struct SignalCase {
    int signal;
    /// When to send it: true once the run has got far enough.
    std::function<bool(const fs::path& dir)> when;
    /// Whether the run is certainly still far from its commit at that point.
    bool early;
};

class SignalTest : public ::testing::Test {
protected:
    void SetUp() override {
        FACETWEEN_REQUIRE_DATA(photo("london_001_neutral.jpg"));
        ASSERT_FALSE(cli_path().empty()) << "FACETWEEN_CLI is not set (run through CTest)";
    }
    std::vector<std::string> morph_args(const fs::path& out, bool force = false) const {
        std::vector<std::string> args{"morph",
                                      photo("london_001_neutral.jpg").string(),
                                      photo("london_001_smile.jpg").string(),
                                      "-o",
                                      out.string(),
                                      "--model",
                                      test::model_dir().string()};
        if (force)
            args.push_back("--force");
        return args;
    }
    test::TempDir logs_, dir_;
};

/// Starts a morph into dir/out, sends `signal` when `when` holds, and checks the outcome.
void run_interrupted(const std::vector<std::string>& args, const fs::path& dir,
                     const fs::path& err_file, const SignalCase& c) {
    Child child(args, err_file);
    ASSERT_TRUE(child.started());
    ASSERT_TRUE(wait_for(child, [&] { return watcher_installed(child.pid()); }))
        << "the process ended or never installed its signal watcher";
    ASSERT_TRUE(wait_for(child, [&] { return c.when(dir); }))
        << "the run ended before the point of the signal: " << test::read_bytes(err_file);
    child.signal(c.signal);
    const int status = child.wait();
    ASSERT_TRUE(WIFEXITED(status))
        << "ended by signal " << WTERMSIG(status) << " instead of exiting";
    const std::string err = test::read_bytes(err_file);
    EXPECT_EQ(WEXITSTATUS(status), 128 + c.signal) << err;
    EXPECT_NE(err.find("facetween: error: interrupted by SIG"), std::string::npos) << err;
    EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1) << err;
    EXPECT_TRUE(leftovers(dir, "out").empty())
        << "left behind: " << (leftovers(dir, "out").empty() ? "" : leftovers(dir, "out")[0]);
    if (c.early) {
        EXPECT_FALSE(fs::exists(dir / "out")) << "OUT written by an interrupted run";
    } else if (fs::exists(dir / "out")) {
        // Past the commit, the signal may only find OUT complete.
        expect_complete_out(dir / "out");
    }
}

TEST_F(SignalTest, SigintWhenTheStagingFolderAppears) {
    const fs::path dir = dir_.path();
    run_interrupted(
        morph_args(dir / "out"), dir, logs_ / "err",
        {SIGINT, [](const fs::path& d) { return !staging_folder(d, "out").empty(); }, true});
}

TEST_F(SignalTest, SigtermWhenTheStagingFolderAppears) {
    const fs::path dir = dir_.path();
    run_interrupted(
        morph_args(dir / "out"), dir, logs_ / "err",
        {SIGTERM, [](const fs::path& d) { return !staging_folder(d, "out").empty(); }, true});
}

TEST_F(SignalTest, SigintWhileRendering) {
    const fs::path dir = dir_.path();
    run_interrupted(
        morph_args(dir / "out"), dir, logs_ / "err",
        {SIGINT, [](const fs::path& d) { return staged_file(d, "out", "morph.mp4"); }, true});
}

TEST_F(SignalTest, SigtermWhileWritingTheFiles) {
    // sheet.png is the first file of the last stage: the commit is near, so OUT may exist
    // afterwards, but then complete.
    const fs::path dir = dir_.path();
    run_interrupted(
        morph_args(dir / "out"), dir, logs_ / "err",
        {SIGTERM, [](const fs::path& d) { return staged_file(d, "out", "sheet.png"); }, false});
}

TEST_F(SignalTest, SignalBeforeAnyOutputEndsAtOnce) {
    // While the model loads, nothing is staged yet: the process ends at once.
    const fs::path dir = dir_.path();
    run_interrupted(morph_args(dir / "out"), dir, logs_ / "err",
                    {SIGTERM, [](const fs::path&) { return true; }, true});
}

TEST_F(SignalTest, TwoSignalsInARow) {
    // The second one ends the process at once if the first has not yet; either way nothing is
    // left behind.
    const fs::path dir = dir_.path();
    Child child(morph_args(dir / "out"), logs_ / "err");
    ASSERT_TRUE(child.started());
    ASSERT_TRUE(wait_for(child, [&] { return staged_file(dir, "out", "morph.mp4"); }));
    child.signal(SIGINT);
    child.signal(SIGINT);
    const int status = child.wait();
    ASSERT_TRUE(WIFEXITED(status));
    EXPECT_EQ(WEXITSTATUS(status), 128 + SIGINT) << test::read_bytes(logs_ / "err");
    EXPECT_FALSE(fs::exists(dir / "out"));
    EXPECT_TRUE(leftovers(dir, "out").empty());
}

TEST_F(SignalTest, AnInterruptedForcedRunKeepsTheEarlierOut) {
    const fs::path dir = dir_.path();
    {  // an earlier OUT, as facetween writes it (only such a folder is replaced by --force)
        io::StagedDirectory earlier(dir / "out", {});
        fs::create_directories(earlier.path() / "meshes");
        test::write_bytes(earlier.path() / "report.json", "{\"earlier\": true}\n");
        test::write_bytes(earlier.path() / "meshes" / "keep.obj", "v 0 0 0\n");
        earlier.commit();
    }
    const std::set<std::string> before = listing(dir / "out");
    for (const int s : {SIGINT, SIGTERM}) {
        SCOPED_TRACE(s);
        Child child(morph_args(dir / "out", true), logs_ / "err");
        ASSERT_TRUE(child.started());
        ASSERT_TRUE(wait_for(child, [&] { return staged_file(dir, "out", "morph.mp4"); }));
        child.signal(s);
        const int status = child.wait();
        ASSERT_TRUE(WIFEXITED(status));
        EXPECT_EQ(WEXITSTATUS(status), 128 + s) << test::read_bytes(logs_ / "err");
        EXPECT_EQ(listing(dir / "out"), before);
        EXPECT_EQ(test::read_bytes(dir / "out" / "report.json"), "{\"earlier\": true}\n");
        EXPECT_TRUE(leftovers(dir, "out").empty());
    }
}

TEST(ConcurrentMorphs, TwoProcessesBesideEachOtherBothComplete) {
    FACETWEEN_REQUIRE_DATA(photo("london_005_neutral.jpg"));
    ASSERT_FALSE(cli_path().empty()) << "FACETWEEN_CLI is not set (run through CTest)";
    test::TempDir logs, dir;
    const auto args = [&](const std::string& id, const std::string& out) {
        return std::vector<std::string>{"morph",
                                        photo("london_" + id + "_neutral.jpg").string(),
                                        photo("london_" + id + "_smile.jpg").string(),
                                        "-o",
                                        (dir / out).string(),
                                        "--model",
                                        test::model_dir().string(),
                                        "--frames",
                                        "8",
                                        "--size",
                                        "192",
                                        "--texture-size",
                                        "512"};
    };
    Child first(args("001", "out_a"), logs / "err_a");
    Child second(args("005", "out_b"), logs / "err_b");
    ASSERT_TRUE(first.started());
    ASSERT_TRUE(second.started());
    const int status_a = first.wait(), status_b = second.wait();
    ASSERT_TRUE(WIFEXITED(status_a) && WIFEXITED(status_b));
    EXPECT_EQ(WEXITSTATUS(status_a), 0) << test::read_bytes(logs / "err_a");
    EXPECT_EQ(WEXITSTATUS(status_b), 0) << test::read_bytes(logs / "err_b");
    expect_complete_out(dir / "out_a");
    expect_complete_out(dir / "out_b");
    EXPECT_EQ(listing(dir / "out_a"), listing(dir / "out_b"));
    EXPECT_TRUE(leftovers(dir.path(), "out_a").empty());
    EXPECT_TRUE(leftovers(dir.path(), "out_b").empty());
    // Each report names its own photos.
    std::ifstream a(dir / "out_a" / "report.json"), b(dir / "out_b" / "report.json");
    const auto ra = nlohmann::json::parse(a), rb = nlohmann::json::parse(b);
    EXPECT_NE(ra["inputs"][0]["path"].get<std::string>().find("london_001"), std::string::npos);
    EXPECT_NE(rb["inputs"][0]["path"].get<std::string>().find("london_005"), std::string::npos);
}

}  // namespace
}  // namespace facetween
