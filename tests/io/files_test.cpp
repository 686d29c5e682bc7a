// Atomic files and staged output folders: a failure leaves no temporary file or folder, an
// existing result is kept unless overwriting was asked for, and commit replaces in one step.

#include "facetween/io/files.hpp"

#include <sys/stat.h>

#include <algorithm>
#include <filesystem>
#include <functional>

#include <gtest/gtest.h>

#include "facetween/core/error.hpp"
#include "test_support.hpp"

namespace facetween::io {
namespace {
namespace fs = std::filesystem;

std::vector<std::string> listing(const fs::path& dir) {
    std::vector<std::string> names;
    for (const auto& entry : fs::directory_iterator(dir))
        names.push_back(entry.path().filename().string());
    std::sort(names.begin(), names.end());
    return names;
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
        StagedDirectory staged(target, false);
        EXPECT_EQ(staged.path().parent_path(), dir.path());
        EXPECT_EQ(staged.path().filename().string().rfind(".out.partial-", 0), 0u);
        EXPECT_FALSE(fs::exists(target)) << "nothing at the target before commit";
        write_text_atomic(staged.path() / "report.json", "{}");
        staged.commit();
        EXPECT_FALSE(fs::exists(staged.path()));
    }
    EXPECT_EQ(test::read_bytes(target / "report.json"), "{}");
    EXPECT_EQ(listing(dir.path()), std::vector<std::string>{"out"});
}

TEST(StagedDirectory, AFailedRunLeavesNoPartialFolder) {
    test::TempDir dir;
    try {
        StagedDirectory staged(dir / "out", false);
        write_text_atomic(staged.path() / "half.txt", "half");
        throw std::runtime_error("the run fails here");
    } catch (const std::runtime_error&) {
    }
    EXPECT_TRUE(listing(dir.path()).empty());
}

TEST(StagedDirectory, AnExistingTargetIsKeptUnlessOverwrite) {
    test::TempDir dir;
    const fs::path target = dir / "out";
    fs::create_directory(target);
    test::write_bytes(target / "old.txt", "earlier result");
    EXPECT_EQ(kind_of([&] { StagedDirectory staged(target, false); }), ErrorKind::output);
    EXPECT_EQ(test::read_bytes(target / "old.txt"), "earlier result");
    EXPECT_EQ(listing(dir.path()), std::vector<std::string>{"out"});

    {
        StagedDirectory staged(target, true);
        write_text_atomic(staged.path() / "new.txt", "new result");
        EXPECT_EQ(test::read_bytes(target / "old.txt"), "earlier result") << "kept until commit";
        staged.commit();
    }
    EXPECT_EQ(listing(target), std::vector<std::string>{"new.txt"});
    EXPECT_EQ(listing(dir.path()), std::vector<std::string>{"out"})
        << "no .old or .partial folder left";

    {  // overwrite asked, but the run fails: the earlier result stays
        StagedDirectory staged(target, true);
        write_text_atomic(staged.path() / "newer.txt", "x");
    }
    EXPECT_EQ(listing(target), std::vector<std::string>{"new.txt"});
    EXPECT_EQ(listing(dir.path()), std::vector<std::string>{"out"});
}

TEST(StagedDirectory, ATargetThatAppearsMeanwhileIsKept) {
    test::TempDir dir;
    const fs::path target = dir / "out";
    {
        StagedDirectory staged(target, false);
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
    EXPECT_EQ(kind_of([&] { StagedDirectory staged(dir / "file", true); }), ErrorKind::output);
    EXPECT_EQ(test::read_bytes(dir / "file"), "a file");
    for (const char* bad : {"", ".", "..", "/"})
        EXPECT_EQ(kind_of([&] { StagedDirectory staged(bad, true); }), ErrorKind::output) << bad;
    EXPECT_EQ(kind_of([&] { StagedDirectory staged(dir / "file" / "out", false); }),
              ErrorKind::output);
    EXPECT_EQ(listing(dir.path()), std::vector<std::string>{"file"});
}

TEST(StagedDirectory, TrailingSlashAndMissingParents) {
    test::TempDir dir;
    {
        StagedDirectory staged((dir / "a" / "b" / "out").string() + "/", false);
        EXPECT_EQ(staged.target(), dir / "a" / "b" / "out");
        staged.commit();
    }
    EXPECT_TRUE(fs::is_directory(dir / "a" / "b" / "out"));
}

}  // namespace
}  // namespace facetween::io
