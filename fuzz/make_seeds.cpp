// Writes the seed corpora of the fuzzers: small valid images of every supported kind (made
// here with OpenCV, libjpeg and giflib) and .pts texts. Usage: make_seeds IMAGE_DIR PTS_DIR

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "image_fixtures.hpp"

namespace {
namespace fs = std::filesystem;
using facetween::test::Bytes;

void put(const fs::path& path, const Bytes& bytes) {
    std::ofstream(path, std::ios::binary)
        .write(reinterpret_cast<const char*>(bytes.data()),
               static_cast<std::streamsize>(bytes.size()));
}
void put_text(const fs::path& path, const std::string& text) {
    std::ofstream(path) << text;
}
}  // namespace

int main(int argc, char** argv) {
    using namespace facetween::test;
    if (argc != 3) {
        std::fprintf(stderr, "usage: make_seeds IMAGE_DIR PTS_DIR\n");
        return 2;
    }
    const fs::path images = argv[1], pts = argv[2];
    fs::create_directories(images);
    fs::create_directories(pts);
    const cv::Mat bgr = quadrant_pattern(12, 8);
    cv::Mat grey, bgra, grey16, bgr16;
    cv::cvtColor(bgr, grey, cv::COLOR_BGR2GRAY);
    cv::cvtColor(bgr, bgra, cv::COLOR_BGR2BGRA);
    bgr.convertTo(bgr16, CV_16U, 257.0);
    grey.convertTo(grey16, CV_16U, 257.0);
    const Bytes jpeg = encode_cv(bgr, ".jpg", {cv::IMWRITE_JPEG_QUALITY, 80});
    put(images / "rgb.jpg", jpeg);
    put(images / "grey.jpg", encode_cv(grey, ".jpg"));
    put(images / "progressive.jpg", encode_cv(bgr, ".jpg", {cv::IMWRITE_JPEG_PROGRESSIVE, 1}));
    put(images / "exif6.jpg", with_exif_orientation(jpeg, 6));
    put(images / "exif8_mm.jpg", with_exif_orientation(jpeg, 8, true));
    put(images / "cmyk.jpg", cmyk_jpeg(8, 8, std::vector<std::uint8_t>(8 * 8 * 4, 100)));
    put(images / "rgb.png", encode_cv(bgr, ".png"));
    put(images / "grey.png", encode_cv(grey, ".png"));
    put(images / "rgba.png", encode_cv(bgra, ".png"));
    put(images / "rgb16.png", encode_cv(bgr16, ".png"));
    put(images / "grey16.png", encode_cv(grey16, ".png"));
    put(images / "rgb.bmp", encode_cv(bgr, ".bmp"));
    put(images / "rgb.tiff", encode_cv(bgr, ".tiff"));
    put(images / "rgb.webp", encode_cv(bgr, ".webp", {cv::IMWRITE_WEBP_QUALITY, 80}));
    put(images / "lossless.webp", encode_cv(bgr, ".webp", {cv::IMWRITE_WEBP_QUALITY, 101}));
    put(images / "anim.gif",
        animated_gif(6, 4, {{255, 0, 0}, {0, 255, 0}, {0, 0, 255}},
                     {std::vector<std::uint8_t>(24, 0), std::vector<std::uint8_t>(24, 2)}));
    put_text(pts / "three.pts", "version: 1\nn_points: 3\n{\n1 1\n10.5 20.25\n-3 4e2\n}\n");
    put_text(pts / "crlf.pts", "version: 1\r\nn_points: 1\r\n{\r\n5 6\r\n}\r\n");
    put_text(pts / "empty.pts", "version: 1\nn_points: 0\n{\n}\n");
    std::string many = "version: 1\nn_points: 68\n{\n";
    for (int i = 0; i < 68; ++i)
        many += std::to_string(100 + i) + ".5 " + std::to_string(200 - i) + "\n";
    put_text(pts / "ibug68.pts", many + "}\n");
    return 0;
}
