// The codecs written here rather than taken from a library's: the BMP decoder on files written
// by hand, one per kind the format allows (every bit depth, both run-length codes, bit-field
// masks, alpha, both row orders and both header families), compared with the pixels they encode
// and with OpenCV's own BMP decoder, and damaged headers; the JPEG writer against OpenCV's.
#include <array>
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "facetween/core/error.hpp"
#include "facetween/io/image_io.hpp"
#include "image_fixtures.hpp"

namespace facetween::io {
namespace {

using Bytes = std::vector<std::uint8_t>;

using test::BmpSpec;
using test::write_bmp;

std::array<int, 3> rgb(const Image& image, int x, int y) {
    const std::uint8_t* p = image.at(x, y);
    return {p[0], p[1], p[2]};
}

/// OpenCV's decode of the same bytes, as RGB (alpha dropped).
std::array<int, 3> opencv_rgb(const Bytes& bytes, int x, int y) {
    const cv::Mat m = cv::imdecode(bytes, cv::IMREAD_COLOR);
    const cv::Vec3b p = m.at<cv::Vec3b>(y, x);
    return {p[2], p[1], p[0]};
}

const std::vector<std::array<std::uint8_t, 3>> four_colours = {
    {10, 20, 30}, {200, 100, 50}, {0, 255, 0}, {255, 255, 255}};

TEST(Bmp, PalettedDepthsBothRowOrdersAndTheCoreHeader) {
    // 3 x 2 pixels, indices (0 1 2 / 3 0 1), bottom row stored first.
    const std::array<std::array<int, 3>, 2> index = {{{0, 1, 2}, {3, 0, 1}}};
    for (const int bits : {1, 4, 8})
        for (const std::uint32_t header : {12u, 40u})
            for (const bool top_down : {false, true}) {
                if (header == 12 && top_down)
                    continue;  // the core header has no sign
                BmpSpec s;
                s.width = 3;
                s.height = top_down ? -2 : 2;
                s.bits = bits;
                s.header = header;
                s.palette = four_colours;
                if (bits == 1)
                    s.palette.resize(2);
                if (header == 12)  // the core header's palette has every entry
                    s.palette.resize(std::size_t(1) << bits, {0, 0, 0});
                for (int r = 0; r < 2; ++r) {
                    const auto& row = index[std::size_t(top_down ? r : 1 - r)];
                    std::uint32_t packed = 0;
                    for (int x = 0; x < 3; ++x)
                        packed |= std::uint32_t(row[std::size_t(x)] % int(s.palette.size()))
                                  << (32 - bits * (x + 1));
                    for (int k = 0; k < 4; ++k)
                        s.pixels.push_back(std::uint8_t(packed >> (24 - 8 * k)));
                }
                const Bytes bytes = write_bmp(s);
                const Image image = decode_image(bytes, "p.bmp");
                ASSERT_EQ(image.width, 3);
                ASSERT_EQ(image.height, 2);
                for (int y = 0; y < 2; ++y)
                    for (int x = 0; x < 3; ++x) {
                        const auto& c = s.palette[std::size_t(
                            index[std::size_t(y)][std::size_t(x)] % int(s.palette.size()))];
                        EXPECT_EQ(rgb(image, x, y), (std::array<int, 3>{c[0], c[1], c[2]}))
                            << bits << " bits, header " << header << ", top-down " << top_down;
                        EXPECT_EQ(rgb(image, x, y), opencv_rgb(bytes, x, y));
                    }
            }
}

TEST(Bmp, RunLengthCodesWithDeltaAndLiterals) {
    // 6 x 3 pixels, bottom row first. RLE8: a run, a literal of 3 (padded), end of line; a
    // delta of (2, 1) past the middle row into the top one; a run of 2; end of picture.
    BmpSpec s;
    s.width = 6;
    s.height = 3;
    s.bits = 8;
    s.compression = 1;
    s.palette = four_colours;
    s.pixels = {3, 1, 0, 3, 2, 3, 0, 0, 0, 0, 0, 2, 2, 1, 2, 2, 0, 1};
    Bytes bytes = write_bmp(s);
    Image image = decode_image(bytes, "rle8.bmp");
    const auto colour = [](int i) {
        const auto& c = four_colours[std::size_t(i)];
        return std::array<int, 3>{c[0], c[1], c[2]};
    };
    const std::array<std::array<int, 6>, 3> expected = {{
        {0, 0, 2, 2, 0, 0},  // top row: skipped to x = 2, then the run of 2
        {0, 0, 0, 0, 0, 0},  // middle row: skipped (palette entry 0)
        {1, 1, 1, 2, 3, 0},  // bottom row
    }};
    for (int y = 0; y < 3; ++y)
        for (int x = 0; x < 6; ++x)
            EXPECT_EQ(rgb(image, x, y), colour(expected[std::size_t(y)][std::size_t(x)]))
                << "RLE8 " << x << ", " << y;

    // RLE4: the same picture, nibbles alternating within a run, a literal of 3 nibbles.
    s.bits = 4;
    s.compression = 2;
    s.pixels = {3, 0x11, 0, 3, 0x23, 0x00, 0, 0, 0, 2, 2, 1, 2, 0x22, 0, 1};
    bytes = write_bmp(s);
    image = decode_image(bytes, "rle4.bmp");
    for (int y = 0; y < 3; ++y)
        for (int x = 0; x < 6; ++x)
            EXPECT_EQ(rgb(image, x, y), colour(expected[std::size_t(y)][std::size_t(x)]))
                << "RLE4 " << x << ", " << y;
}

TEST(Bmp, SixteenAndThirtyTwoBitsWithMasksAndAlpha) {
    // One row of 2 pixels. 16 bits, the default 5-5-5: (31, 0, 16) and (0, 31, 0).
    BmpSpec s;
    s.width = 2;
    s.height = 1;
    s.bits = 16;
    s.pixels = {0x10, 0x7c, 0xe0, 0x03};
    Bytes bytes = write_bmp(s);
    Image image = decode_image(bytes, "555.bmp");
    EXPECT_EQ(rgb(image, 0, 0), (std::array<int, 3>{255, 0, 132}));
    EXPECT_EQ(rgb(image, 1, 0), (std::array<int, 3>{0, 255, 0}));
    // 5-6-5 through bit fields: green's 6 bits.
    s.compression = 3;
    s.masks = {0xf800, 0x07e0, 0x001f};
    s.pixels = {0xe0, 0x07, 0x1f, 0x00};
    image = decode_image(write_bmp(s), "565.bmp");
    EXPECT_EQ(rgb(image, 0, 0), (std::array<int, 3>{0, 255, 0}));
    EXPECT_EQ(rgb(image, 1, 0), (std::array<int, 3>{0, 0, 255}));
    // 32 bits without masks: B, G, R, and an unused byte.
    s.compression = 0;
    s.masks.clear();
    s.bits = 32;
    s.pixels = {30, 20, 10, 0, 1, 2, 3, 99};
    bytes = write_bmp(s);
    image = decode_image(bytes, "32.bmp");
    EXPECT_EQ(rgb(image, 0, 0), (std::array<int, 3>{10, 20, 30}));
    EXPECT_EQ(rgb(image, 1, 0), (std::array<int, 3>{3, 2, 1}));
    EXPECT_EQ(rgb(image, 1, 0), opencv_rgb(bytes, 1, 0));
    // A V5 header with an alpha mask: opaque red, transparent (white), half black (grey).
    s.header = 124;
    s.compression = 3;
    s.width = 3;
    s.masks = {0x00ff0000, 0x0000ff00, 0x000000ff, 0xff000000};
    s.pixels = {0, 0, 200, 255, 0, 0, 200, 0, 0, 0, 0, 128};
    image = decode_image(write_bmp(s), "v5.bmp");
    EXPECT_EQ(rgb(image, 0, 0), (std::array<int, 3>{200, 0, 0}));
    EXPECT_EQ(rgb(image, 1, 0), (std::array<int, 3>{255, 255, 255}));
    EXPECT_EQ(rgb(image, 2, 0), (std::array<int, 3>{127, 127, 127}));
    // The same with every alpha 0: a mask declared and left empty, read as opaque.
    s.pixels = {0, 0, 200, 0, 0, 200, 0, 0, 9, 9, 9, 0};
    image = decode_image(write_bmp(s), "v5-empty-alpha.bmp");
    EXPECT_EQ(rgb(image, 0, 0), (std::array<int, 3>{200, 0, 0}));
    EXPECT_EQ(rgb(image, 2, 0), (std::array<int, 3>{9, 9, 9}));
}

TEST(Bmp, DamagedHeadersAreRefusedNamingTheFile) {
    BmpSpec s;
    s.width = 2;
    s.height = 2;
    s.bits = 8;
    s.palette = four_colours;
    s.pixels.assign(8, 1);
    const Bytes good = write_bmp(s);
    ASSERT_NO_THROW(decode_image(good, "good.bmp"));
    const auto refused = [](Bytes bytes, const std::string& what) {
        try {
            decode_image(bytes, "bad.bmp");
        } catch (const Error& e) {
            EXPECT_EQ(e.kind(), ErrorKind::input) << what;
            EXPECT_NE(std::string(e.what()).find("bad.bmp"), std::string::npos) << e.what();
            return;
        }
        ADD_FAILURE() << what << ": decoded";
    };
    Bytes b = good;
    b[28] = 7;  // 7 bits per pixel
    refused(b, "bits");
    b = good;
    b[30] = 2;  // RLE4 with 8 bits
    refused(b, "compression");
    b = good;
    b[30] = 9;  // unknown compression
    refused(b, "unknown compression");
    b = good;
    b.resize(b.size() - 3);  // a row cut short
    refused(b, "truncated rows");
    b = good;
    b.resize(60);  // inside the palette
    refused(b, "truncated palette");
    b = good;
    b[14] = 20;  // header size 20
    refused(b, "header size");
    // Run-length codes that run past the picture or end early stop there, in bounds.
    s.compression = 1;
    s.pixels = {255, 1, 0, 2, 200, 200, 3, 2, 0};
    const Image image = decode_image(write_bmp(s), "runs.bmp");
    EXPECT_EQ(image.width, 2);
}

// The JPEG writer (libjpeg): colour and grey decode, through OpenCV's own libjpeg, as close to
// what was written as OpenCV's own writer's files at each quality, closer at a higher quality;
// what it cannot write is refused.
TEST(Jpeg, EncoderWritesColourAndGreyAndRefusesWhatItCannot) {
    Image colour(67, 45, 3), grey(67, 45, 1);
    for (int y = 0; y < 45; ++y)
        for (int x = 0; x < 67; ++x) {
            std::uint8_t* p = colour.at(x, y);
            p[0] = std::uint8_t(3 * x);
            p[1] = std::uint8_t(5 * y);
            p[2] = std::uint8_t(128 + 60 * ((x / 8 + y / 8) % 2));
            *grey.at(x, y) = std::uint8_t(2 * x + y);
        }
    // Mean absolute error of our file, or (opencv) of OpenCV's own writer at that quality.
    const auto error = [](const Image& image, int quality, bool opencv = false) {
        Bytes bytes;
        if (opencv) {
            cv::Mat m(image.height, image.width, image.channels == 3 ? CV_8UC3 : CV_8UC1);
            for (int y = 0; y < image.height; ++y)
                for (int x = 0; x < image.width; ++x)
                    for (int c = 0; c < image.channels; ++c)
                        m.ptr<std::uint8_t>(
                            y)[image.channels * x + (image.channels == 3 ? 2 - c : c)] =
                            image.at(x, y)[c];
            cv::imencode(".jpg", m, bytes, {cv::IMWRITE_JPEG_QUALITY, quality});
        } else {
            bytes = encode_image(image, ".jpg", {.jpeg_quality = quality});
        }
        const cv::Mat m = cv::imdecode(bytes, cv::IMREAD_UNCHANGED);
        EXPECT_EQ(m.cols, image.width);
        EXPECT_EQ(m.rows, image.height);
        EXPECT_EQ(m.channels(), image.channels);
        double sum = 0;
        for (int y = 0; y < m.rows; ++y)
            for (int x = 0; x < m.cols; ++x)
                for (int c = 0; c < image.channels; ++c) {
                    const int stored = m.ptr<std::uint8_t>(
                        y)[image.channels * x + (image.channels == 3 ? 2 - c : c)];
                    sum += std::abs(stored - image.at(x, y)[c]);
                }
        return sum / double(image.pixels.size());
    };
    for (const int quality : {30, 92, 100}) {
        EXPECT_LE(error(colour, quality), 1.02 * error(colour, quality, true)) << quality;
        EXPECT_LE(error(grey, quality), 1.02 * error(grey, quality, true)) << quality;
    }
    EXPECT_LT(error(colour, 95), 4.0);
    EXPECT_LT(error(grey, 95), 1.0);
    EXPECT_LT(error(colour, 95), error(colour, 30));
    EXPECT_EQ(error(colour, 1000), error(colour, 100));  // clamped
    EXPECT_THROW(encode_image(Image(4, 4, 4), ".jpg"), Error);
    Image inconsistent(4, 4, 3);
    inconsistent.pixels.resize(5);
    EXPECT_THROW(encode_image(inconsistent, ".jpg"), Error);
    EXPECT_THROW(encode_image(Image(), ".jpeg"), Error);
}

}  // namespace
}  // namespace facetween::io
