// The image loader on a generated corpus of good and bad input (nothing is copied from
// anywhere): every bad file must be Error(input) naming it, never a crash and never a silently
// grey picture; every good one must decode to the right pixels in the upright frame.

#include "facetween/io/image_io.hpp"

#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <exception>
#include <filesystem>
#include <functional>
#include <optional>
#include <random>

#include <gtest/gtest.h>
#include <png.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "damaged_images.hpp"
#include "facetween/core/error.hpp"
#include "facetween/io/cv_image.hpp"
#include "image_fixtures.hpp"
#include "test_support.hpp"

namespace facetween::io {
namespace {
namespace fs = std::filesystem;
using test::Bytes;

/// Runs `f`, which must throw Error(input) whose message contains `name`; returns the message.
std::string input_error(const std::function<void()>& f, const std::string& name) {
    try {
        f();
    } catch (const Error& e) {
        EXPECT_EQ(e.kind(), ErrorKind::input) << e.what();
        EXPECT_NE(std::string(e.what()).find(name), std::string::npos) << e.what();
        return e.what();
    } catch (const std::exception& e) {
        ADD_FAILURE() << name << ": not a facetween::Error: " << e.what();
        return {};
    }
    ADD_FAILURE() << name << ": no error";
    return {};
}

std::string decode_error(const Bytes& bytes, const std::string& name,
                         const LoadImageOptions& options = {}) {
    return input_error([&] { decode_image(bytes, name, options); }, name);
}

/// A textured BGR image (smooth gradients plus noise), so that encoded files are not tiny.
cv::Mat textured(int width, int height, unsigned seed) {
    cv::Mat bgr(height, width, CV_8UC3);
    std::mt19937 rng(seed);
    for (int y = 0; y < height; ++y)
        for (int x = 0; x < width; ++x)
            bgr.at<cv::Vec3b>(y, x) = cv::Vec3b(static_cast<std::uint8_t>(x * 255 / width),
                                                static_cast<std::uint8_t>(y * 255 / height),
                                                static_cast<std::uint8_t>(rng() & 0xFF));
    return bgr;
}

/// RGB of `image` at (x, y).
cv::Vec3i rgb_at(const Image& image, int x, int y) {
    const std::uint8_t* p = image.at(x, y);
    return {p[0], p[1], p[2]};
}

double max_abs_diff(const Image& image, const cv::Mat& bgr) {
    cv::Mat rgb;
    cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
    const cv::Mat view(image.height, image.width, CV_8UC3,
                       const_cast<std::uint8_t*>(image.pixels.data()));
    return cv::norm(view, rgb, cv::NORM_INF);
}

void write(const fs::path& path, const Bytes& bytes) {
    test::write_bytes(path, std::string(bytes.begin(), bytes.end()));
}

// ---- garbage ---------------------------------------------------------------------------------

TEST(ImageLoad, EmptyFileIsRefused) {
    test::TempDir dir;
    write(dir / "empty.jpg", {});
    const std::string message = input_error([&] { load_image(dir / "empty.jpg"); }, "empty.jpg");
    EXPECT_NE(message.find("empty"), std::string::npos) << message;
}

TEST(ImageLoad, RandomBytesAreRefused) {
    std::mt19937 rng(7);
    for (std::size_t size : {1u, 2u, 3u, 7u, 16u, 100u, 1000u, 65536u}) {
        Bytes bytes(size);
        for (auto& b : bytes)
            b = static_cast<std::uint8_t>(rng());
        decode_error(bytes, "random-" + std::to_string(size));
    }
    // Random bytes behind each valid signature: the container checks must refuse them.
    const std::vector<std::string> magics = {
        "\xFF\xD8\xFF", "\x89PNG\r\n\x1A\n",     "GIF89a",
        "BM",           std::string("II*\0", 4), std::string("MM\0*", 4)};
    for (std::size_t m = 0; m < magics.size(); ++m) {
        for (int trial = 0; trial < 20; ++trial) {
            Bytes bytes(magics[m].begin(), magics[m].end());
            const std::size_t extra = 1 + rng() % 2000;
            for (std::size_t i = 0; i < extra; ++i)
                bytes.push_back(static_cast<std::uint8_t>(rng()));
            decode_error(bytes, fmt::format("magic{}-trial{}", m, trial));
        }
    }
}

TEST(ImageLoad, TextNamedJpgIsRefusedAsNotAnImage) {
    test::TempDir dir;
    test::write_bytes(dir / "photo.jpg", "<html><body>404 not found</body></html>\n");
    const std::string message = input_error([&] { load_image(dir / "photo.jpg"); }, "photo.jpg");
    EXPECT_NE(message.find("not an image"), std::string::npos) << message;
}

// ---- truncation ------------------------------------------------------------------------------

struct Encoded {
    std::string name;
    Bytes bytes;
};

std::vector<Encoded> small_files() {
    const cv::Mat bgr = test::quadrant_pattern(10, 6);
    return {
        {"small.jpg", test::encode_cv(bgr, ".jpg")},
        {"small-progressive.jpg", test::encode_cv(bgr, ".jpg", {cv::IMWRITE_JPEG_PROGRESSIVE, 1})},
        {"small.png", test::encode_cv(bgr, ".png")},
        {"small.gif",
         test::animated_gif(5, 3, {{255, 0, 0}, {0, 0, 255}}, {Bytes(15, 0), Bytes(15, 1)})},
        {"small.bmp", test::encode_cv(bgr, ".bmp")},
        {"small.webp", test::encode_cv(bgr, ".webp", {cv::IMWRITE_WEBP_QUALITY, 101})},
        {"small.tiff", test::encode_cv(bgr, ".tiff")},
    };
}

TEST(ImageLoad, EveryPrefixOfASmallFileIsRefused) {
    for (const Encoded& file : small_files()) {
        SCOPED_TRACE(file.name);
        ASSERT_NO_THROW(decode_image(file.bytes, file.name)) << "the complete file must decode";
        for (std::size_t length = 0; length < file.bytes.size(); ++length) {
            const Bytes prefix(file.bytes.begin(), file.bytes.begin() + static_cast<long>(length));
            decode_error(prefix, fmt::format("{}[:{}]", file.name, length));
        }
    }
}

TEST(ImageLoad, ASpreadOfPrefixesOfALargeFileIsRefused) {
    const cv::Mat bgr = textured(320, 240, 3);
    const std::vector<Encoded> files = {
        {"large.jpg", test::encode_cv(bgr, ".jpg", {cv::IMWRITE_JPEG_QUALITY, 90})},
        {"large.png", test::encode_cv(bgr, ".png")},
    };
    for (const Encoded& file : files) {
        SCOPED_TRACE(file.name);
        ASSERT_GT(file.bytes.size(), 50000u);
        const Image whole = decode_image(file.bytes, file.name);
        EXPECT_EQ(whole.width, 320);
        std::vector<std::size_t> lengths;
        for (int k = 1; k < 64; ++k)
            lengths.push_back(file.bytes.size() * k / 64);
        for (std::size_t back : {1u, 2u, 3u, 4u, 11u, 12u, 13u, 100u})
            lengths.push_back(file.bytes.size() - back);
        for (const std::size_t length : lengths) {
            const Bytes prefix(file.bytes.begin(), file.bytes.begin() + static_cast<long>(length));
            decode_error(prefix, fmt::format("{}[:{}]", file.name, length));
        }
    }
}

TEST(ImageLoad, TruncatedFileOnDiskNamesTheFile) {
    test::TempDir dir;
    const Bytes jpeg = test::encode_cv(textured(64, 48, 1), ".jpg");
    write(dir / "cut.jpg", Bytes(jpeg.begin(), jpeg.begin() + static_cast<long>(jpeg.size() / 2)));
    const std::string message =
        input_error([&] { load_image(dir / "cut.jpg"); }, (dir / "cut.jpg").string());
    EXPECT_NE(message.find("truncated"), std::string::npos) << message;
}

TEST(ImageLoad, PngWithABadCrcIsRefused) {
    const Bytes png = test::encode_cv(textured(32, 24, 5), ".png");
    // Find the IDAT chunk and damage one data byte (its CRC no longer matches).
    const std::string text(png.begin(), png.end());
    const std::size_t idat = text.find("IDAT");
    ASSERT_NE(idat, std::string::npos);
    Bytes damaged = png;
    damaged[idat + 10] ^= 0x01;
    EXPECT_NE(decode_error(damaged, "bad-crc.png").find("CRC"), std::string::npos);
    // Damage the stored CRC of IHDR instead.
    Bytes bad_ihdr = png;
    bad_ihdr[29] ^= 0x80;
    EXPECT_NE(decode_error(bad_ihdr, "bad-ihdr-crc.png").find("IHDR"), std::string::npos);
}

TEST(ImageLoad, HugeDeclaredDimensionsAreRefusedBeforeDecoding) {
    const Bytes png = test::png_declaring(200000, 200000);
    const std::string message = decode_error(png, "huge.png");
    EXPECT_NE(message.find("200000 x 200000"), std::string::npos) << message;
    EXPECT_NE(message.find("megapixels"), std::string::npos) << message;
    // The limit is an option; a 100 x 100 image is refused at 5000 pixels and loaded at 10000.
    const Bytes small = test::encode_cv(textured(100, 100, 2), ".png");
    LoadImageOptions options;
    options.max_pixels = 5000;
    EXPECT_NE(decode_error(small, "limited.png", options).find("100 x 100"), std::string::npos);
    options.max_pixels = 10000;
    EXPECT_EQ(decode_image(small, "limited.png", options).width, 100);
    // Huge declared sizes in the other containers too.
    Bytes gif = test::animated_gif(4, 4, {{0, 0, 0}, {255, 255, 255}}, {Bytes(16, 1)});
    gif[6] = gif[7] = gif[8] = gif[9] = 0xFF;  // 65535 x 65535 logical screen
    EXPECT_NE(decode_error(gif, "huge.gif").find("65535 x 65535"), std::string::npos);
    Bytes jpeg = test::encode_cv(textured(16, 16, 2), ".jpg");
    const std::string jtext(jpeg.begin(), jpeg.end());
    const std::size_t sof = jtext.find("\xFF\xC0");
    ASSERT_NE(sof, std::string::npos);
    jpeg[sof + 5] = jpeg[sof + 6] = jpeg[sof + 7] = jpeg[sof + 8] = 0xFF;
    EXPECT_NE(decode_error(jpeg, "huge.jpg").find("65535 x 65535"), std::string::npos);
}

// ---- good images -----------------------------------------------------------------------------

TEST(ImageLoad, OneByOnePixel) {
    cv::Mat bgr(1, 1, CV_8UC3, cv::Scalar(30, 60, 200));  // RGB (200, 60, 30)
    for (const std::string ext : {".png", ".bmp", ".tiff", ".webp"}) {
        const Bytes bytes = test::encode_cv(
            bgr, ext,
            ext == ".webp" ? std::vector<int>{cv::IMWRITE_WEBP_QUALITY, 101} : std::vector<int>{});
        const Image image = decode_image(bytes, "one" + ext);
        ASSERT_EQ(image.width, 1);
        ASSERT_EQ(image.height, 1);
        EXPECT_EQ(rgb_at(image, 0, 0), cv::Vec3i(200, 60, 30)) << ext;
    }
    const Image jpeg =
        decode_image(test::encode_cv(bgr, ".jpg", {cv::IMWRITE_JPEG_QUALITY, 100}), "one.jpg");
    ASSERT_EQ(jpeg.width * jpeg.height, 1);
    EXPECT_LE(cv::norm(rgb_at(jpeg, 0, 0) - cv::Vec3i(200, 60, 30), cv::NORM_INF), 6);
    const Image gif =
        decode_image(test::animated_gif(1, 1, {{9, 8, 7}, {0, 0, 0}}, {Bytes{0}}), "one.gif");
    ASSERT_EQ(gif.width * gif.height, 1);
    EXPECT_EQ(rgb_at(gif, 0, 0), cv::Vec3i(9, 8, 7));
}

TEST(ImageLoad, SixteenBitPngIsScaledToEightBits) {
    cv::Mat bgr16(4, 64, CV_16UC3), grey16(4, 64, CV_16UC1);
    std::mt19937 rng(11);
    for (int y = 0; y < 4; ++y) {
        for (int x = 0; x < 64; ++x) {
            const auto v = static_cast<std::uint16_t>(x == 63  ? 65535
                                                      : x == 0 ? 0
                                                               : rng() & 0xFFFF);
            bgr16.at<cv::Vec3w>(y, x) = cv::Vec3w(v, static_cast<std::uint16_t>(65535 - v),
                                                  static_cast<std::uint16_t>(v / 2));
            grey16.at<std::uint16_t>(y, x) = v;
        }
    }
    const auto to8 = [](int v) { return static_cast<int>(std::lround(v * 255.0 / 65535.0)); };
    const Image rgb = decode_image(test::encode_cv(bgr16, ".png"), "deep.png");
    const Image grey = decode_image(test::encode_cv(grey16, ".png"), "deep-grey.png");
    for (int y = 0; y < 4; ++y) {
        for (int x = 0; x < 64; ++x) {
            const cv::Vec3w v = bgr16.at<cv::Vec3w>(y, x);
            ASSERT_EQ(rgb_at(rgb, x, y), cv::Vec3i(to8(v[2]), to8(v[1]), to8(v[0])))
                << x << "," << y;
            const int g = to8(grey16.at<std::uint16_t>(y, x));
            ASSERT_EQ(rgb_at(grey, x, y), cv::Vec3i(g, g, g));
        }
    }
    EXPECT_EQ(rgb_at(grey, 63, 0), cv::Vec3i(255, 255, 255));
}

TEST(ImageLoad, CmykJpegIsConvertedToRgb) {
    // Four quadrants of ink: cyan, magenta + yellow (red), key (black), no ink (white).
    const int w = 32, h = 32;
    std::vector<std::uint8_t> cmyk(static_cast<std::size_t>(w) * h * 4);
    for (int y = 0; y < h; ++y) {
        for (int x = 0; x < w; ++x) {
            const int q = (y >= h / 2) * 2 + (x >= w / 2);
            static const std::uint8_t inks[4][4] = {
                {255, 0, 0, 0}, {0, 255, 255, 0}, {0, 0, 0, 255}, {0, 0, 0, 0}};
            std::copy(inks[q], inks[q] + 4, cmyk.begin() + (static_cast<long>(y) * w + x) * 4);
        }
    }
    const Image image = decode_image(test::cmyk_jpeg(w, h, cmyk), "cmyk.jpg");
    ASSERT_EQ(image.width, w);
    const std::vector<std::pair<cv::Point, cv::Vec3i>> expected = {{{8, 8}, {0, 255, 255}},
                                                                   {{24, 8}, {255, 0, 0}},
                                                                   {{8, 24}, {0, 0, 0}},
                                                                   {{24, 24}, {255, 255, 255}}};
    for (const auto& [at, rgb] : expected)
        EXPECT_LE(cv::norm(rgb_at(image, at.x, at.y) - rgb, cv::NORM_INF), 12)
            << at << " got " << rgb_at(image, at.x, at.y);
}

TEST(ImageLoad, AnimatedGifGivesTheFirstFrame) {
    const int w = 7, h = 5;
    Bytes first(w * h), second(w * h, 2);
    for (int i = 0; i < w * h; ++i)
        first[static_cast<std::size_t>(i)] = static_cast<std::uint8_t>(i % 2);
    const Bytes gif =
        test::animated_gif(w, h, {{250, 10, 10}, {10, 250, 10}, {10, 10, 250}}, {first, second});
    const Image image = decode_image(gif, "anim.gif");
    ASSERT_EQ(image.width, w);
    ASSERT_EQ(image.height, h);
    for (int i = 0; i < w * h; ++i) {
        const cv::Vec3i expected = i % 2 ? cv::Vec3i(10, 250, 10) : cv::Vec3i(250, 10, 10);
        ASSERT_EQ(rgb_at(image, i % w, i / w), expected) << i;
    }
}

TEST(ImageLoad, GreyIsExpandedAndAlphaIsCompositedOverWhite) {
    cv::Mat grey(3, 4, CV_8UC1);
    for (int i = 0; i < 12; ++i)
        grey.at<std::uint8_t>(i / 4, i % 4) = static_cast<std::uint8_t>(i * 20);
    const Image g = decode_image(test::encode_cv(grey, ".png"), "grey.png");
    ASSERT_EQ(g.channels, 3);
    for (int i = 0; i < 12; ++i)
        EXPECT_EQ(rgb_at(g, i % 4, i / 4), cv::Vec3i(i * 20, i * 20, i * 20));

    cv::Mat bgra(1, 3, CV_8UC4);
    bgra.at<cv::Vec4b>(0, 0) = {0, 0, 200, 255};  // opaque red
    bgra.at<cv::Vec4b>(0, 1) = {0, 0, 200, 0};    // transparent: white
    bgra.at<cv::Vec4b>(0, 2) = {0, 0, 0, 128};    // half-transparent black: mid grey
    const Image a = decode_image(test::encode_cv(bgra, ".png"), "rgba.png");
    ASSERT_EQ(a.channels, 3);
    EXPECT_EQ(rgb_at(a, 0, 0), cv::Vec3i(200, 0, 0));
    EXPECT_EQ(rgb_at(a, 1, 0), cv::Vec3i(255, 255, 255));
    EXPECT_EQ(rgb_at(a, 2, 0), cv::Vec3i(127, 127, 127));
}

TEST(ImageLoad, LosslessFormatsRoundTripExactly) {
    const cv::Mat bgr = textured(37, 23, 9);  // odd sizes: BMP row padding
    const std::vector<std::pair<std::string, std::vector<int>>> formats = {
        {".png", {}}, {".bmp", {}}, {".tiff", {}}, {".webp", {cv::IMWRITE_WEBP_QUALITY, 101}}};
    for (const auto& [ext, params] : formats) {
        const Image image = decode_image(test::encode_cv(bgr, ext, params), "rt" + ext);
        ASSERT_EQ(image.width, 37);
        ASSERT_EQ(image.height, 23);
        EXPECT_EQ(max_abs_diff(image, bgr), 0.0) << ext;
    }
    const Image webp =
        decode_image(test::encode_cv(bgr, ".webp", {cv::IMWRITE_WEBP_QUALITY, 90}), "lossy.webp");
    EXPECT_EQ(webp.width, 37);
}

TEST(ImageLoad, SaveAndLoadRoundTrip) {
    test::TempDir dir;
    Image image(21, 13, 3);
    for (std::size_t i = 0; i < image.pixels.size(); ++i)
        image.pixels[i] = static_cast<std::uint8_t>(i * 7);
    save_image(dir / "a.png", image);
    const Image back = load_image(dir / "a.png");
    EXPECT_EQ(back.pixels, image.pixels);
    Image smooth(40, 30, 3, 128);
    save_image(dir / "b.JPG", smooth);
    const Image jpeg = load_image(dir / "b.JPG");
    EXPECT_EQ(jpeg.width, 40);
    EXPECT_LE(cv::norm(rgb_at(jpeg, 20, 15) - cv::Vec3i(128, 128, 128), cv::NORM_INF), 2);
    EXPECT_THROW(save_image(dir / "c.gif", image), Error);
    EXPECT_EQ(fs::exists(dir / "c.gif"), false);
    Image inconsistent(4, 4, 3);
    inconsistent.pixels.resize(5);
    EXPECT_THROW(encode_image(inconsistent, "png"), Error);
}

// The PNG writer is our own (filtered rows deflated by libdeflate): every channel count, every
// level and the edge sizes must decode, through OpenCV's libpng, to exactly the same pixels.
TEST(ImageLoad, PngEncoderRoundTripsEveryChannelCountAndLevel) {
    std::mt19937 random(7);
    for (const int channels : {1, 3, 4}) {
        for (const auto& [w, h] : {std::pair{1, 1}, {1, 9}, {9, 1}, {64, 33}, {257, 130}}) {
            Image image(w, h, channels);
            for (std::size_t i = 0; i < image.pixels.size(); ++i) {
                // Half smooth, half noise: both the filter and the compressor are exercised.
                image.pixels[i] = (i / 97) % 2 ? static_cast<std::uint8_t>(random())
                                               : static_cast<std::uint8_t>(i / 5);
            }
            for (const int level : {0, 1, 6, 9, 42}) {
                EncodeOptions options;
                options.png_compression = level;
                const std::vector<std::uint8_t> png = encode_image(image, "png", options);
                const cv::Mat back = cv::imdecode(png, cv::IMREAD_UNCHANGED);
                ASSERT_EQ(back.cols, w);
                ASSERT_EQ(back.rows, h);
                ASSERT_EQ(back.channels(), channels);
                const Image decoded = decode_image(png, "round_trip.png");
                ASSERT_EQ(decoded.width, w);
                if (channels == 3) {
                    EXPECT_EQ(decoded.pixels, image.pixels)
                        << w << " x " << h << " level " << level;
                }
                cv::Mat expected = mat_view(image).clone();
                if (channels == 3)
                    cv::cvtColor(expected, expected, cv::COLOR_RGB2BGR);
                else if (channels == 4)
                    cv::cvtColor(expected, expected, cv::COLOR_RGBA2BGRA);
                EXPECT_EQ(cv::norm(back, expected, cv::NORM_INF), 0.0)
                    << channels << " channels, " << w << " x " << h << " level " << level;
            }
        }
    }
}

// ---- EXIF orientation ------------------------------------------------------------------------

/// The stored (as-encoded) picture for EXIF orientation `o` of the `upright` picture (W x H): by
/// the definitions of the tag, stored row 0 / column 0 are the upright picture's
/// 1: top/left 2: top/right 3: bottom/right 4: bottom/left 5: left/top 6: right/top
/// 7: right/bottom 8: left/bottom.
cv::Mat stored_for(const cv::Mat& upright, int o) {
    const int W = upright.cols, H = upright.rows;
    const bool swap = o >= 5;
    cv::Mat stored(swap ? W : H, swap ? H : W, upright.type());
    for (int ys = 0; ys < stored.rows; ++ys) {
        for (int xs = 0; xs < stored.cols; ++xs) {
            int x = 0, y = 0;
            switch (o) {
                case 1:
                    x = xs;
                    y = ys;
                    break;
                case 2:
                    x = W - 1 - xs;
                    y = ys;
                    break;
                case 3:
                    x = W - 1 - xs;
                    y = H - 1 - ys;
                    break;
                case 4:
                    x = xs;
                    y = H - 1 - ys;
                    break;
                case 5:
                    x = ys;
                    y = xs;
                    break;
                case 6:
                    x = W - 1 - ys;
                    y = xs;
                    break;
                case 7:
                    x = W - 1 - ys;
                    y = H - 1 - xs;
                    break;
                default:
                    x = ys;
                    y = H - 1 - xs;
                    break;
            }
            stored.at<cv::Vec3b>(ys, xs) = upright.at<cv::Vec3b>(y, x);
        }
    }
    return stored;
}

TEST(ImageLoad, ExifOrientationGivesTheUprightPicture) {
    const cv::Mat upright = test::quadrant_pattern(64, 48);  // landscape, 4 distinct quadrants
    for (const bool big_endian : {false, true}) {
        for (int o = 1; o <= 8; ++o) {
            SCOPED_TRACE(fmt::format("orientation {} {}", o, big_endian ? "MM" : "II"));
            const Bytes jpeg = test::with_exif_orientation(
                test::encode_cv(stored_for(upright, o), ".jpg", {cv::IMWRITE_JPEG_QUALITY, 95}), o,
                big_endian);
            EXPECT_EQ(read_image_info(jpeg, "o.jpg").orientation, o);
            const Image image = decode_image(jpeg, "o.jpg");
            ASSERT_EQ(image.width, 64);
            ASSERT_EQ(image.height, 48);
            for (const cv::Point at :
                 {cv::Point(16, 12), cv::Point(48, 12), cv::Point(16, 36), cv::Point(48, 36)}) {
                const cv::Vec3b bgr = upright.at<cv::Vec3b>(at);
                const cv::Vec3i want(bgr[2], bgr[1], bgr[0]);
                EXPECT_LE(cv::norm(rgb_at(image, at.x, at.y) - want, cv::NORM_INF), 12) << at;
            }
            LoadImageOptions raw;
            raw.apply_orientation = false;
            EXPECT_EQ(decode_image(jpeg, "o.jpg", raw).width, o >= 5 ? 48 : 64);
        }
    }
}

TEST(ImageLoad, ApplyExifOrientationIsExact) {
    cv::Mat upright(2, 3, CV_8UC3);
    for (int i = 0; i < 6; ++i)
        upright.at<cv::Vec3b>(i / 3, i % 3) = cv::Vec3b(static_cast<std::uint8_t>(i), 0, 0);
    for (int o = 1; o <= 8; ++o) {
        const cv::Mat stored = stored_for(upright, o);
        Image image(stored.cols, stored.rows, 3);
        std::copy(stored.datastart, stored.dataend, image.pixels.begin());
        const Image out = apply_exif_orientation(image, o);
        ASSERT_EQ(out.width, 3) << o;
        ASSERT_EQ(out.height, 2) << o;
        for (int i = 0; i < 6; ++i)
            EXPECT_EQ(out.at(i % 3, i / 3)[0], i) << "orientation " << o;
    }
}

// ---- EXIF lens -------------------------------------------------------------------------------

/// One entry of a hand-made TIFF directory. A RATIONAL with `rational` set is stored after the
/// directory, its offset in the value field; otherwise the value field holds `value` (a single
/// SHORT in its first two bytes), whatever the type and count say.
struct TiffTag {
    std::uint16_t tag = 0, type = 0;
    std::uint32_t count = 1, value = 0;
    std::optional<std::array<std::uint32_t, 2>> rational = {};
};
TiffTag short_tag(std::uint16_t tag, std::uint32_t value) {
    return {tag, 3, 1, value};
}
TiffTag long_tag(std::uint16_t tag, std::uint32_t value) {
    return {tag, 4, 1, value};
}
TiffTag rational_tag(std::uint16_t tag, std::uint32_t numerator, std::uint32_t denominator) {
    return {tag, 5, 1, 0, std::array<std::uint32_t, 2>{numerator, denominator}};
}

/// Appends TIFF directories to a block in either byte order (written into a pre-sized buffer).
struct TiffWriter {
    Bytes bytes;
    bool big_endian = false;

