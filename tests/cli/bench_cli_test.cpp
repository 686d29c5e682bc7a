// `facetween bench`: the JSON has the documented structure (Table 1 rows at 3448, 16759 and
// 29587 vertices, the stages), its values are positive and agree with each other, and the error
// paths give one line and the documented exit code.

#include <filesystem>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "test_support.hpp"

namespace facetween {
namespace {
namespace fs = std::filesystem;
using test::expect_one_error_line;
using test::run_cli;

std::string pair_photo(const std::string& name) {
    return (test::faces_dir() / "pairs" / name).string();
}

/// min <= median <= max, all positive.
void expect_spread(const nlohmann::json& s, const std::string& what) {
    ASSERT_TRUE(s.is_object()) << what;
    const double median = s.at("median"), min = s.at("min"), max = s.at("max");
    EXPECT_GT(min, 0.0) << what;
    EXPECT_LE(min, median) << what;
    EXPECT_LE(median, max) << what;
}

TEST(BenchCli, JsonHasTable1AndEveryStage) {
    FACETWEEN_REQUIRE_DATA(test::model_dir() / "sfm_shape_3448.bin");
    FACETWEEN_REQUIRE_DATA(test::faces_dir() / "pairs" / "london_001_smile.jpg");
    const auto r = run_cli(
        {"bench", "--json", "--repetitions", "2", "--model", test::model_dir().string(), "--photos",
         pair_photo("london_001_neutral.jpg"), pair_photo("london_001_smile.jpg")});
    ASSERT_EQ(r.exit_code, 0) << r.err;
    const nlohmann::json doc = nlohmann::json::parse(r.out);
    EXPECT_EQ(doc.at("repetitions"), 2);

    const nlohmann::json& rows = doc.at("interpolation");
    ASSERT_TRUE(rows.is_array());
    ASSERT_EQ(rows.size(), 3u);
    const int expected_vertices[] = {3448, 16759, 29587};
    double previous_triangles = 0;
    for (std::size_t i = 0; i < rows.size(); ++i) {
        const nlohmann::json& row = rows[i];
        const std::string what = "row " + std::to_string(i);
        EXPECT_EQ(row.at("vertices"), expected_vertices[i]) << what;
        const double triangles = row.at("triangles");
        EXPECT_GT(triangles, previous_triangles) << what;
        previous_triangles = triangles;
        const double ms = row.at("ms_per_frame"), fps = row.at("fps");
        const double ratio = row.at("ratio_to_memcpy"), memcpy_ms = row.at("memcpy_ms");
        EXPECT_GT(ms, 0.0) << what;
        EXPECT_GT(memcpy_ms, 0.0) << what;
        EXPECT_GT(ratio, 0.0) << what;
        EXPECT_NEAR(fps, 1e3 / ms, 1e-6 * fps) << what;
        // The ratio is taken per pair of batches, so it lies within the spreads' extremes.
        const nlohmann::json& spread = row.at("spread");
        expect_spread(spread.at("ms_per_frame"), what + " ms_per_frame");
        expect_spread(spread.at("memcpy_ms"), what + " memcpy_ms");
        expect_spread(spread.at("ratio_to_memcpy"), what + " ratio");
        const double lo =
            double(spread["ms_per_frame"]["min"]) / double(spread["memcpy_ms"]["max"]);
        const double hi =
            double(spread["ms_per_frame"]["max"]) / double(spread["memcpy_ms"]["min"]);
        EXPECT_GE(ratio, lo * (1 - 1e-9)) << what;
        EXPECT_LE(ratio, hi * (1 + 1e-9)) << what;
        // Normals cost more than the blend alone, a whole frame (texture morph, render) more
        // than both.
        const nlohmann::json& normals = row.at("with_normals");
        const double normals_ms = normals.at("ms_per_frame");
        EXPECT_GT(normals_ms, ms) << what;
        EXPECT_GT(double(normals.at("ratio_to_memcpy")), 0.0) << what;
        const nlohmann::json& frame = row.at("frame");
        expect_spread(frame.at("wall_ms"), what + " frame wall");
        expect_spread(frame.at("cpu_ms"), what + " frame cpu");
        EXPECT_GT(double(frame["cpu_ms"]["median"]), normals_ms) << what;
        EXPECT_NEAR(double(row.at("frame_fps")), 1e3 / double(frame["wall_ms"]["median"]),
                    1e-6 * double(row.at("frame_fps")))
            << what;
        EXPECT_FALSE(row.at("model").get<std::string>().empty()) << what;
    }

    const nlohmann::json& stages = doc.at("stages");
    for (const char* name : {"load", "detect_landmarks", "fit", "texture_extraction",
                             "texture_fusion", "texture_morph", "render", "per_frame"}) {
        ASSERT_TRUE(stages.contains(name)) << name;
        expect_spread(stages[name].at("wall_ms"), name);
        expect_spread(stages[name].at("cpu_ms"), name);
        EXPECT_GE(int(stages[name].at("repetitions")), 1) << name;
    }
    EXPECT_EQ(stages["fit"]["repetitions"], 2);
    // The per-frame stage is the 3448-vertex row's whole frame, which includes a texture morph
    // and a render.
    EXPECT_EQ(stages["per_frame"], rows[0]["frame"]);
    EXPECT_GT(double(stages["per_frame"]["cpu_ms"]["median"]),
              0.5 * double(stages["texture_morph"]["cpu_ms"]["min"]));
}

TEST(BenchCli, TableOnStdoutWithoutJson) {
    FACETWEEN_REQUIRE_DATA(test::model_dir() / "sfm_shape_3448.bin");
    FACETWEEN_REQUIRE_DATA(test::faces_dir() / "pairs" / "london_001_smile.jpg");
    const auto r =
        run_cli({"bench", "--repetitions", "1", "--model", test::model_dir().string(), "--photos",
                 pair_photo("london_001_neutral.jpg"), pair_photo("london_001_smile.jpg")});
    ASSERT_EQ(r.exit_code, 0) << r.err;
    for (const char* needle : {"Table 1", "29587", "16759", "ratio to memcpy", "detect_landmarks",
                               "texture_morph", "per_frame"})
        EXPECT_NE(r.out.find(needle), std::string::npos) << needle << "\n" << r.out;
}

TEST(BenchCli, ErrorsAreOneLineWithTheDocumentedExitCode) {
    auto r = run_cli({"bench", "--repetitions", "0"});
    EXPECT_EQ(r.exit_code, 2);
    expect_one_error_line(r, "--repetitions");
    r = run_cli({"bench", "--photos", "only_one.jpg"});
    EXPECT_EQ(r.exit_code, 2);
    r = run_cli({"bench", "--photos", "/nonexistent/a.jpg", "/nonexistent/b.jpg"});
    EXPECT_EQ(r.exit_code, 3);
    expect_one_error_line(r, "/nonexistent/a.jpg");
    FACETWEEN_REQUIRE_DATA(test::faces_dir() / "pairs" / "london_001_smile.jpg");
    r = run_cli({"bench", "--model", "/nonexistent/model", "--photos",
                 pair_photo("london_001_neutral.jpg"), pair_photo("london_001_smile.jpg")});
    EXPECT_EQ(r.exit_code, 5);
    expect_one_error_line(r, "/nonexistent/model");
    r = run_cli({"bench", "--help"});
    EXPECT_EQ(r.exit_code, 0);
    EXPECT_NE(r.out.find("--json"), std::string::npos);
}

}  // namespace
}  // namespace facetween
