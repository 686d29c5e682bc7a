// Atomic files and staged output folders: a failure leaves no temporary file or folder, an
// existing result is kept unless overwriting was asked for, and commit replaces in one step.

#include "facetween/io/files.hpp"

#include <sys/stat.h>

#include <algorithm>
#include <filesystem>
#include <functional>
#include <map>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "facetween/core/error.hpp"
#include "test_support.hpp"

namespace facetween::io {
namespace {
namespace fs = std::filesystem;

using test::listing;

OutputFolderOptions overwrite() {
    OutputFolderOptions options;
    options.overwrite = true;
    return options;
}

/// The message of the Error `f` throws ("" when it throws none).
std::string message_of(const std::function<void()>& f) {
    try {
        f();
    } catch (const Error& e) {
        return e.what();
    }
    return "";
}

/// An output folder at `target` as facetween writes it: `files` (name -> contents) committed.
void write_output(const fs::path& target, const std::map<std::string, std::string>& files,
                  const OutputFolderOptions& options = {}) {
    StagedDirectory staged(target, options);
    for (const auto& [name, text] : files) {
        fs::create_directories((staged.path() / name).parent_path());
        write_text_atomic(staged.path() / name, text);
    }
    staged.commit();
}

ErrorKind kind_of(const std::function<void()>& f) {
    try {
        f();
    } catch (const Error& e) {
        return e.kind();
    }
    return ErrorKind::internal;  // "no error" is reported as a kind no test expects here
}

TEST(Files, ReadFileReadsAndLimits) {
    test::TempDir dir;
    test::write_bytes(dir / "a.bin", std::string("abc\0def", 7));
    const auto bytes = read_file(dir / "a.bin");
    ASSERT_EQ(bytes.size(), 7u);
    EXPECT_EQ(bytes[4], 'd');
    EXPECT_EQ(kind_of([&] { read_file(dir / "a.bin", 6); }), ErrorKind::input);
    EXPECT_EQ(read_file(dir / "a.bin", 7).size(), 7u);
    test::write_bytes(dir / "empty", "");
    EXPECT_TRUE(read_file(dir / "empty").empty());
}

TEST(Files, MappedFileMapsAndRefusesWhatReadFileRefuses) {
    test::TempDir dir;
    test::write_bytes(dir / "a.bin", std::string("abc\0def", 7));
    const MappedFile mapped(dir / "a.bin");
    ASSERT_EQ(mapped.bytes().size(), 7u);
    EXPECT_EQ(mapped.bytes()[4], 'd');
    mapped.release_pages();  // read again from the file when next touched
    EXPECT_EQ(mapped.bytes()[6], 'f');
    MappedFile moved = MappedFile(dir / "a.bin");
    moved = MappedFile(dir / "a.bin");
    EXPECT_EQ(moved.bytes()[0], 'a');
    EXPECT_EQ(kind_of([&] { MappedFile(dir / "a.bin", 6); }), ErrorKind::input);
    test::write_bytes(dir / "empty", "");
    EXPECT_TRUE(MappedFile(dir / "empty").bytes().empty());
    EXPECT_EQ(kind_of([&] { MappedFile(dir / "missing"); }), ErrorKind::input);
    EXPECT_EQ(kind_of([&] { MappedFile{dir.path()}; }), ErrorKind::input);
}

TEST(Files, WriteFileAtomicWritesAndLeavesNoTemporaryFile) {
    test::TempDir dir;
    write_text_atomic(dir / "out.txt", "first");
    EXPECT_EQ(test::read_bytes(dir / "out.txt"), "first");
    write_text_atomic(dir / "out.txt", "second");
    EXPECT_EQ(test::read_bytes(dir / "out.txt"), "second");
    EXPECT_EQ(listing(dir.path()), std::vector<std::string>{"out.txt"});
}

TEST(Files, WriteFileAtomicKeepsAnExistingFileUnlessOverwrite) {
    test::TempDir dir;
    write_text_atomic(dir / "keep.txt", "earlier");
    WriteOptions keep;
    keep.overwrite = false;
    EXPECT_EQ(kind_of([&] { write_text_atomic(dir / "keep.txt", "later", keep); }),
              ErrorKind::output);
    EXPECT_EQ(test::read_bytes(dir / "keep.txt"), "earlier");
    write_text_atomic(dir / "new.txt", "fresh", keep);
    EXPECT_EQ(test::read_bytes(dir / "new.txt"), "fresh");
    EXPECT_EQ(listing(dir.path()), (std::vector<std::string>{"keep.txt", "new.txt"}));
}

TEST(Files, FailedWritesLeaveNothingBehind) {
    test::TempDir dir;
    // Into a folder that does not exist.
    EXPECT_EQ(kind_of([&] { write_text_atomic(dir / "missing" / "a.txt", "x"); }),
              ErrorKind::output);
    // Over a folder: the folder and its content stay.
    fs::create_directory(dir / "folder");
    test::write_bytes(dir / "folder" / "inside", "kept");
    EXPECT_EQ(kind_of([&] { write_text_atomic(dir / "folder", "x"); }), ErrorKind::output);
    EXPECT_EQ(test::read_bytes(dir / "folder" / "inside"), "kept");
    // Under a regular file (ENOTDIR, which stops root too).
    test::write_bytes(dir / "file", "plain");
    EXPECT_EQ(kind_of([&] { write_text_atomic(dir / "file" / "a.txt", "x"); }), ErrorKind::output);
    EXPECT_EQ(listing(dir.path()), (std::vector<std::string>{"file", "folder"}));
    EXPECT_EQ(listing(dir / "folder"), std::vector<std::string>{"inside"});
    // Over a FIFO (not a regular file): the node stays.
    ASSERT_EQ(::mkfifo((dir / "pipe").c_str(), 0600), 0);
    EXPECT_EQ(kind_of([&] { write_text_atomic(dir / "pipe", "x"); }), ErrorKind::output);
    EXPECT_TRUE(fs::is_fifo(dir / "pipe"));
    EXPECT_EQ(listing(dir.path()), (std::vector<std::string>{"file", "folder", "pipe"}));
}

TEST(StagedDirectory, CommitMovesTheStagedFolderIntoPlace) {
    test::TempDir dir;
    const fs::path target = dir / "out";
    {
        StagedDirectory staged(target, {});
        EXPECT_EQ(staged.path().parent_path(), dir.path());
        EXPECT_EQ(staged.path().filename().string().rfind(".out.partial-", 0), 0u);
        EXPECT_FALSE(fs::exists(target)) << "nothing at the target before commit";
        write_text_atomic(staged.path() / "report.json", "{}");
        fs::create_directory(staged.path() / "meshes");
        write_text_atomic(staged.path() / "meshes" / "t0.obj", "v 0 0 0\n");
        staged.commit();
        EXPECT_FALSE(fs::exists(staged.path()));
    }
    EXPECT_EQ(test::read_bytes(target / "report.json"), "{}");
    EXPECT_EQ(listing(dir.path()), std::vector<std::string>{"out"}) << "no lock file left";
    // The marker lists what was written, with sizes.
    const auto marker = nlohmann::json::parse(test::read_bytes(target / output_marker_name));
    EXPECT_EQ(marker["written_by"], "facetween");
    EXPECT_EQ(marker["files"],
              nlohmann::json({{"report.json", 2}, {"meshes", "folder"}, {"meshes/t0.obj", 8}}));
}

TEST(StagedDirectory, AFailedRunLeavesNoPartialFolder) {
    test::TempDir dir;
    try {
        StagedDirectory staged(dir / "out", {});
        write_text_atomic(staged.path() / "half.txt", "half");
        throw std::runtime_error("the run fails here");
    } catch (const std::runtime_error&) {
    }
    EXPECT_TRUE(listing(dir.path()).empty());
}

TEST(StagedDirectory, AnExistingTargetIsKeptUnlessOverwrite) {
    test::TempDir dir;
    const fs::path target = dir / "out";
    write_output(target, {{"old.txt", "earlier result"}});
    EXPECT_EQ(kind_of([&] { StagedDirectory staged(target, {}); }), ErrorKind::output);
    EXPECT_EQ(test::read_bytes(target / "old.txt"), "earlier result");
    EXPECT_EQ(listing(dir.path()), std::vector<std::string>{"out"});

    {
        StagedDirectory staged(target, overwrite());
        write_text_atomic(staged.path() / "new.txt", "new result");
        EXPECT_EQ(test::read_bytes(target / "old.txt"), "earlier result") << "kept until commit";
        staged.commit();
    }
    EXPECT_EQ(listing(target), (std::vector<std::string>{output_marker_name, "new.txt"}));
    EXPECT_EQ(listing(dir.path()), std::vector<std::string>{"out"})
        << "no .old or .partial folder left";

    {  // overwrite asked, but the run fails: the earlier result stays
        StagedDirectory staged(target, overwrite());
        write_text_atomic(staged.path() / "newer.txt", "x");
    }
    EXPECT_EQ(listing(target), (std::vector<std::string>{output_marker_name, "new.txt"}));
    EXPECT_EQ(listing(dir.path()), std::vector<std::string>{"out"});
}

TEST(StagedDirectory, OverwriteReplacesOnlyAFolderFacetweenWrote) {
    test::TempDir dir;
    const fs::path target = dir / "out";
    const auto replace = [&] { write_output(target, {{"new.txt", "new"}}, overwrite()); };
    // A folder of the user's: refused, every file kept.
    fs::create_directories(target / "sub");
    test::write_bytes(target / "keep.txt", "precious");
    test::write_bytes(target / "sub" / "more.txt", "also precious");
    EXPECT_NE(message_of(replace).find("not written by facetween"), std::string::npos);
    EXPECT_EQ(test::read_bytes(target / "keep.txt"), "precious");
    EXPECT_EQ(test::read_bytes(target / "sub" / "more.txt"), "also precious");
    EXPECT_EQ(listing(dir.path()), std::vector<std::string>{"out"});
    fs::remove_all(target);

    // facetween's folder with one file of the user's added: refused, naming it.
    write_output(target, {{"report.json", "{}"}, {"meshes/t0.obj", "v"}});
    test::write_bytes(target / "meshes" / "notes.txt", "mine");
    EXPECT_NE(message_of(replace).find("meshes/notes.txt"), std::string::npos);
    EXPECT_EQ(test::read_bytes(target / "meshes" / "notes.txt"), "mine");
    fs::remove(target / "meshes" / "notes.txt");

    // One of facetween's files changed since: refused.
    test::write_bytes(target / "report.json", "{\"edited\": true}");
    EXPECT_NE(message_of(replace).find("has changed"), std::string::npos);
    EXPECT_EQ(test::read_bytes(target / "report.json"), "{\"edited\": true}");
    test::write_bytes(target / "report.json", "{}");

    // A marker that is not facetween's: refused.
    const std::string marker = test::read_bytes(target / output_marker_name);
    test::write_bytes(target / output_marker_name, "{\"files\": {}}");
    EXPECT_NE(message_of(replace).find("not one facetween wrote"), std::string::npos);
    test::write_bytes(target / output_marker_name, marker);

    // Unchanged: replaced, nothing of the earlier folder left.
    replace();
    EXPECT_EQ(listing(target), (std::vector<std::string>{output_marker_name, "new.txt"}));
    EXPECT_EQ(listing(dir.path()), std::vector<std::string>{"out"});

    // An empty folder holds nothing to lose: replaced.
    fs::remove_all(target);
    fs::create_directory(target);
    replace();
    EXPECT_EQ(test::read_bytes(target / "new.txt"), "new");

    // A symbolic link to a folder: refused, the link and its folder kept.
    fs::create_directory(dir / "elsewhere");
    fs::create_directory_symlink(dir / "elsewhere", dir / "link");
    EXPECT_NE(
        message_of([&] { write_output(dir / "link", {}, overwrite()); }).find("symbolic link"),
        std::string::npos);
    EXPECT_TRUE(fs::is_symlink(dir / "link"));
}

TEST(StagedDirectory, NeverReplacesWhatTheRunReadsTheCurrentOrTheHomeFolder) {
    test::TempDir dir;
    // facetween's own output, which now also holds what a run reads.
    const fs::path target = dir / "out";
    write_output(target, {});
    fs::create_directories(target / "photos");
    // (added by hand after the commit, so the marker does not list it: not replaceable anyway;
    // what matters is which refusal comes first)
    test::write_bytes(target / "photos" / "a.jpg", "photo");
    OutputFolderOptions options = overwrite();
    options.keep = {target / "photos" / "a.jpg"};
    EXPECT_NE(
        message_of([&] { check_output_folder(target, options); }).find("which this run reads"),
        std::string::npos);
    options.keep = {target};  // the model folder itself as OUT
    EXPECT_NE(message_of([&] { check_output_folder(target, options); }).find(" is "),
              std::string::npos);
    fs::remove_all(target / "photos");
    EXPECT_EQ(message_of([&] { check_output_folder(target, overwrite()); }), "");

    {  // the home folder (a temporary one), and a folder holding it
        test::ScopedEnv home("HOME", target.string());
        EXPECT_NE(
            message_of([&] { check_output_folder(target, overwrite()); }).find("your home folder"),
            std::string::npos);
        EXPECT_NE(message_of([&] {
                      check_output_folder(dir.path(), overwrite());
                  }).find("your home folder"),
                  std::string::npos);
        EXPECT_NE(message_of([&] {
                      check_output_folder(target.string() + "/", overwrite());
                  }).find("your home folder"),
                  std::string::npos);
    }
    {  // the current folder, and one above it
        const fs::path cwd = fs::current_path();
        fs::current_path(target);
        const std::string here = message_of([&] { check_output_folder(target, overwrite()); });
        const std::string above = message_of([&] { check_output_folder("..", overwrite()); });
        const std::string up = message_of([&] { check_output_folder("../out", overwrite()); });
        fs::current_path(cwd);
        EXPECT_NE(here.find("the current folder"), std::string::npos) << here;
        EXPECT_NE(above.find("cannot be an output folder"), std::string::npos) << above;
        EXPECT_NE(up.find("the current folder"), std::string::npos) << up;
    }
    EXPECT_TRUE(fs::exists(target / output_marker_name));
}

TEST(StagedDirectory, ASecondRunIntoTheSameTargetIsRefusedAtOnce) {
    test::TempDir dir;
    const fs::path target = dir / "out";
    {
        StagedDirectory first(target, overwrite());
        EXPECT_NE(message_of([&] {
                      StagedDirectory second(target, overwrite());
                  }).find("another facetween run is writing"),
                  std::string::npos);
        write_text_atomic(first.path() / "a.txt", "a");
        first.commit();
    }
    // Released: the next run takes it; a lock file left by a killed run does not stop it.
    test::write_bytes(dir / ".out.lock", "");
    write_output(target, {{"b.txt", "b"}}, overwrite());
    EXPECT_EQ(test::read_bytes(target / "b.txt"), "b");
    EXPECT_EQ(listing(dir.path()), std::vector<std::string>{"out"});
}

TEST(StagedDirectory, AFailedRunRemovesTheFoldersItCreated) {
    test::TempDir dir;
    fs::create_directory(dir / "new");
    {
        StagedDirectory staged(dir / "new" / "deeper" / "still" / "out", {});
        EXPECT_TRUE(fs::is_directory(dir / "new" / "deeper" / "still"));
    }
    EXPECT_EQ(listing(dir / "new"), std::vector<std::string>{}) << "only what it created goes";
    {  // a folder created meanwhile by someone else is not empty: kept
        StagedDirectory staged(dir / "new" / "deeper" / "out", {});
        test::write_bytes(dir / "new" / "deeper" / "mine.txt", "x");
    }
    EXPECT_EQ(listing(dir / "new" / "deeper"), std::vector<std::string>{"mine.txt"});
}

TEST(StagedDirectory, ATargetThatAppearsMeanwhileIsKept) {
    test::TempDir dir;
    const fs::path target = dir / "out";
    {
        StagedDirectory staged(target, {});
        write_text_atomic(staged.path() / "a.txt", "a");
        fs::create_directory(target);  // another process took the name (empty folder)
        EXPECT_EQ(kind_of([&] { staged.commit(); }), ErrorKind::output);
        EXPECT_TRUE(fs::is_empty(target));
    }
    EXPECT_EQ(listing(dir.path()), std::vector<std::string>{"out"});
}

TEST(StagedDirectory, RefusesTargetsThatAreNotNewFolders) {
    test::TempDir dir;
    test::write_bytes(dir / "file", "a file");
    EXPECT_EQ(kind_of([&] { StagedDirectory staged(dir / "file", overwrite()); }),
              ErrorKind::output);
    EXPECT_EQ(test::read_bytes(dir / "file"), "a file");
    for (const char* bad : {"", ".", "..", "/"})
        EXPECT_EQ(kind_of([&] { StagedDirectory staged(bad, overwrite()); }), ErrorKind::output)
            << bad;
    EXPECT_EQ(kind_of([&] { StagedDirectory staged(dir / "file" / "out", {}); }),
              ErrorKind::output);
    EXPECT_EQ(listing(dir.path()), std::vector<std::string>{"file"});
}

TEST(StagedDirectory, TrailingSlashAndMissingParents) {
    test::TempDir dir;
    {
        StagedDirectory staged((dir / "a" / "b" / "out").string() + "/", {});
        EXPECT_EQ(staged.target(), dir / "a" / "b" / "out");
        staged.commit();
    }
    EXPECT_TRUE(fs::is_directory(dir / "a" / "b" / "out"));
}

/// What a run killed with SIGKILL leaves (its temporary folder, its lock file) is removed by the
/// next run for the same target, and only that: other names, symlinks and a live run's lock
/// are left alone.
TEST(StagedDirectory, TheNextRunRemovesWhatAKilledRunLeft) {
    test::TempDir dir;
    const fs::path stale = dir / ".out.partial-0123456789ab";
    fs::create_directories(stale / "meshes");
    test::write_bytes(stale / "meshes" / "t0.0.obj", "v 0 0 0\n");
    fs::create_directory(dir / ".out.partial-notmine");         // not the 12 hex digits
    fs::create_directory(dir / ".other.partial-0123456789ab");  // another target's
    fs::create_directory(dir / "elsewhere");
    test::write_bytes(dir / "elsewhere" / "keep.txt", "precious");
    fs::create_directory_symlink(dir / "elsewhere", dir / ".out.partial-aaaaaaaaaaaa");
    {
        StagedDirectory staged(dir / "out", {});
        staged.commit();
    }
    EXPECT_FALSE(fs::exists(stale));
    EXPECT_TRUE(fs::is_directory(dir / ".out.partial-notmine"));
    EXPECT_TRUE(fs::is_directory(dir / ".other.partial-0123456789ab"));
    EXPECT_TRUE(fs::is_symlink(dir / ".out.partial-aaaaaaaaaaaa"));
    EXPECT_EQ(test::read_bytes(dir / "elsewhere" / "keep.txt"), "precious");

    // A finished target that is not written again: remove_stale_output cleans beside it, but
    // never while a live run holds the lock.
    fs::create_directory(dir / ".out.partial-00000000beef");
    test::write_bytes(dir / ".out.lock", "");
    {
        StagedDirectory live(dir / "next", {});  // holds .next.lock
        fs::create_directory(dir / ".next.partial-00000000cafe");
        EXPECT_FALSE(remove_stale_output(dir / "next"));
        EXPECT_TRUE(fs::exists(dir / ".next.partial-00000000cafe"));
        fs::remove(dir / ".next.partial-00000000cafe");
    }
    EXPECT_TRUE(remove_stale_output(dir / "out"));
    EXPECT_FALSE(fs::exists(dir / ".out.partial-00000000beef"));
    EXPECT_FALSE(fs::exists(dir / ".out.lock"));
    EXPECT_FALSE(remove_stale_output(dir / "out"));  // nothing left to remove
    EXPECT_TRUE(fs::is_directory(dir / "out"));
}

}  // namespace
}  // namespace facetween::io