    void put(std::size_t at, std::uint32_t value, int size) {
        for (int k = 0; k < size; ++k) {
            const int shift = 8 * (big_endian ? size - 1 - k : k);
            bytes[at + static_cast<std::size_t>(k)] = static_cast<std::uint8_t>(value >> shift);
        }
    }
    /// The bytes directory(tags) appends: count, entries, next-IFD offset, rationals.
    static std::size_t size_of(const std::vector<TiffTag>& tags) {
        std::size_t size = 2 + 12 * tags.size() + 4;
        for (const TiffTag& t : tags)
            size += t.rational ? 8 : 0;
        return size;
    }
    /// Appends a directory of `tags` with no next directory; returns its offset.
    std::size_t directory(const std::vector<TiffTag>& tags) {
        const std::size_t at = bytes.size();
        bytes.resize(at + size_of(tags), 0);
        put(at, static_cast<std::uint32_t>(tags.size()), 2);
        std::size_t data = at + 2 + 12 * tags.size() + 4;
        for (std::size_t k = 0; k < tags.size(); ++k) {
            const TiffTag& t = tags[k];
            const std::size_t entry = at + 2 + 12 * k;
            put(entry, t.tag, 2);
            put(entry + 2, t.type, 2);
            put(entry + 4, t.count, 4);
            if (t.rational) {
                put(entry + 8, static_cast<std::uint32_t>(data), 4);
                put(data, (*t.rational)[0], 4);
                put(data + 4, (*t.rational)[1], 4);
                data += 8;
            } else {
                put(entry + 8, t.value, t.type == 3 && t.count == 1 ? 2 : 4);
            }
        }
        return at;
    }
};

/// A hand-made EXIF block: TIFF header, IFD0 at offset 8 holding `ifd0` and, when `exif` is not
/// empty, an Exif pointer (0x8769) to the directory after it, which holds `exif`.
Bytes exif_block(const std::vector<TiffTag>& ifd0, const std::vector<TiffTag>& exif,
                 bool big_endian = false) {
    TiffWriter w{Bytes(8, 0), big_endian};
    w.bytes[0] = w.bytes[1] = big_endian ? 'M' : 'I';
    w.put(2, 42, 2);
    w.put(4, 8, 4);
    std::vector<TiffTag> first = ifd0;
    if (!exif.empty()) {
        first.push_back(long_tag(0x8769, 0));
        first.back().value = static_cast<std::uint32_t>(8 + TiffWriter::size_of(first));
    }
    w.directory(first);
    if (!exif.empty())
        w.directory(exif);
    return w.bytes;
}

/// `jpeg` with an APP1 segment "Exif\0\0" + `tiff` inserted right after SOI.
Bytes jpeg_with_exif(const Bytes& jpeg, const Bytes& tiff) {
    const std::size_t length = 2 + 6 + tiff.size();
    Bytes out(jpeg.size() + 2 + length);
    const auto high = static_cast<std::uint8_t>(length >> 8);
    const auto low = static_cast<std::uint8_t>(length & 0xFF);
    const std::uint8_t head[] = {0xFF, 0xE1, high, low, 'E', 'x', 'i', 'f', 0, 0};
    std::memcpy(out.data(), jpeg.data(), 2);
    std::memcpy(out.data() + 2, head, sizeof head);
    std::memcpy(out.data() + 2 + sizeof head, tiff.data(), tiff.size());
    std::memcpy(out.data() + 2 + sizeof head + tiff.size(), jpeg.data() + 2, jpeg.size() - 2);
    return out;
}

/// `png` with an eXIf chunk holding `tiff` right after IHDR.
Bytes png_with_exif(const Bytes& png, const Bytes& tiff) {
    const Bytes chunk = test::png_chunk("eXIf", tiff);
    Bytes out(png.size() + chunk.size());
    std::memcpy(out.data(), png.data(), 33);  // signature and IHDR
    std::memcpy(out.data() + 33, chunk.data(), chunk.size());
    std::memcpy(out.data() + 33 + chunk.size(), png.data() + 33, png.size() - 33);
    return out;
}

/// A simple-format (lossy "VP8 ") `webp` of `width` x `height` rewritten in the extended format:
/// a VP8X chunk with the EXIF flag, the image chunk, then an EXIF chunk holding `tiff`.
Bytes webp_with_exif(const Bytes& webp, int width, int height, const Bytes& tiff) {
    const Bytes image(webp.begin() + 12, webp.end());
    const std::size_t pad = tiff.size() & 1;
    TiffWriter w{Bytes(12 + 18 + image.size() + 8 + tiff.size() + pad, 0), false};
    std::memcpy(w.bytes.data(), "RIFF", 4);
    w.put(4, static_cast<std::uint32_t>(w.bytes.size() - 8), 4);
    std::memcpy(w.bytes.data() + 8, "WEBPVP8X", 8);
    w.put(16, 10, 4);
    w.bytes[20] = 0x08;  // EXIF present
    w.put(24, static_cast<std::uint32_t>(width - 1), 3);
    w.put(27, static_cast<std::uint32_t>(height - 1), 3);
    std::memcpy(w.bytes.data() + 30, image.data(), image.size());
    const std::size_t at = 30 + image.size();
    std::memcpy(w.bytes.data() + at, "EXIF", 4);
    w.put(at + 4, static_cast<std::uint32_t>(tiff.size()), 4);
    std::memcpy(w.bytes.data() + at + 8, tiff.data(), tiff.size());
    return w.bytes;
}

/// A little-endian `tiff` file whose IFD0 is rewritten at its end with an Exif pointer (0x8769)
/// added, followed by an Exif directory holding `exif`.
Bytes tiff_with_exif(const Bytes& tiff, const std::vector<TiffTag>& exif) {
    EXPECT_EQ(tiff[0], 'I');
    const auto le = [&](std::size_t at, int size) {
        std::uint32_t v = 0;
        for (int k = size - 1; k >= 0; --k)
            v = (v << 8) | tiff[at + static_cast<std::size_t>(k)];
        return v;
    };
    const std::size_t ifd0 = le(4, 4);
    std::vector<TiffTag> tags;
    for (std::size_t k = 0; k < le(ifd0, 2); ++k) {
        const std::size_t entry = ifd0 + 2 + 12 * k;
        tags.push_back({static_cast<std::uint16_t>(le(entry, 2)),
                        static_cast<std::uint16_t>(le(entry + 2, 2)), le(entry + 4, 4),
                        le(entry + 8, 4)});
    }
    EXPECT_LT(tags.back().tag, 0x8769);  // entries stay in ascending tag order
    TiffWriter w{tiff, false};
    w.bytes.resize(w.bytes.size() + (w.bytes.size() & 1), 0);  // directories start on a word
    const std::size_t new_ifd0 = w.bytes.size();
    tags.push_back(long_tag(0x8769, 0));
    tags.back().value = static_cast<std::uint32_t>(new_ifd0 + TiffWriter::size_of(tags));
    w.directory(tags);
    w.directory(exif);
    w.put(4, static_cast<std::uint32_t>(new_ifd0), 4);
    return w.bytes;
}

/// A phone camera's Exif sub-IFD: 4.25 mm lens, 7143 pixels per cm on the focal plane, a
/// 4032 x 3024 picture.
std::vector<TiffTag> phone_lens_tags() {
    return {long_tag(0xA002, 4032),          short_tag(0xA003, 3024),
            rational_tag(0x920A, 425, 100),  rational_tag(0xA20E, 71430, 10),
            rational_tag(0xA20F, 71430, 10), short_tag(0xA210, 3)};
}
constexpr double phone_focal_px_at_4032 = 4.25 * 714.3;

void expect_near_relative(std::optional<double> value, double expected) {
    ASSERT_TRUE(value.has_value());
    EXPECT_NEAR(*value, expected, 1e-12 * expected);
}

const Bytes& lens_test_jpeg() {
    static const Bytes jpeg =
        test::encode_cv(test::quadrant_pattern(64, 48), ".jpg", {cv::IMWRITE_JPEG_QUALITY, 90});
    return jpeg;
}

TEST(ImageLens, FocalLengthIn35mmFilmGivesPixelsFromTheDiagonal) {
    EXPECT_TRUE(read_image_info(lens_test_jpeg(), "plain.jpg").lens.empty());
    EXPECT_TRUE(decode_image_with_warnings(lens_test_jpeg(), "plain.jpg").lens.empty());
    for (const bool big_endian : {false, true}) {
        SCOPED_TRACE(big_endian ? "MM" : "II");
        const Bytes jpeg =
            jpeg_with_exif(lens_test_jpeg(), exif_block({}, {short_tag(0xA405, 26)}, big_endian));
        const LensInfo header = read_image_info(jpeg, "f35.jpg").lens;
        ASSERT_TRUE(header.focal_length_35mm.has_value());
        EXPECT_EQ(*header.focal_length_35mm, 26.0);
        EXPECT_FALSE(header.focal_length_mm || header.focal_plane_x_resolution ||
                     header.focal_plane_y_resolution || header.pixel_x_dimension ||
                     header.pixel_y_dimension);
        const DecodedImage decoded = decode_image_with_warnings(jpeg, "f35.jpg");
        EXPECT_TRUE(decoded.warnings.empty());
        ASSERT_EQ(decoded.image.width, 64);
        ASSERT_EQ(decoded.image.height, 48);
        ASSERT_TRUE(decoded.lens.focal_length_35mm.has_value());
        EXPECT_EQ(*decoded.lens.focal_length_35mm, 26.0);
        // hypot(64, 48) = 80
        expect_near_relative(focal_length_px(decoded.lens, 64, 48), 26.0 * 80.0 / 43.2666);
    }
}

TEST(ImageLens, FocalLengthAndFocalPlaneResolutionGivePixels) {
    for (const bool big_endian : {false, true}) {
        SCOPED_TRACE(big_endian ? "MM" : "II");
        // Without the picture's size: the photo is taken to be at the sensor's resolution.
        const std::vector<TiffTag> tags = {rational_tag(0x920A, 425, 100),
                                           rational_tag(0xA20E, 71430, 10), short_tag(0xA210, 3)};
        const DecodedImage unsized = decode_image_with_warnings(
            jpeg_with_exif(lens_test_jpeg(), exif_block({}, tags, big_endian)), "mm.jpg");
        ASSERT_TRUE(unsized.lens.focal_length_mm.has_value());
        EXPECT_DOUBLE_EQ(*unsized.lens.focal_length_mm, 4.25);
        expect_near_relative(unsized.lens.focal_plane_x_resolution, 714.3);  // pixels per mm
        EXPECT_FALSE(unsized.lens.focal_length_35mm || unsized.lens.focal_plane_y_resolution ||
                     unsized.lens.pixel_x_dimension || unsized.lens.pixel_y_dimension);
        expect_near_relative(focal_length_px(unsized.lens, 64, 48), phone_focal_px_at_4032);
        // With it: the 4032 x 3024 picture was resized to 64 x 48.
        const LensInfo lens =
            read_image_info(
                jpeg_with_exif(lens_test_jpeg(), exif_block({}, phone_lens_tags(), big_endian)),
                "phone.jpg")
                .lens;
        EXPECT_EQ(lens.pixel_x_dimension, 4032);
        EXPECT_EQ(lens.pixel_y_dimension, 3024);
        expect_near_relative(lens.focal_plane_y_resolution, 714.3);
        expect_near_relative(focal_length_px(lens, 64, 48), phone_focal_px_at_4032 * 64 / 4032);
    }
}

TEST(ImageLens, FocalPlaneResolutionUnitIsApplied) {
    const std::vector<std::pair<std::optional<std::uint32_t>, double>> units = {
        {std::nullopt, 500 / 25.4},
        {2, 500 / 25.4},
        {3, 50.0},
        {4, 500.0},
        {5, 500'000.0},
        {1, 0.0},  // no absolute unit
        {7, 0.0}};
    for (const auto& [unit, per_mm] : units) {
        SCOPED_TRACE(unit ? std::to_string(*unit) : "no unit tag");
        std::vector<TiffTag> tags = {rational_tag(0xA20E, 500, 1)};
        if (unit)
            tags.push_back(short_tag(0xA210, *unit));
        const LensInfo lens =
            read_image_info(jpeg_with_exif(lens_test_jpeg(), exif_block({}, tags)), "u.jpg").lens;
        if (per_mm > 0)
            expect_near_relative(lens.focal_plane_x_resolution, per_mm);
        else
            EXPECT_TRUE(lens.empty());
    }
}

TEST(ImageLens, RotatedPhotoGivesTheSameFocalLengthInPixels) {
    // Stored 48 x 64 by a camera whose picture was 3024 x 4032, to be turned upright (64 x 48).
    const Bytes stored = test::encode_cv(stored_for(test::quadrant_pattern(64, 48), 6), ".jpg",
                                         {cv::IMWRITE_JPEG_QUALITY, 90});
    std::vector<TiffTag> tags = phone_lens_tags();
    tags[0].value = 3024;
    tags[1].value = 4032;
    for (const bool use_35mm : {false, true}) {
        SCOPED_TRACE(use_35mm ? "35 mm equivalent" : "focal plane resolution");
        std::vector<TiffTag> exif = tags;
        if (use_35mm)
            exif.push_back(short_tag(0xA405, 26));
        const Bytes jpeg = jpeg_with_exif(stored, exif_block({short_tag(274, 6)}, exif));
        EXPECT_EQ(read_image_info(jpeg, "r.jpg").orientation, 6);
        const DecodedImage upright = decode_image_with_warnings(jpeg, "r.jpg");
        ASSERT_EQ(upright.image.width, 64);
        ASSERT_EQ(upright.image.height, 48);
        LoadImageOptions raw;
        raw.apply_orientation = false;
        const DecodedImage as_stored = decode_image_with_warnings(jpeg, "r.jpg", raw);
        ASSERT_EQ(as_stored.image.width, 48);
        const double expected =
            use_35mm ? 26.0 * 80.0 / 43.2666 : phone_focal_px_at_4032 * 64 / 4032;
        expect_near_relative(focal_length_px(upright.lens, 64, 48), expected);
        expect_near_relative(focal_length_px(as_stored.lens, 48, 64), expected);
    }
}

TEST(ImageLens, DamagedExifDecodesWithAnEmptyLens) {
    const TiffTag upside_down = short_tag(274, 3);
    // The undamaged block: the lens is read.
    const Bytes good = exif_block({upside_down}, phone_lens_tags());
    ASSERT_FALSE(read_image_info(jpeg_with_exif(lens_test_jpeg(), good), "g.jpg").lens.empty());
    const std::size_t exif_ifd = 8 + 2 + 2 * 12 + 4;   // after IFD0's two entries
    const std::size_t pointer_field = 8 + 2 + 12 + 8;  // the value of IFD0's second entry

    std::vector<std::pair<std::string, Bytes>> cases;
    cases.emplace_back("sub-IFD pointer past the end",
                       exif_block({upside_down, long_tag(0x8769, 0xFFFFFFF0)}, {}));
    Bytes at_end = exif_block({upside_down, long_tag(0x8769, 0)}, {});
    ASSERT_EQ(at_end.size(), exif_ifd);
    at_end[pointer_field] = static_cast<std::uint8_t>(exif_ifd - 1);  // its last byte
    cases.emplace_back("sub-IFD pointer to the last byte", at_end);
    cases.emplace_back("sub-IFD pointer to IFD0 itself",
                       exif_block({upside_down, long_tag(0x8769, 8), short_tag(0xA405, 26)}, {}));
    Bytes runs_off = good;
    runs_off[exif_ifd] = runs_off[exif_ifd + 1] = 0xFF;  // 65535 entries
    cases.emplace_back("sub-IFD longer than the block", runs_off);
    cases.emplace_back(
        "zero denominators",
        exif_block({upside_down}, {rational_tag(0x920A, 425, 0), rational_tag(0xA20E, 71430, 0),
                                   short_tag(0xA210, 3)}));
    cases.emplace_back("zero values",
                       exif_block({upside_down}, {rational_tag(0x920A, 0, 100),
                                                  short_tag(0xA405, 0), long_tag(0xA002, 0)}));
    cases.emplace_back("count 0xFFFFFFFF",
                       exif_block({upside_down}, {TiffTag{0x920A, 5, 0xFFFFFFFF, 0, {{425, 100}}},
                                                  TiffTag{0xA405, 3, 0xFFFFFFFF, 26},
                                                  TiffTag{0xA002, 4, 0xFFFFFFFF, 4032}}));
    // The last one's numerator is the block's last 4 bytes (the denominator of ExposureTime,
    // which is not read), its denominator the JPEG data after the block.
    Bytes straddle =
        exif_block({upside_down}, {rational_tag(0x829A, 1, 100), TiffTag{0x920A, 5, 1, 0xFFFFFFFC},
                                   TiffTag{0xA20E, 5, 1, 0}});
    straddle[exif_ifd + 2 + 2 * 12 + 8] = static_cast<std::uint8_t>(straddle.size() - 4);
    cases.emplace_back("rationals past the end", straddle);
    Bytes short_pointer = good;
    short_pointer[pointer_field - 6] = 3;  // SHORT (the low half of the offset, little-endian)
    cases.emplace_back("sub-IFD pointer of the wrong type", short_pointer);
    for (const auto& [what, tiff] : cases) {
        SCOPED_TRACE(what);
        const Bytes jpeg = jpeg_with_exif(lens_test_jpeg(), tiff);
        const ImageInfo info = read_image_info(jpeg, "damaged.jpg");
        EXPECT_EQ(info.orientation, 3);
        EXPECT_TRUE(info.lens.empty());
        DecodedImage decoded;
        ASSERT_NO_THROW(decoded = decode_image_with_warnings(jpeg, "damaged.jpg"));
        EXPECT_EQ(decoded.image.width, 64);
        EXPECT_EQ(decoded.image.height, 48);
        EXPECT_TRUE(decoded.lens.empty());
        EXPECT_FALSE(focal_length_px(decoded.lens, 64, 48).has_value());
    }
}

TEST(ImageLens, TwoExifSegmentsInAJpeg) {
    // The first segment with an orientation sets it, the first with a lens the lens, as before
    // lenses were read: a segment with orientation 1 does not stop the search for another.
    const Bytes rotated_only = exif_block({short_tag(274, 6)}, {});
    const Bytes lens_and_upside_down = exif_block({short_tag(274, 3)}, {short_tag(0xA405, 26)});
    const Bytes lens_only = exif_block({short_tag(274, 1)}, {short_tag(0xA405, 28)});
    const ImageInfo first = read_image_info(
        jpeg_with_exif(jpeg_with_exif(lens_test_jpeg(), lens_and_upside_down), rotated_only),
        "two.jpg");
    EXPECT_EQ(first.orientation, 6);
    EXPECT_EQ(first.lens.focal_length_35mm, 26.0);
    const ImageInfo second = read_image_info(
        jpeg_with_exif(jpeg_with_exif(lens_test_jpeg(), lens_and_upside_down), lens_only),
        "two.jpg");
    EXPECT_EQ(second.orientation, 3);
    EXPECT_EQ(second.lens.focal_length_35mm, 28.0);
}

TEST(ImageLens, EveryByteOfTheExifCanBeDamaged) {
    // Any value in any byte of the block: the image still decodes, and whatever lens is read
    // is positive and finite.
    const Bytes tiff = exif_block({short_tag(274, 1)}, phone_lens_tags());
    std::mt19937 rng(11);
    for (std::size_t at = 0; at < tiff.size(); ++at) {
        for (const std::uint8_t value :
             {std::uint8_t(0), std::uint8_t(0xFF), static_cast<std::uint8_t>(rng())}) {
            Bytes damaged = tiff;
            damaged[at] = value;
            const Bytes jpeg = jpeg_with_exif(lens_test_jpeg(), damaged);
            DecodedImage decoded;
            ASSERT_NO_THROW(decoded = decode_image_with_warnings(jpeg, "d.jpg")) << at;
            const LensInfo& lens = decoded.lens;
            for (const std::optional<double>& v :
                 {lens.focal_length_mm, lens.focal_length_35mm, lens.focal_plane_x_resolution,
                  lens.focal_plane_y_resolution,
                  focal_length_px(lens, decoded.image.width, decoded.image.height)}) {
                if (v) {
                    EXPECT_GT(*v, 0) << at;
                    EXPECT_TRUE(std::isfinite(*v)) << at << ": " << *v;
                }
            }
            for (const std::optional<int>& v : {lens.pixel_x_dimension, lens.pixel_y_dimension}) {
                if (v) {
                    EXPECT_GT(*v, 0) << at;
                }
            }
        }
    }
}

TEST(ImageLens, PngWebpAndTiffCarryTheLens) {
    const cv::Mat bgr = test::quadrant_pattern(64, 48);
    test::TempDir dir;
    for (const bool big_endian : {false, true}) {
        SCOPED_TRACE(big_endian ? "MM" : "II");
        const Bytes tiff = exif_block({}, phone_lens_tags(), big_endian);
        const Bytes png = png_with_exif(test::encode_cv(bgr, ".png"), tiff);
        write(dir / "lens.png", png);
        const std::vector<std::pair<std::string, DecodedImage>> decoded = {
            {"png", decode_image_with_warnings(png, "lens.png")},
            {"png file", load_image_with_warnings(dir / "lens.png")},  // streamed
            {"webp",
             decode_image_with_warnings(
                 webp_with_exif(test::encode_cv(bgr, ".webp", {cv::IMWRITE_WEBP_QUALITY, 90}), 64,
                                48, tiff),
                 "lens.webp")},
        };
        for (const auto& [what, image] : decoded) {
            SCOPED_TRACE(what);
            EXPECT_TRUE(image.warnings.empty());
            ASSERT_EQ(image.image.width, 64);
            EXPECT_EQ(image.lens.focal_length_mm, 4.25);
            EXPECT_EQ(image.lens.pixel_x_dimension, 4032);
            expect_near_relative(focal_length_px(image.lens, 64, 48),
                                 phone_focal_px_at_4032 * 64 / 4032);
        }
    }
    // A TIFF file's own Exif sub-IFD.
    const Bytes tiff = tiff_with_exif(test::encode_cv(bgr, ".tiff"), phone_lens_tags());
    const DecodedImage decoded = decode_image_with_warnings(tiff, "lens.tiff");
    EXPECT_TRUE(decoded.warnings.empty()) << decoded.warnings[0];
    ASSERT_EQ(decoded.image.width, 64);
    EXPECT_LE(max_abs_diff(decoded.image, bgr), 0);
    EXPECT_EQ(decoded.lens.focal_length_mm, 4.25);
    expect_near_relative(focal_length_px(decoded.lens, 64, 48), phone_focal_px_at_4032 * 64 / 4032);
}

TEST(ImageLens, FocalLengthPxPrefersThe35mmEquivalentAndNeedsAResolution) {
    LensInfo lens;
    EXPECT_TRUE(lens.empty());
    EXPECT_FALSE(focal_length_px(lens, 64, 48).has_value());
    lens.focal_length_mm = 4.25;
    EXPECT_FALSE(lens.empty());
    EXPECT_FALSE(focal_length_px(lens, 64, 48).has_value());  // no resolution
    lens.focal_plane_y_resolution = 700.0;                    // the y resolution stands in
    expect_near_relative(focal_length_px(lens, 64, 48), 4.25 * 700.0);
    lens.focal_plane_x_resolution = 714.3;
    expect_near_relative(focal_length_px(lens, 64, 48), 4.25 * 714.3);
    lens.pixel_x_dimension = 4032;  // one dimension alone does not scale
    expect_near_relative(focal_length_px(lens, 64, 48), 4.25 * 714.3);
    lens.pixel_y_dimension = 3024;
    expect_near_relative(focal_length_px(lens, 64, 48), 4.25 * 714.3 * 64 / 4032);
    expect_near_relative(focal_length_px(lens, 48, 64), 4.25 * 714.3 * 64 / 4032);
    lens.focal_length_35mm = 26.0;
    expect_near_relative(focal_length_px(lens, 64, 48), 26.0 * 80.0 / 43.2666);
    EXPECT_FALSE(focal_length_px(lens, 0, 48).has_value());
    EXPECT_FALSE(focal_length_px(lens, 64, -1).has_value());
    LensInfo one_dimension;
    one_dimension.pixel_y_dimension = 1;
    EXPECT_FALSE(one_dimension.empty());
}

// ---- files that are not images ---------------------------------------------------------------

TEST(ImageLoad, MissingFileDirectoryAndNonRegularFilesAreRefused) {
    test::TempDir dir;
    EXPECT_NE(
        input_error([&] { load_image(dir / "missing.jpg"); }, "missing.jpg").find("no such file"),
        std::string::npos);
    fs::create_directory(dir / "folder.jpg");
    EXPECT_NE(input_error([&] { load_image(dir / "folder.jpg"); }, "folder.jpg").find("directory"),
              std::string::npos);
    // A path through a regular file (ENOTDIR): unreadable for any user, root included.
    write(dir / "plain", {1, 2, 3});
    input_error([&] { load_image(dir / "plain" / "x.jpg"); }, "x.jpg");
    // A FIFO with no writer: refused at once instead of blocking.
    ASSERT_EQ(::mkfifo((dir / "pipe.jpg").c_str(), 0600), 0);
    EXPECT_NE(
        input_error([&] { load_image(dir / "pipe.jpg"); }, "pipe.jpg").find("not a regular file"),
        std::string::npos);
    // A symlink loop.
    fs::create_symlink(dir / "loop-b.jpg", dir / "loop-a.jpg");
    fs::create_symlink(dir / "loop-a.jpg", dir / "loop-b.jpg");
    EXPECT_NE(
        input_error([&] { load_image(dir / "loop-a.jpg"); }, "loop-a.jpg").find("symbolic links"),
        std::string::npos);
    // A device is not a regular file either.
    input_error([&] { load_image("/dev/zero"); }, "/dev/zero");
}

TEST(ImageLoad, FileWithoutReadPermissionIsRefused) {
    test::TempDir dir;
    write(dir / "secret.png", test::encode_cv(textured(8, 8, 1), ".png"));
    fs::permissions(dir / "secret.png", fs::perms::none);
    const auto refusal = [&] {
        return input_error([&] { load_image(dir / "secret.png"); }, "secret.png");
    };
    if (::geteuid() != 0) {
        EXPECT_NE(refusal().find("permission denied"), std::string::npos);
        return;
    }
    // Permission bits do not stop root: the load runs in a child that became user "nobody"
    // (65534), reporting through its exit status (0: the expected error; 1: none or another,
    // which the child's failure messages describe).
    fs::permissions(dir.path(), fs::perms::owner_all | fs::perms::others_exec);
    const pid_t pid = ::fork();
    ASSERT_GE(pid, 0);
    if (pid == 0) {
        if (::setgid(65534) != 0 || ::setuid(65534) != 0)
            ::_exit(2);
        const bool refused = refusal().find("permission denied") != std::string::npos;
        // No exit handlers: they belong to the test runner.
        ::_exit(refused && !::testing::Test::HasFailure() ? 0 : 1);
    }
    int status = 0;
    ASSERT_EQ(::waitpid(pid, &status, 0), pid);
    ASSERT_TRUE(WIFEXITED(status));
    if (WEXITSTATUS(status) == 2)
        GTEST_SKIP() << "running as root, and this system does not let it become user nobody";
    EXPECT_EQ(WEXITSTATUS(status), 0) << "no input error naming the file and 'permission denied'";
}

TEST(ImageLoad, FileLargerThanTheLimitIsRefusedBeforeReading) {
    test::TempDir dir;
    write(dir / "big.png", test::encode_cv(textured(64, 64, 1), ".png"));
    LoadImageOptions options;
    options.max_file_bytes = 100;
    EXPECT_NE(
        input_error([&] { load_image(dir / "big.png", options); }, "big.png").find("larger than"),
        std::string::npos);
}

// ---- the decoder libraries: quiet, and what they recover from ---------------------------------

/// What `f` writes to stderr (file descriptor 2, where the C libraries print), captured in a
/// temporary file. An exception from `f` is rethrown after stderr is restored.
std::string stderr_during(const std::function<void()>& f) {
    test::TempDir dir;
    const fs::path path = dir / "stderr.txt";
    std::fflush(stderr);
    const int saved = ::dup(2);
    FILE* capture = std::fopen(path.c_str(), "w");
    if (saved < 0 || !capture)
        ADD_FAILURE() << "cannot capture stderr";
    ::dup2(::fileno(capture), 2);
    std::exception_ptr error;
    try {
        f();
    } catch (...) {
        error = std::current_exception();
    }
    std::fflush(stderr);
    ::dup2(saved, 2);
    ::close(saved);
    std::fclose(capture);
    if (error)
        std::rethrow_exception(error);
    return test::read_bytes(path);
}

/// A lossy JPEG of a textured picture (its scan data is long enough to damage in places).
Bytes textured_jpeg(int width, int height) {
    return test::encode_cv(textured(width, height, 4), ".jpg", {cv::IMWRITE_JPEG_QUALITY, 90});
}

TEST(ImageDecoders, JpegWhoseDataEndsFarTooEarlyIsRefusedAsTruncated) {
    // A 1.5 KB file whose header declares 10000 x 10000 pixels: the data ends in the first rows.
    const Bytes jpeg = test::jpeg_declaring(textured_jpeg(40, 40), 10000, 10000);
    ASSERT_LT(jpeg.size(), 4000u);
    std::string message;
    const std::string printed = stderr_during([&] { message = decode_error(jpeg, "tall.jpg"); });
    EXPECT_EQ(printed, "");
    EXPECT_NE(message.find("truncated or corrupt"), std::string::npos) << message;
    EXPECT_NE(message.find("10000 x 10000"), std::string::npos) << message;
    // Also when only the height is too large (the data ends two thirds of the way down).
    const Bytes taller = test::jpeg_declaring(textured_jpeg(64, 64), 64, 96);
    EXPECT_NE(decode_error(taller, "taller.jpg").find("truncated or corrupt"), std::string::npos);
}

TEST(ImageDecoders, JpegWithADamagedEndDecodesWithOneWarning) {
    const Bytes good = textured_jpeg(256, 256);
    // Scan data garbled close to its end: the decoder recovers; the picture is usable.
    const Bytes garbled = test::garble_jpeg_scan(good, 0.985, 24, 1);
    DecodedImage decoded;
    const std::string printed =
        stderr_during([&] { decoded = decode_image_with_warnings(garbled, "garbled.jpg"); });
    EXPECT_EQ(printed, "");
    EXPECT_EQ(decoded.image.width, 256);
    EXPECT_EQ(decoded.image.height, 256);
    ASSERT_EQ(decoded.warnings.size(), 1u);
    EXPECT_EQ(decoded.warnings[0].rfind("garbled.jpg: ", 0), 0u) << decoded.warnings[0];
    EXPECT_EQ(decoded.warnings[0].find('\n'), std::string::npos);
    // The rows before the damage are the undamaged picture's.
    const Image clean = decode_image(good, "good.jpg");
    EXPECT_TRUE(std::equal(clean.pixels.begin(), clean.pixels.begin() + 200 * 256 * 3,
                           decoded.image.pixels.begin()));
    // Stray bytes between the last row and the end marker: one warning too.
    Bytes stray = good;
    stray.insert(stray.end() - 2, {1, 2, 3, 4, 5});
    const DecodedImage extra = decode_image_with_warnings(stray, "stray.jpg");
    ASSERT_EQ(extra.warnings.size(), 1u);
    EXPECT_NE(extra.warnings[0].find("stray.jpg"), std::string::npos);
    EXPECT_EQ(extra.image.pixels, clean.pixels);
}

TEST(ImageDecoders, PngWithIendBeforeTheImageDataIsRefusedQuietly) {
    const Bytes png = test::png_iend_out_of_place();
    ASSERT_EQ(png.size(), 54u);
    std::string message;
    EXPECT_EQ(stderr_during([&] { message = decode_error(png, "iend.png"); }), "");
    EXPECT_NE(message.find("not a valid PNG"), std::string::npos) << message;
}

TEST(ImageDecoders, MalformedWebpAndTiffAreRefusedQuietly) {
    const cv::Mat bgr = textured(48, 32, 6);
    const Bytes webp =
        test::garble_webp(test::encode_cv(bgr, ".webp", {cv::IMWRITE_WEBP_QUALITY, 80}));
    const Bytes tiff = test::tiff_with_unknown_compression(test::encode_cv(bgr, ".tiff"));
    std::string webp_message, tiff_message;
    EXPECT_EQ(stderr_during([&] {
                  webp_message = decode_error(webp, "bad.webp");
                  tiff_message = decode_error(tiff, "bad.tiff");
              }),
              "");
    EXPECT_NE(webp_message.find("not a valid WebP"), std::string::npos) << webp_message;
    EXPECT_NE(tiff_message.find("not a valid TIFF"), std::string::npos) << tiff_message;
}

TEST(ImageDecoders, NoDecoderPrintsAnythingOnDamagedInput) {
    // Every prefix and many single-byte changes of each format: errors or warnings, never a word
    // on stderr.
    std::mt19937 rng(5);
    const std::string printed = stderr_during([&] {
        for (const Encoded& file : small_files()) {
            for (std::size_t length = 0; length < file.bytes.size(); ++length)
                decode_error(Bytes(file.bytes.begin(), file.bytes.begin() + long(length)),
                             file.name);
            for (int trial = 0; trial < 200; ++trial) {
                Bytes damaged = file.bytes;
                damaged[rng() % damaged.size()] = static_cast<std::uint8_t>(rng());
                try {
                    decode_image_with_warnings(damaged, file.name);
                } catch (const Error& e) {
                    EXPECT_EQ(e.kind(), ErrorKind::input) << e.what();
                }
            }
        }
    });
    EXPECT_EQ(printed, "");
}

TEST(ImageDecoders, CleanFilesGiveNoWarnings) {
    for (const Encoded& file : small_files()) {
        const DecodedImage decoded = decode_image_with_warnings(file.bytes, file.name);
        EXPECT_TRUE(decoded.warnings.empty()) << file.name << ": " << decoded.warnings[0];
    }
}

// ---- GIF: the first frame only ----------------------------------------------------------------

/// A 300-frame GIF (16 x 12): frame 0 a checkerboard of palette entries 0 and 1, the others
/// entry 2, then every frame after the first made undecodable.
Bytes long_gif_with_corrupt_later_frames() {
    const int w = 16, h = 12;
    std::vector<Bytes> frames(300, Bytes(w * h, 2));
    for (int i = 0; i < w * h; ++i)
        frames[0][static_cast<std::size_t>(i)] = static_cast<std::uint8_t>((i % w + i / w) % 2);
    return test::gif_with_corrupt_later_frames(
        test::animated_gif(w, h, {{250, 10, 10}, {10, 250, 10}, {10, 10, 250}}, frames));
}

void expect_checkerboard(const Image& image) {
    ASSERT_EQ(image.width, 16);
    ASSERT_EQ(image.height, 12);
    for (int y = 0; y < 12; ++y)
        for (int x = 0; x < 16; ++x)
            ASSERT_EQ(rgb_at(image, x, y),
                      (x + y) % 2 ? cv::Vec3i(10, 250, 10) : cv::Vec3i(250, 10, 10))
                << x << "," << y;
}

TEST(ImageDecoders, GifFramesAfterTheFirstAreNeverDecoded) {
    // Later frames no LZW decoder accepts: the GIF still loads, as its first frame, from memory
    // and from a file (where it is streamed).
    const Bytes gif = long_gif_with_corrupt_later_frames();
    expect_checkerboard(decode_image(gif, "long.gif"));
    test::TempDir dir;
    write(dir / "long.gif", gif);
    DecodedImage loaded;
    EXPECT_EQ(stderr_during([&] { loaded = load_image_with_warnings(dir / "long.gif"); }), "");
    expect_checkerboard(loaded.image);
    EXPECT_TRUE(loaded.warnings.empty());
}

TEST(ImageDecoders, StreamedGifCutShortIsRefused) {
    // The container is still walked to its trailer: a file cut inside a later frame, or with
    // its trailer missing, is truncated, as in memory.
    const Bytes gif = long_gif_with_corrupt_later_frames();
    test::TempDir dir;
    for (const std::size_t length : {gif.size() / 2, gif.size() - 1, std::size_t(40)}) {
        write(dir / "cut.gif", Bytes(gif.begin(), gif.begin() + long(length)));
        const std::string message = input_error([&] { load_image(dir / "cut.gif"); }, "cut.gif");
        EXPECT_NE(message.find("truncated"), std::string::npos) << length << ": " << message;
    }
    // A screen over the pixel limit is refused before anything is decoded.
    Bytes huge = gif;
    huge[6] = huge[7] = huge[8] = huge[9] = 0xFF;
    write(dir / "huge.gif", huge);
    EXPECT_NE(input_error([&] { load_image(dir / "huge.gif"); }, "huge.gif").find("65535 x 65535"),
              std::string::npos);
}

// ---- PNG: decoded row by row, transformed in the decoder ----------------------------------------

TEST(ImageDecoders, SixteenBitRgbaPngIsScaledThenComposited) {
    cv::Mat bgra16(3, 40, CV_16UC4);
    std::mt19937 rng(3);
    for (int y = 0; y < 3; ++y)
        for (int x = 0; x < 40; ++x)
            bgra16.at<cv::Vec4w>(y, x) =
                cv::Vec4w(static_cast<std::uint16_t>(rng()), static_cast<std::uint16_t>(rng()),
                          static_cast<std::uint16_t>(rng()),
                          static_cast<std::uint16_t>(x == 0   ? 0
                                                     : x == 1 ? 65535
                                                              : rng()));
    const Image image = decode_image(test::encode_cv(bgra16, ".png"), "deep-alpha.png");
    const auto to8 = [](int v) { return static_cast<int>(std::lround(v * 255.0 / 65535.0)); };
    for (int y = 0; y < 3; ++y) {
        for (int x = 0; x < 40; ++x) {
            const cv::Vec4w v = bgra16.at<cv::Vec4w>(y, x);
            const int a = to8(v[3]);
            const auto over = [&](int c) { return (to8(c) * a + 255 * (255 - a) + 127) / 255; };
            ASSERT_EQ(rgb_at(image, x, y), cv::Vec3i(over(v[2]), over(v[1]), over(v[0])))
                << x << "," << y;
        }
    }
}

/// An Adam7-interlaced PNG of `rgba` (width x height x 4 bytes) written with libpng, or without
/// its alpha channel when `alpha` is false.
Bytes interlaced_png(const std::vector<std::uint8_t>& rgba, int width, int height, bool alpha) {
    Bytes out;
    png_structp writer = png_create_write_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, nullptr);
    png_infop info = png_create_info_struct(writer);
    png_set_write_fn(
        writer, &out,
        [](png_structp p, png_bytep data, std::size_t n) {
            auto* bytes = static_cast<Bytes*>(png_get_io_ptr(p));
            bytes->insert(bytes->end(), data, data + n);
        },
        nullptr);
    png_set_IHDR(writer, info, static_cast<png_uint_32>(width), static_cast<png_uint_32>(height), 8,
                 alpha ? PNG_COLOR_TYPE_RGBA : PNG_COLOR_TYPE_RGB, PNG_INTERLACE_ADAM7,
                 PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
    std::vector<std::uint8_t> rows_data;
    for (std::size_t i = 0; i < rgba.size(); i += 4)
        rows_data.insert(rows_data.end(), rgba.begin() + long(i),
                         rgba.begin() + long(i) + (alpha ? 4 : 3));
    std::vector<png_bytep> rows;
    for (int y = 0; y < height; ++y)
        rows.push_back(rows_data.data() + std::size_t(y) * width * (alpha ? 4 : 3));
    png_set_rows(writer, info, rows.data());
    png_write_png(writer, info, PNG_TRANSFORM_IDENTITY, nullptr);
    png_destroy_write_struct(&writer, &info);
    return out;
}

TEST(ImageDecoders, InterlacedPngDecodes) {
    const int w = 23, h = 17;
    std::vector<std::uint8_t> rgba(std::size_t(w) * h * 4);
    std::mt19937 rng(8);
    for (auto& v : rgba)
        v = static_cast<std::uint8_t>(rng());
    for (const bool alpha : {false, true}) {
        SCOPED_TRACE(alpha ? "RGBA" : "RGB");
        const Image image = decode_image(interlaced_png(rgba, w, h, alpha), "adam7.png");
        ASSERT_EQ(image.width, w);
        ASSERT_EQ(image.height, h);
        for (int i = 0; i < w * h; ++i) {
            const std::uint8_t* p = &rgba[std::size_t(i) * 4];
            const int a = alpha ? p[3] : 255;
            const auto over = [&](int c) { return (c * a + 255 * (255 - a) + 127) / 255; };
            ASSERT_EQ(rgb_at(image, i % w, i / w), cv::Vec3i(over(p[0]), over(p[1]), over(p[2])))
                << i;
        }
    }
}

TEST(ImageDecoders, AlphaInWebpAndTiffIsCompositedOverWhite) {
    cv::Mat bgra(2, 2, CV_8UC4);
    bgra.at<cv::Vec4b>(0, 0) = {0, 0, 200, 255};  // opaque red
    bgra.at<cv::Vec4b>(0, 1) = {0, 0, 200, 0};    // transparent: white
    bgra.at<cv::Vec4b>(1, 0) = {0, 0, 0, 128};    // half-transparent black: mid grey
    bgra.at<cv::Vec4b>(1, 1) = {90, 60, 30, 255};
    for (const auto& [ext, params] : std::vector<std::pair<std::string, std::vector<int>>>{
             {".webp", {cv::IMWRITE_WEBP_QUALITY, 101}}, {".tiff", {}}}) {
        SCOPED_TRACE(ext);
        const Image image = decode_image(test::encode_cv(bgra, ext, params), "alpha" + ext);
        EXPECT_EQ(rgb_at(image, 0, 0), cv::Vec3i(200, 0, 0));
        EXPECT_EQ(rgb_at(image, 1, 0), cv::Vec3i(255, 255, 255));
        EXPECT_LE(cv::norm(rgb_at(image, 0, 1) - cv::Vec3i(127, 127, 127), cv::NORM_INF), 1);
        EXPECT_EQ(rgb_at(image, 1, 1), cv::Vec3i(30, 60, 90));
    }
}

}  // namespace
}  // namespace facetween::io
