// Damaged photos through the command line: a broken file is exit 3 with one error line that says
// so, a defect the decoder recovers from is one warning line (and an entry in report.json's
// warnings), and no decoder library ever prints on its own.

#include <array>
#include <filesystem>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "damaged_images.hpp"
#include "image_fixtures.hpp"
#include "test_support.hpp"

namespace facetween {
namespace {
namespace fs = std::filesystem;
using test::Bytes;
using test::expect_one_error_line;
using test::run_cli;

fs::path photo(const std::string& relative) {
    return test::faces_dir() / relative;
}

fs::path write_file(const test::TempDir& dir, const std::string& name, const Bytes& bytes) {
    const fs::path path = dir / name;
    test::write_bytes(path, std::string(bytes.begin(), bytes.end()));
    return path;
}

Bytes read_file_bytes(const fs::path& path) {
    const std::string text = test::read_bytes(path);
    return {text.begin(), text.end()};
}

/// A small textured picture (gradients plus noise), BGR.
cv::Mat textured(int width, int height) {
    cv::Mat bgr(height, width, CV_8UC3);
    cv::randu(bgr, 0, 255);
    for (int y = 0; y < height; ++y)
        for (int x = 0; x < width; ++x)
            bgr.at<cv::Vec3b>(y, x)[0] = static_cast<std::uint8_t>(x * 255 / width);
    return bgr;
}

/// The photo's JPEG with its scan data garbled near the end: the decoder recovers.
Bytes garbled_photo(const fs::path& jpeg) {
    return test::garble_jpeg_scan(read_file_bytes(jpeg), 0.985, 24, 1);
}

/// Expects exactly one line on stderr, "facetween: warning: " naming `needle`.
void expect_one_warning_line(const test::CliResult& r, const std::string& needle) {
    EXPECT_EQ(r.err.rfind("facetween: warning: ", 0), 0u) << r.err;
    EXPECT_EQ(r.err.find('\n'), r.err.size() - 1) << "not exactly one line: " << r.err;
    EXPECT_NE(r.err.find(needle), std::string::npos) << r.err;
}

TEST(DecoderCli, JpegDeclaringFarMoreThanItsDataIsExit3) {
    // 1.5 KB whose header says 10000 x 10000: truncated, not "no face found".
    test::TempDir dir;
    const Bytes jpeg = test::jpeg_declaring(
        test::encode_cv(textured(40, 40), ".jpg", {cv::IMWRITE_JPEG_QUALITY, 90}), 10000, 10000);
    const fs::path path = write_file(dir, "tall.jpg", jpeg);
    const auto r = run_cli({"landmarks", path.string()});
    EXPECT_EQ(r.exit_code, 3);
    expect_one_error_line(r, "truncated or corrupt");
    EXPECT_NE(r.err.find("tall.jpg"), std::string::npos) << r.err;
}

TEST(DecoderCli, GarbledJpegIsOneWarningLine) {
    const fs::path source = photo("pairs/london_001_neutral.jpg");
    FACETWEEN_REQUIRE_DATA(source);
    test::TempDir dir;
    const fs::path path = write_file(dir, "garbled.jpg", garbled_photo(source));
    const auto r = run_cli({"landmarks", path.string()});
    EXPECT_EQ(r.exit_code, 0) << r.err;
    expect_one_warning_line(r, "garbled.jpg");
    EXPECT_NE(r.out.find("n_points: 68"), std::string::npos);
    // --quiet: errors only.
    const auto quiet = run_cli({"landmarks", path.string(), "-q"});
    EXPECT_EQ(quiet.exit_code, 0);
    EXPECT_EQ(quiet.err, "");
}

TEST(DecoderCli, GarbledJpegWarningIsInTheReport) {
    const fs::path a = photo("pairs/london_001_neutral.jpg");
    const fs::path b = photo("pairs/london_001_smile.jpg");
    FACETWEEN_REQUIRE_DATA(a);
    FACETWEEN_REQUIRE_DATA(test::model_dir());
    test::TempDir dir;
    const fs::path garbled = write_file(dir, "garbled.jpg", garbled_photo(a));
    const fs::path out = dir / "out";
    const auto r = run_cli({"morph", garbled.string(), b.string(), "-o", out.string(), "--frames",
                            "2", "--size", "128", "--texture-size", "256", "--no-video", "--no-gif",
                            "--no-glb", "--no-meshes", "--model", test::model_dir().string()});
    ASSERT_EQ(r.exit_code, 0) << r.err;
    EXPECT_NE(r.err.find("facetween: warning: " + garbled.string()), std::string::npos) << r.err;
    const auto report = nlohmann::json::parse(test::read_bytes(out / "report.json"));
    bool found = false;
    for (const auto& warning : report.at("warnings"))
        found = found || warning.get<std::string>().rfind(garbled.string() + ": ", 0) == 0;
    EXPECT_TRUE(found) << report.at("warnings").dump();
}

TEST(DecoderCli, PngWithIendOutOfPlaceIsExit3) {
    test::TempDir dir;
    const fs::path path = write_file(dir, "iend.png", test::png_iend_out_of_place());
    const auto r = run_cli({"landmarks", path.string()});
    EXPECT_EQ(r.exit_code, 3);
    expect_one_error_line(r, "iend.png");
    EXPECT_EQ(r.err.find("libpng"), std::string::npos) << r.err;
}

TEST(DecoderCli, MalformedWebpAndTiffAreExit3) {
    test::TempDir dir;
    const cv::Mat bgr = textured(48, 32);
    const fs::path webp = write_file(
        dir, "bad.webp",
        test::garble_webp(test::encode_cv(bgr, ".webp", {cv::IMWRITE_WEBP_QUALITY, 80})));
    const fs::path tiff = write_file(
        dir, "bad.tiff", test::tiff_with_unknown_compression(test::encode_cv(bgr, ".tiff")));
    for (const fs::path& path : {webp, tiff}) {
        SCOPED_TRACE(path.filename().string());
        const auto r = run_cli({"landmarks", path.string()});
        EXPECT_EQ(r.exit_code, 3);
        expect_one_error_line(r, path.filename().string());
        EXPECT_EQ(r.err.find("ERROR"), std::string::npos) << r.err;
    }
}

TEST(DecoderCli, GifWithUndecodableLaterFramesIsItsFirstFrame) {
    // A face as the first frame of a 300-frame GIF whose later frames no decoder accepts: only
    // the first is decoded, so the landmarks are found.
    const fs::path source = photo("pairs/london_001_neutral.jpg");
    FACETWEEN_REQUIRE_DATA(source);
    cv::Mat bgr = cv::imread(source.string(), cv::IMREAD_COLOR);
    ASSERT_FALSE(bgr.empty());
    cv::resize(bgr, bgr, cv::Size(300, 300));
    std::vector<std::array<std::uint8_t, 3>> palette;  // 6 x 6 x 6 colour cube
    for (int r = 0; r < 6; ++r)
        for (int g = 0; g < 6; ++g)
            for (int b = 0; b < 6; ++b)
                palette.push_back({static_cast<std::uint8_t>(r * 51),
                                   static_cast<std::uint8_t>(g * 51),
                                   static_cast<std::uint8_t>(b * 51)});
    Bytes first;
    for (int y = 0; y < bgr.rows; ++y) {
        for (int x = 0; x < bgr.cols; ++x) {
            const cv::Vec3b p = bgr.at<cv::Vec3b>(y, x);
            const auto level = [](int v) { return (v + 25) / 51; };
            first.push_back(
                static_cast<std::uint8_t>(level(p[2]) * 36 + level(p[1]) * 6 + level(p[0])));
        }
    }
    std::vector<Bytes> frames(300, Bytes(first.size(), 0));
    frames[0] = first;
    test::TempDir dir;
    const fs::path path = write_file(
        dir, "face.gif",
        test::gif_with_corrupt_later_frames(test::animated_gif(300, 300, palette, frames)));
    const auto r = run_cli({"landmarks", path.string()});
    EXPECT_EQ(r.exit_code, 0) << r.err;
    EXPECT_EQ(r.err, "");
    EXPECT_NE(r.out.find("n_points: 68"), std::string::npos);
}

}  // namespace
}  // namespace facetween
