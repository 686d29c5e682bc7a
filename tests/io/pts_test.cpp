// The ibug .pts reader and writer: 1-based on disk, 0-based in memory; every malformed file is
// Error(input) "file:line: what".

#include "facetween/io/pts.hpp"

#include <filesystem>

#include <gtest/gtest.h>

#include "facetween/core/error.hpp"
#include "test_support.hpp"

namespace facetween::io {
namespace {

TEST(Pts, ReadsOneBasedFilesIntoZeroBasedPoints) {
    const auto points = parse_pts("version: 1\nn_points: 3\n{\n1 1\n3.5 4\n-2 1e2\n}\n", "a.pts");
    ASSERT_EQ(points.size(), 3u);
    EXPECT_FLOAT_EQ(points[0].x(), 0.0f);
    EXPECT_FLOAT_EQ(points[0].y(), 0.0f);
    EXPECT_FLOAT_EQ(points[1].x(), 2.5f);
    EXPECT_FLOAT_EQ(points[1].y(), 3.0f);
    EXPECT_FLOAT_EQ(points[2].x(), -3.0f);
    EXPECT_FLOAT_EQ(points[2].y(), 99.0f);
}

TEST(Pts, AcceptsCrLfTabsAndBlankLines) {
    const auto points =
        parse_pts("version: 1\r\n\r\nn_points:\t2\r\n{\r\n 1\t2 \r\n3  4\r\n}\r\n\r\n", "dos.pts");
    ASSERT_EQ(points.size(), 2u);
    EXPECT_FLOAT_EQ(points[0].y(), 1.0f);
    EXPECT_FLOAT_EQ(points[1].x(), 2.0f);
}

TEST(Pts, WriteThenReadRoundTrips) {
    test::TempDir dir;
    std::vector<Eigen::Vector2f> points;
    for (int i = 0; i < 68; ++i)
        points.emplace_back(0.125f * i, 300.0f - 1.75f * i);
    points.emplace_back(0.0f, 0.0f);
    const std::string text = format_pts(points);
    EXPECT_NE(text.find("n_points: 69\n"), std::string::npos);
    EXPECT_NE(text.find("\n1.000 1.000\n}"), std::string::npos)
        << "the point (0, 0) is (1, 1) on disk";
    write_pts(dir / "face.pts", points);
    const auto back = read_pts(dir / "face.pts");
    ASSERT_EQ(back.size(), points.size());
    for (std::size_t i = 0; i < points.size(); ++i)
        EXPECT_LE((back[i] - points[i]).norm(), 1e-3f) << i;
    EXPECT_EQ(parse_pts(format_pts({}), "empty.pts").size(), 0u);
}

TEST(Pts, NonFinitePointsAreNotWritten) {
    EXPECT_THROW(format_pts({Eigen::Vector2f(1.0f, std::nanf(""))}), Error);
}

struct Malformed {
    const char* what;
    const char* text;
    int line;
};

TEST(Pts, MalformedFilesNameTheFileAndTheLine) {
    const Malformed cases[] = {
        {"empty", "", 1},
        {"no header", "n_points: 1\n{\n1 1\n}\n", 1},
        {"wrong version", "version: 2\nn_points: 1\n{\n1 1\n}\n", 1},
        {"misspelt count", "version: 1\nn_point: 1\n{\n1 1\n}\n", 2},
        {"count not a number", "version: 1\nn_points: many\n{\n1 1\n}\n", 2},
        {"negative count", "version: 1\nn_points: -1\n{\n}\n", 2},
        {"absurd count", "version: 1\nn_points: 999999999\n{\n}\n", 2},
        {"missing {", "version: 1\nn_points: 1\n1 1\n}\n", 3},
        {"fewer points", "version: 1\nn_points: 3\n{\n1 1\n2 2\n}\n", 6},
        {"more points", "version: 1\nn_points: 1\n{\n1 1\n2 2\n}\n", 5},
        {"not a number", "version: 1\nn_points: 1\n{\n1 abc\n}\n", 4},
        {"comma", "version: 1\nn_points: 1\n{\n1,5 2\n}\n", 4},
        {"NaN", "version: 1\nn_points: 1\n{\nnan 1\n}\n", 4},
        {"inf", "version: 1\nn_points: 1\n{\n1 inf\n}\n", 4},
        {"overflow", "version: 1\nn_points: 1\n{\n1e39 1\n}\n", 4},
        {"one coordinate", "version: 1\nn_points: 1\n{\n12\n}\n", 4},
        {"three coordinates", "version: 1\nn_points: 1\n{\n1 2 3\n}\n", 4},
        {"missing }", "version: 1\nn_points: 1\n{\n1 2\n", 5},
        {"trailing junk", "version: 1\nn_points: 1\n{\n1 2\n}\nextra\n", 6},
        {"line numbers count blank lines", "version: 1\n\nn_points: 1\n{\n\n1 x\n}\n", 6},
        {"binary", "version: 1\nn_points: 1\n{\n\x01\x02 \xff\n}\n", 4},
    };
    for (const Malformed& c : cases) {
        SCOPED_TRACE(c.what);
        try {
            parse_pts(c.text, "bad.pts");
            ADD_FAILURE() << "no error";
        } catch (const Error& e) {
            EXPECT_EQ(e.kind(), ErrorKind::input);
            const std::string prefix = "bad.pts:" + std::to_string(c.line) + ": ";
            EXPECT_EQ(std::string(e.what()).rfind(prefix, 0), 0u) << e.what();
        }
    }
}

TEST(Pts, ReadingMissingOrMalformedFilesNamesThePath) {
    test::TempDir dir;
    try {
        read_pts(dir / "none.pts");
        ADD_FAILURE() << "no error";
    } catch (const Error& e) {
        EXPECT_EQ(e.kind(), ErrorKind::input);
        EXPECT_NE(std::string(e.what()).find("none.pts"), std::string::npos);
    }
    test::write_bytes(dir / "bad.pts", "version: 1\nn_points: 1\n{\n1 q\n}\n");
    try {
        read_pts(dir / "bad.pts");
        ADD_FAILURE() << "no error";
    } catch (const Error& e) {
        EXPECT_EQ(e.kind(), ErrorKind::input);
        EXPECT_NE(std::string(e.what()).find((dir / "bad.pts").string() + ":4:"), std::string::npos)
            << e.what();
    }
}

}  // namespace
}  // namespace facetween::io
