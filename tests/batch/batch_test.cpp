// facetween batch: the manifest checked whole before any work, shards that cover it exactly
// once, failures isolated to their item, resume after SIGKILL at random points, the outputs
// asked for and nothing else.

#include <algorithm>
#include <chrono>
#include <fstream>
#include <map>
#include <random>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "child_process.hpp"
#include "facetween/core/error.hpp"
#include "facetween/io/files.hpp"
#include "facetween/pipeline/batch.hpp"
#include "test_support.hpp"

namespace facetween {
namespace {
namespace fs = std::filesystem;
namespace pl = pipeline;
using nlohmann::json;

fs::path pair_photo(const std::string& name) {
    return test::faces_dir() / "pairs" / name;
}

/// A CSV manifest of London pairs `ids` (001, 005, ...), neutral -> smile, named l<id>.
std::string london_manifest(const std::vector<std::string>& ids) {
    std::string text = "name,a,b\n";
    for (const std::string& id : ids)
        text += fmt::format("l{},{},{}\n", id, pair_photo("london_" + id + "_neutral.jpg").string(),
                            pair_photo("london_" + id + "_smile.jpg").string());
    return text;
}

std::vector<json> read_index(const fs::path& out) {
    std::vector<json> lines;
    std::ifstream in(out / "index.jsonl");
    for (std::string line; std::getline(in, line);)
        lines.push_back(json::parse(line));
    return lines;
}

/// Hidden temporary folders (.NAME.partial-*) and locks left in `out`.
std::vector<std::string> leftovers(const fs::path& out) {
    std::vector<std::string> found;
    for (const std::string& name : test::listing(out)) {
        if (name.find(".partial-") != std::string::npos || name.ends_with(".lock"))
            found.push_back(name);
    }
    return found;
}

/// The message of the Error(usage) read_manifest throws for `text` (a file named `file_name`).
std::string manifest_error(const test::TempDir& dir, const std::string& text,
                           const std::string& file_name = "m.csv") {
    test::write_bytes(dir / file_name, text);
    try {
        pl::read_manifest(dir / file_name);
    } catch (const Error& e) {
        EXPECT_EQ(e.kind(), ErrorKind::usage) << e.what();
        return e.what();
    }
    ADD_FAILURE() << "no error for:\n" << text;
    return {};
}

TEST(BatchManifest, ReadsCsvAndJsonLinesWithOptionsAndRelativePaths) {
    test::TempDir dir;
    test::write_bytes(dir / "a.jpg", "x");
    test::write_bytes(dir / "b.jpg", "y");
    test::write_bytes(dir / "m.csv",
                      "\xEF\xBB\xBFname,a,b,frames,views,identity\r\n"
                      "one,a.jpg,b.jpg,,,\r\n"
                      "\"two\",\"a.jpg\",b.jpg,20,\"front,30\",separate\r\n");
    const pl::Manifest csv = pl::read_manifest(dir / "m.csv");
    ASSERT_EQ(csv.items.size(), 2u);
    EXPECT_EQ(csv.items[0].name, "one");
    EXPECT_EQ(csv.items[0].a, dir.path() / "a.jpg");
    EXPECT_EQ(csv.items[0].line, 2);
    EXPECT_EQ(csv.items[0].options.frames, 60);
    EXPECT_TRUE(csv.items[0].settings.empty());
    EXPECT_EQ(csv.items[1].options.frames, 20);
    ASSERT_EQ(csv.items[1].options.views.size(), 2u);
    EXPECT_EQ(csv.items[1].options.views[1].yaw_deg, 30);
    EXPECT_EQ(csv.items[1].options.identity, pl::IdentityMode::separate);
    EXPECT_EQ(csv.items[1].line, 3);

    test::write_bytes(dir / "m.jsonl",
                      "{\"name\": \"j1\", \"a\": \"a.jpg\", \"b\": \"b.jpg\", \"size\": 256}\n\n"
                      "{\"name\": \"j2\", \"a\": \"a.jpg\", \"b\": \"b.jpg\", \"ping_pong\": true, "
                      "\"outputs\": \"sheet,report\", \"transfer\": \"linear\"}\n");
    const pl::Manifest lines = pl::read_manifest(dir / "m.jsonl");
    ASSERT_EQ(lines.items.size(), 2u);
    EXPECT_EQ(lines.items[0].options.size, 256);
    EXPECT_EQ(lines.items[1].line, 3);
    EXPECT_TRUE(lines.items[1].options.ping_pong);
    EXPECT_TRUE(lines.items[1].options.sheet);
    EXPECT_FALSE(lines.items[1].options.video);
    EXPECT_FALSE(lines.items[1].options.glb);
    EXPECT_EQ(lines.items[1].options.light.transfer, texture::Transfer::linear);
    EXPECT_EQ(lines.items[0].options.light.transfer, texture::Transfer::automatic);

    // Every option column is read (the camera's and the photo view's too).
    test::write_bytes(dir / "all.csv",
                      "name,a,b,camera,focal_mm,views,photo,photo_light_follows\n"
                      "p,a.jpg,b.jpg,perspective,26,\"front,photo\",b,true\n");
    const pl::Manifest all = pl::read_manifest(dir / "all.csv");
    ASSERT_EQ(all.items.size(), 1u);
    EXPECT_EQ(all.items[0].options.fit.camera, fit::CameraChoice::perspective);
    EXPECT_EQ(all.items[0].options.fit.focal_35mm, 26.0);
    ASSERT_EQ(all.items[0].options.views.size(), 2u);
    EXPECT_TRUE(all.items[0].options.views[1].photo);
    EXPECT_EQ(all.items[0].options.in_photo.photo, 1);
    EXPECT_TRUE(all.items[0].options.in_photo.light_follows);
}

TEST(BatchManifest, ReportsEveryBadRowWithItsLineBeforeAnyWork) {
    test::TempDir dir;
    test::write_bytes(dir / "a.jpg", "x");
    test::write_bytes(dir / "b.jpg", "y");
    fs::create_directory(dir / "folder.jpg");
    struct Case {
        std::string text, needle;
    };
    const std::vector<Case> cases = {
        {"name,a,b\nx,a.jpg,missing.jpg\n",
         "line 2: b: " + (dir / "missing.jpg").string() + " does not exist"},
        {"name,a,b\nx,folder.jpg,b.jpg\n", "is not a regular file"},
        {"name,a,b\nx,,b.jpg\n", "line 2: a: no photo given"},
        {"name,a,b,colour\nx,a.jpg,b.jpg,red\n", "line 1: unknown column 'colour'"},
        {"name,a\nx,a.jpg\n", "line 1: no 'b' column"},
        {"name,a,b,a\nx,a.jpg,b.jpg,a.jpg\n", "column 'a' appears twice"},
        {"name,a,b,frames\nx,a.jpg,b.jpg,1\n", "line 2: frames 1: expected 2..10000"},
        {"name,a,b,frames\nx,a.jpg,b.jpg,ten\n", "line 2: frames: 'ten' is not a whole number"},
        {"name,a,b,views\nx,a.jpg,b.jpg,up\n", "line 2: views: 'up' is not front, side"},
        {"name,a,b,identity\nx,a.jpg,b.jpg,both\n", "line 2: identity:"},
        {"name,a,b,ping_pong\nx,a.jpg,b.jpg,maybe\n", "'maybe' is not true or false"},
        {"name,a,b,outputs\nx,a.jpg,b.jpg,sheet,\n", "fields where the header has"},
        {"name,a,b,outputs\nx,a.jpg,b.jpg,png\n", "'png' is not an output"},
        {"name,a,b,transfer\nx,a.jpg,b.jpg,gamma\n", "line 2: transfer:"},
        {"name,a,b,photo\nx,a.jpg,b.jpg,c\n", "line 2: photo:"},
        {"name,a,b,camera\nx,a.jpg,b.jpg,fisheye\n", "line 2: camera:"},
        {"name,a,b\nx,a.jpg,b.jpg\nx,a.jpg,b.jpg\n", "line 3: name 'x' is used by an earlier row"},
        {"name,a,b\n../up,a.jpg,b.jpg\n", "line 2: name '../up' is not a folder name"},
        {"name,a,b\n.hidden,a.jpg,b.jpg\n", "name '.hidden' is not a folder name"},
        {"name,a,b\nindex.jsonl,a.jpg,b.jpg\n", "the batch's own file"},
        {"name,a,b\n\"x,a.jpg,b.jpg\n", "a quoted field is not closed"},
        {"name,a,b\n", "the manifest has no items"},
        {"", "the manifest is empty"},
    };
    for (const Case& c : cases) {
        const std::string message = manifest_error(dir, c.text);
        EXPECT_NE(message.find(c.needle), std::string::npos) << "manifest:\n"
                                                             << c.text << "message: " << message;
        EXPECT_NE(message.find("m.csv"), std::string::npos) << message;
    }
    // JSON Lines: a line that is no object, a key that is no column, a value of the wrong type.
    const std::string jsonl =
        manifest_error(dir,
                       "{\"name\": \"x\", \"a\": \"a.jpg\", \"b\": \"b.jpg\"}\n[1, 2]\n"
                       "{\"name\": \"y\", \"a\": \"a.jpg\", \"b\": \"b.jpg\", \"tint\": 1}\n"
                       "{\"name\": \"z\", \"a\": \"a.jpg\", \"b\": [\"b.jpg\"]}\n",
                       "m.jsonl");
    EXPECT_NE(jsonl.find("3 problems"), std::string::npos) << jsonl;
    EXPECT_NE(jsonl.find("line 2: not a JSON object"), std::string::npos) << jsonl;
    EXPECT_NE(jsonl.find("line 3: unknown column 'tint'"), std::string::npos) << jsonl;
    EXPECT_NE(jsonl.find("line 4: b: expected a string"), std::string::npos) << jsonl;
    // Every bad row at once, not only the first.
    const std::string many = manifest_error(
        dir, "name,a,b,frames\nx,a.jpg,b.jpg,1\ny,a.jpg,nope.jpg,\nx,a.jpg,b.jpg,\n");
    EXPECT_NE(many.find("3 problems"), std::string::npos) << many;
    for (const char* needle : {"line 2", "line 3", "line 4"})
        EXPECT_NE(many.find(needle), std::string::npos) << many;
}

TEST(BatchShard, ShardsCoverTheManifestExactlyOnce) {
    for (int count = 1; count <= 7; ++count) {
        std::vector<int> owners(23, 0);
        for (int k = 1; k <= count; ++k) {
            const pl::Shard shard = pl::parse_shard(fmt::format("{}/{}", k, count));
            EXPECT_EQ(shard.name(), fmt::format("{}/{}", k, count));
            std::size_t held = 0;
            for (std::size_t i = 0; i < owners.size(); ++i) {
                owners[i] += shard.holds(i);
                held += shard.holds(i);
            }
            EXPECT_EQ(shard.size(owners.size()), held) << shard.name();
        }
        EXPECT_TRUE(std::all_of(owners.begin(), owners.end(), [](int n) { return n == 1; }))
            << count << " shards";
    }
    EXPECT_EQ(pl::parse_shard("+2/3").name(), "2/3");
    for (const char* bad : {"0/3", "4/3", "3", "a/b", "1/0", "-1/2", "1/2/3", "", "1 /2", "1/2x"})
        EXPECT_THROW(pl::parse_shard(bad), Error) << bad;
}

TEST(BatchShard, TakesTheShardFromSlurmOrKubernetes) {
    std::map<std::string, std::string> env;
    auto get = [&](const char* name) -> const char* {
        const auto it = env.find(name);
        return it == env.end() ? nullptr : it->second.c_str();
    };
    EXPECT_FALSE(pl::shard_from_environment(std::nullopt, get));
    env = {{"SLURM_ARRAY_TASK_ID", "2"}, {"SLURM_ARRAY_TASK_COUNT", "4"}};
    EXPECT_EQ(pl::shard_from_environment(std::nullopt, get)->name(), "3/4");
    env["SLURM_ARRAY_TASK_MIN"] = "1";  // --array=1-4
    EXPECT_EQ(pl::shard_from_environment(std::nullopt, get)->name(), "2/4");
    env = {{"SLURM_ARRAY_TASK_ID", "6"},
           {"SLURM_ARRAY_TASK_COUNT", "4"},
           {"SLURM_ARRAY_TASK_MIN", "0"}};  // --array=0-7:2: not a shard
    EXPECT_THROW(pl::shard_from_environment(std::nullopt, get), Error);
    env = {{"SLURM_ARRAY_TASK_ID", "1"}};
    EXPECT_THROW(pl::shard_from_environment(std::nullopt, get), Error);
    env = {{"JOB_COMPLETION_INDEX", "0"}};
    EXPECT_EQ(pl::shard_from_environment(5, get)->name(), "1/5");
    EXPECT_THROW(pl::shard_from_environment(std::nullopt, get), Error);
    env = {{"JOB_COMPLETION_INDEX", "5"}};
    EXPECT_THROW(pl::shard_from_environment(5, get), Error);
    env.clear();
    EXPECT_THROW(pl::shard_from_environment(3, get), Error);
}

TEST(BatchCli, BadManifestOrFolderWritesNothing) {
    test::TempDir dir;
    test::write_bytes(dir / "m.csv", "name,a,b\nx,nope.jpg,b.jpg\n");
    const test::CliResult bad =
        test::run_cli({"batch", (dir / "m.csv").string(), "-o", (dir / "out").string()});
    EXPECT_EQ(bad.exit_code, 2);
    test::expect_one_error_line(bad, "line 2: a:");
    EXPECT_FALSE(fs::exists(dir / "out"));

    const test::CliResult outputs = test::run_cli(
        {"batch", (dir / "m.csv").string(), "-o", (dir / "out").string(), "--outputs", "pngs"});
    EXPECT_EQ(outputs.exit_code, 2);
    test::expect_one_error_line(outputs, "--outputs pngs: 'pngs' is not an output");

    // An existing folder of the user's is not a batch folder: refused, untouched.
    FACETWEEN_REQUIRE_DATA(test::model_dir());
    test::write_bytes(dir / "m.csv", london_manifest({"001"}));
    fs::create_directory(dir / "mine");
    test::write_bytes(dir / "mine" / "keep.txt", "precious");
    const test::CliResult mine =
        test::run_cli({"batch", (dir / "m.csv").string(), "-o", (dir / "mine").string(), "--model",
                       test::model_dir().string()});
    EXPECT_EQ(mine.exit_code, 6);
    test::expect_one_error_line(mine, "is not a batch folder");
    EXPECT_EQ(test::listing(dir / "mine"), std::vector<std::string>{"keep.txt"});
}

/// Two good pairs, a photo without a face and a truncated JPEG: the good items are written, the
/// bad ones recorded, exit 7; a rerun skips the finished ones and tries the failed ones again.
TEST(BatchCli, FailuresStayWithTheirItem) {
    FACETWEEN_REQUIRE_DATA(pair_photo("london_005_smile.jpg"));
    FACETWEEN_REQUIRE_DATA(test::model_dir());
    test::TempDir dir;
    const std::string smile = test::read_bytes(pair_photo("london_001_smile.jpg"));
    test::write_bytes(dir / "truncated.jpg", smile.substr(0, smile.size() / 3));
    std::string manifest = london_manifest({"001", "005"});
    manifest += fmt::format("noface,{},{}\n",
                            (test::faces_dir() / "bad" / "nofaces_faceapi_white.png").string(),
                            pair_photo("london_001_smile.jpg").string());
    manifest +=
        fmt::format("cut,{},truncated.jpg\n", pair_photo("london_001_neutral.jpg").string());
    test::write_bytes(dir / "m.csv", manifest);
    const std::vector<std::string> args = {
        "batch",     (dir / "m.csv").string(), "-o",      (dir / "out").string(),
        "--outputs", "sheet,report",           "--model", test::model_dir().string()};
    const test::CliResult first = test::run_cli(args);
    EXPECT_EQ(first.exit_code, 7) << first.err;
    EXPECT_NE(first.err.find("facetween: error: 2 of 4 items failed"), std::string::npos)
        << first.err;
    const std::vector<json> index = read_index(dir / "out");
    ASSERT_EQ(index.size(), 4u);
    EXPECT_EQ(index[0]["name"], "l001");
    EXPECT_EQ(index[0]["status"], "done");
    EXPECT_EQ(index[1]["status"], "done");
    EXPECT_EQ(index[0]["outputs"], json({"report.json", "sheet.png"}));
    EXPECT_EQ(index[2]["status"], "failed");
    EXPECT_EQ(index[2]["error"]["kind"], "no_face");
    EXPECT_EQ(index[2]["error"]["exit_code"], 4);
    EXPECT_EQ(index[3]["status"], "failed");
    EXPECT_EQ(index[3]["error"]["kind"], "input");
    EXPECT_EQ(index[3]["line"], 5);
    for (const char* name : {"l001", "l005"}) {
        EXPECT_TRUE(fs::is_regular_file(dir / "out" / name / "report.json")) << name;
        EXPECT_FALSE(fs::exists(dir / "out" / name / "morph.mp4")) << name;
    }
    EXPECT_FALSE(fs::exists(dir / "out" / "noface"));
    EXPECT_TRUE(fs::is_regular_file(dir / "out" / "overview.png"));
    EXPECT_TRUE(leftovers(dir / "out").empty());

    const auto report_time = fs::last_write_time(dir / "out" / "l001" / "report.json");
    const test::CliResult again = test::run_cli(args);
    EXPECT_EQ(again.exit_code, 7) << again.err;
    EXPECT_NE(again.err.find("2 skipped (done before)"), std::string::npos) << again.err;
    EXPECT_EQ(fs::last_write_time(dir / "out" / "l001" / "report.json"), report_time);
    EXPECT_EQ(read_index(dir / "out").size(), 4u);
}

/// Three shards run one after the other into one folder: each writes only its items, the last
/// one (which sees every item's outcome) writes the index; --merge writes it again the same.
TEST(BatchCli, ShardsWriteTheirItemsAndTheLastWritesTheIndex) {
    FACETWEEN_REQUIRE_DATA(pair_photo("london_025_smile.jpg"));
    FACETWEEN_REQUIRE_DATA(test::model_dir());
    test::TempDir dir;
    test::write_bytes(dir / "m.csv", london_manifest({"001", "005", "006", "025"}));
    const fs::path out = dir / "out";
    for (int k = 1; k <= 3; ++k) {
        const test::CliResult shard =
            test::run_cli({"batch", (dir / "m.csv").string(), "-o", out.string(), "--shard",
                           fmt::format("{}/3", k), "--outputs", "report", "--jobs", "1", "--model",
                           test::model_dir().string()});
        ASSERT_EQ(shard.exit_code, 0) << shard.err;
        EXPECT_EQ(fs::exists(out / "index.jsonl"), k == 3) << "after shard " << k;
    }
    // Item i belongs to shard i mod 3 + 1.
    const std::vector<json> index = read_index(out);
    ASSERT_EQ(index.size(), 4u);
    const char* shards[] = {"1/3", "2/3", "3/3", "1/3"};
    for (std::size_t i = 0; i < index.size(); ++i) {
        EXPECT_EQ(index[i]["status"], "done");
        EXPECT_EQ(index[i]["shard"], shards[i]) << index[i]["name"];
        EXPECT_EQ(test::listing(out / index[i]["name"].get<std::string>()),
                  (std::vector<std::string>{".facetween-output", "report.json"}));
    }
    const std::string written = test::read_bytes(out / "index.jsonl");
    const test::CliResult merge = test::run_cli({"batch", "--merge", out.string()});
    EXPECT_EQ(merge.exit_code, 0) << merge.err;
    EXPECT_EQ(test::read_bytes(out / "index.jsonl"), written);

    // A merge while an item is missing says so: exit 7, the item pending.
    fs::remove_all(out / "l006");
    const test::CliResult partial = test::run_cli({"batch", "--merge", out.string()});
    EXPECT_EQ(partial.exit_code, 7);
    EXPECT_NE(partial.err.find("facetween: error: 1 of 4 items are not done (0 failed, 1 pending)"),
              std::string::npos)
        << partial.err;
    EXPECT_EQ(read_index(out)[2]["status"], "pending");
    const test::CliResult no_batch = test::run_cli({"batch", "--merge", dir.path().string()});
    EXPECT_EQ(no_batch.exit_code, 6);
    test::expect_one_error_line(no_batch, "is not a batch folder");
}

/// The whole process SIGKILLed at 5 random moments, then run to the end: every item done exactly
/// once, nothing lost, no temporary folder or lock left.
TEST(BatchCli, ResumesAfterSigkillAtRandomPoints) {
    FACETWEEN_REQUIRE_DATA(pair_photo("london_021_smile.jpg"));
    FACETWEEN_REQUIRE_DATA(test::model_dir());
    ASSERT_FALSE(test::cli_path().empty()) << "FACETWEEN_CLI is not set (run through CTest)";
    test::TempDir dir;
    const std::vector<std::string> ids = {"001", "005", "006", "021"};
    test::write_bytes(dir / "m.csv", london_manifest(ids));
    const fs::path out = dir / "out";
    const std::vector<std::string> args = {"batch",     (dir / "m.csv").string(),
                                           "-o",        out.string(),
                                           "--outputs", "sheet,report",
                                           "--jobs",    "2",
                                           "--model",   test::model_dir().string()};
    const unsigned seed = std::random_device{}();
    std::mt19937 rng(seed);
    SCOPED_TRACE(fmt::format("seed {}", seed));
    std::uniform_int_distribution<int> delay_ms(200, 5000);
    std::map<std::string, fs::file_time_type> finished;  // a finished item is never redone
    for (int round = 0; round < 5; ++round) {
        const int delay = delay_ms(rng);
        test::Child child(args, dir / fmt::format("err_{}", round));
        ASSERT_TRUE(child.started());
        std::this_thread::sleep_for(std::chrono::milliseconds(delay));
        child.signal(SIGKILL);
        child.wait();
        // Whatever the moment: each item folder is complete or absent.
        for (const std::string& id : ids) {
            const fs::path item = out / ("l" + id);
            if (!fs::exists(item))
                continue;
            EXPECT_TRUE(fs::is_regular_file(item / "report.json")) << item << " round " << round;
            EXPECT_TRUE(fs::is_regular_file(item / "sheet.png")) << item << " round " << round;
            const auto time = fs::last_write_time(item / "report.json");
            if (finished.count(id)) {
                EXPECT_EQ(finished[id], time) << item << " was written again";
            }
            finished[id] = time;
        }
    }
    const test::CliResult last = test::run_cli(args);
    ASSERT_EQ(last.exit_code, 0) << last.err;
    for (const auto& [id, time] : finished)
        EXPECT_EQ(fs::last_write_time(out / ("l" + id) / "report.json"), time) << id;
    const std::vector<json> index = read_index(out);
    ASSERT_EQ(index.size(), ids.size());
    std::set<std::string> names;
    for (const json& line : index) {
        EXPECT_EQ(line["status"], "done") << line.dump();
        names.insert(line["name"].get<std::string>());
    }
    EXPECT_EQ(names.size(), ids.size());
    EXPECT_TRUE(leftovers(out).empty()) << fmt::format("{}", fmt::join(leftovers(out), ", "));
    std::vector<std::string> expected = {".facetween-batch", "index.jsonl", "overview.png"};
    for (const std::string& id : ids)
        expected.push_back("l" + id);
    std::sort(expected.begin(), expected.end());
    EXPECT_EQ(test::listing(out), expected);
}

}  // namespace
}  // namespace facetween
