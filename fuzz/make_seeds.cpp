// Writes the seed corpora of the fuzzers, all generated here: small valid images of every
// supported kind (OpenCV, libjpeg, giflib), .pts texts, a tiny synthetic eos model and
// blendshapes archive (../shared/models/sfm/FORMAT.md layout), and small landmark-mapping,
// contour and edge-topology texts. Usage: make_seeds OUT_DIR (writes OUT_DIR/<fuzzer>/).

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "facetween/io/files.hpp"
#include "image_fixtures.hpp"
#include "tiny_scene.hpp"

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

/// Little-endian cereal binary encodings (FORMAT.md).
struct Archive {
    Bytes bytes;
    template <typename T>
    void raw(T value) {
        const auto* p = reinterpret_cast<const std::uint8_t*>(&value);
        bytes.insert(bytes.end(), p, p + sizeof(T));
    }
    void matrix(std::int32_t rows, std::int32_t cols, float base) {
        raw(rows);
        raw(cols);
        for (std::int32_t i = 0; i < rows * cols; ++i)
            raw(base + 0.5f * static_cast<float>(i));
    }
    void string(const std::string& s) {
        raw(static_cast<std::uint64_t>(s.size()));
        bytes.insert(bytes.end(), s.begin(), s.end());
    }
};

/// A 4-vertex, 2-triangle model with 2 shape components and no colour model.
Bytes tiny_model() {
    Archive a;
    a.raw(std::uint32_t{1});  // class version
    a.matrix(12, 1, 0.0f);    // mean
    // basis: two orthonormal columns (the loader refuses a basis that is not): entries 0 and
    // 13 are 1, which is (0, 0) and (1, 1) in column-major order
    a.raw(std::int32_t{12});
    a.raw(std::int32_t{2});
    for (std::int32_t i = 0; i < 24; ++i)
        a.raw(i == 0 || i == 13 ? 1.0f : 0.0f);
    a.matrix(2, 1, 1.0f);     // eigenvalues
    a.raw(std::uint64_t{2});  // triangles
    for (const std::int32_t v : {0, 1, 2, 0, 2, 3})
        a.raw(v);
    a.matrix(0, 1, 0.0f);  // colour mean, basis, eigenvalues, triangles: empty
    a.matrix(0, 0, 0.0f);
    a.matrix(0, 1, 0.0f);
    a.raw(std::uint64_t{0});
    a.raw(std::uint64_t{4});  // texture coordinates
    for (const double uv : {0.0, 0.0, 1.0, 0.0, 1.0, 1.0, 0.0, 1.0})
        a.raw(uv);
    return a.bytes;
}

Bytes tiny_blendshapes() {
    Archive a;
    a.raw(std::uint64_t{2});
    a.string("smile");
    a.matrix(12, 1, 0.01f);
    a.string("frown");
    a.matrix(12, 1, -0.01f);
    return a.bytes;
}

/// `jpeg` with an APP1 Exif segment right after SOI that describes a lens (little-endian): IFD0
/// holds orientation 6 and the Exif sub-IFD pointer; the sub-IFD holds FocalLength 4.25 mm,
/// FocalLengthIn35mmFilm 26, the focal plane resolution (7143 pixels per cm) and the picture's
/// size, its RATIONAL values after it.
Bytes with_lens_exif(const Bytes& jpeg) {
    struct Entry {
        std::uint16_t tag, type;
        std::uint32_t value;  // SHORT / LONG value, or a RATIONAL's numerator (denominator 100)
    };
    const Entry exif[] = {{0x920A, 5, 425},    {0xA002, 4, 4032},   {0xA003, 4, 3024},
                          {0xA20E, 5, 714300}, {0xA20F, 5, 714300}, {0xA210, 3, 3},
                          {0xA405, 3, 26}};
    constexpr std::size_t n = sizeof exif / sizeof exif[0];
    constexpr std::size_t exif_ifd = 8 + 2 + 2 * 12 + 4, rationals = exif_ifd + 2 + n * 12 + 4;
    Bytes tiff(rationals + 3 * 8, 0);
    const auto put = [&](std::size_t at, std::uint32_t v, int size) {
        for (int k = 0; k < size; ++k)
            tiff[at + std::size_t(k)] = static_cast<std::uint8_t>(v >> (8 * k));
    };
    const auto entry = [&](std::size_t at, std::uint16_t tag, std::uint16_t type, std::uint32_t v) {
        put(at, tag, 2);
        put(at + 2, type, 2);
        put(at + 4, 1, 4);
        put(at + 8, v, type == 3 ? 2 : 4);
    };
    tiff[0] = tiff[1] = 'I';
    put(2, 42, 2);
    put(4, 8, 4);
    put(8, 2, 2);
    entry(10, 0x0112, 3, 6);
    entry(22, 0x8769, 4, exif_ifd);
    put(exif_ifd, n, 2);
    std::size_t data = rationals;
    for (std::size_t k = 0; k < n; ++k) {
        const Entry& e = exif[k];
        if (e.type == 5) {
            put(data, e.value, 4);
            put(data + 4, 100, 4);
        }
        entry(exif_ifd + 2 + 12 * k, e.tag, e.type,
              e.type == 5 ? static_cast<std::uint32_t>(data) : e.value);
        data += e.type == 5 ? 8 : 0;
    }
    const std::size_t length = 2 + 6 + tiff.size();
    Bytes out(jpeg.size() + 2 + length);
    const auto high = static_cast<std::uint8_t>(length >> 8);
    const auto low = static_cast<std::uint8_t>(length & 0xFF);
    const std::uint8_t head[] = {0xFF, 0xE1, high, low, 'E', 'x', 'i', 'f', 0, 0};
    std::copy(jpeg.begin(), jpeg.begin() + 2, out.begin());
    std::copy(std::begin(head), std::end(head), out.begin() + 2);
    std::copy(tiff.begin(), tiff.end(), out.begin() + 2 + sizeof head);
    std::copy(jpeg.begin() + 2, jpeg.end(), out.begin() + long(2 + sizeof head + tiff.size()));
    return out;
}

Bytes with_selector(std::uint8_t selector, const Bytes& body) {
    Bytes out{selector};
    out.insert(out.end(), body.begin(), body.end());
    return out;
}
Bytes with_selector(std::uint8_t selector, const std::string& body) {
    return with_selector(selector, Bytes(body.begin(), body.end()));
}
}  // namespace

int main(int argc, char** argv) {
    using namespace facetween::test;
    if (argc != 2) {
        std::fprintf(stderr, "usage: make_seeds OUT_DIR\n");
        return 2;
    }
    const fs::path out = argv[1];
    const fs::path images = out / "image", pts = out / "pts", model = out / "model",
                   model_text = out / "model_text", scene = out / "scene";
    for (const fs::path& dir : {images, pts, model, model_text, scene})
        fs::create_directories(dir);
    // The scene fuzzer's first byte picks the file it replaces: each file of a valid scene.
    facetween::io::write_scene(out / "scene-folder", facetween::fuzz::tiny_scene());
    for (std::size_t i = 0; i < facetween::fuzz::scene_files.size(); ++i) {
        const fs::path file = out / "scene-folder" / facetween::fuzz::scene_files[i];
        put(scene / file.filename(),
            with_selector(std::uint8_t(i), facetween::io::read_file(file)));
    }
    fs::remove_all(out / "scene-folder");
    // The model fuzzer's first byte picks the parser: even = model, odd = blendshapes.
    put(model / "model.bin", with_selector(0, tiny_model()));
    put(model / "blendshapes.bin", with_selector(1, tiny_blendshapes()));
    // The text fuzzer's first byte modulo 3 picks the reader: mapping, contours, topology.
    put(model_text / "mapping.txt",
        with_selector(0, std::string("# comment\n[landmark_mappings]\n9 = 33\n18 = 225\n"
                                     "31 = 114\n[contour_landmarks]\nright = [ 1, 2, 3 ]\n"
                                     "left = [ 17, 16, 15 ]\n")));
    put(model_text / "contours.json",
        with_selector(1, std::string("{\"model_contour\": {\"right_contour\": [380, 373, 356],"
                                     " \"left_contour\": [795, 790, 773]}}\n")));
    put(model_text / "topology.json",
        with_selector(2, std::string("{\"edge_topology\": {\"adjacent_faces\": [{\"value0\": 1, "
                                     "\"value1\": 2}, {\"value0\": 0, \"value1\": 3}], "
                                     "\"adjacent_vertices\": [{\"value0\": 1, \"value1\": 2}, "
                                     "{\"value0\": 2, \"value1\": 3}]}}\n")));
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
    put(images / "lens.jpg", with_lens_exif(jpeg));
    put(images / "cmyk.jpg", cmyk_jpeg(8, 8, std::vector<std::uint8_t>(8 * 8 * 4, 100)));
    put(images / "rgb.png", encode_cv(bgr, ".png"));
    put(images / "grey.png", encode_cv(grey, ".png"));
    put(images / "rgba.png", encode_cv(bgra, ".png"));
    put(images / "rgb16.png", encode_cv(bgr16, ".png"));
    put(images / "grey16.png", encode_cv(grey16, ".png"));
    put(images / "rgb.bmp", encode_cv(bgr, ".bmp"));
    // BMPs of the kinds OpenCV's writer does not make: palettes of 1 and 4 bits, both
    // run-length codes, 5-6-5 bit fields, a V5 header with alpha, the core header, top-down.
    const std::vector<std::array<std::uint8_t, 3>> palette = {
        {10, 20, 30}, {200, 100, 50}, {0, 255, 0}, {255, 255, 255}};
    put(images / "pal1.bmp", write_bmp({.width = 9,
                                        .height = 2,
                                        .bits = 1,
                                        .palette = {palette[0], palette[3]},
                                        .pixels = {0xa5, 0x80, 0, 0, 0x5a, 0x00, 0, 0}}));
    put(images / "pal4_core.bmp",
        write_bmp({.width = 3,
                   .height = 1,
                   .bits = 4,
                   .header = 12,
                   .palette = std::vector<std::array<std::uint8_t, 3>>(16, palette[1]),
                   .pixels = {0x12, 0x30, 0, 0}}));
    put(images / "rle8.bmp",
        write_bmp({.width = 6,
                   .height = 3,
                   .bits = 8,
                   .compression = 1,
                   .palette = palette,
                   .pixels = {3, 1, 0, 3, 2, 3, 0, 0, 0, 0, 0, 2, 2, 1, 2, 2, 0, 1}}));
    put(images / "rle4.bmp",
        write_bmp({.width = 6,
                   .height = 3,
                   .bits = 4,
                   .compression = 2,
                   .palette = palette,
                   .pixels = {3, 0x11, 0, 3, 0x23, 0x00, 0, 0, 0, 2, 2, 1, 2, 0x22, 0, 1}}));
    put(images / "565.bmp", write_bmp({.width = 2,
                                       .height = -1,
                                       .bits = 16,
                                       .compression = 3,
                                       .masks = {0xf800, 0x07e0, 0x001f},
                                       .pixels = {0xe0, 0x07, 0x1f, 0x00}}));
    put(images / "v5_alpha.bmp",
        write_bmp({.width = 2,
                   .height = 1,
                   .bits = 32,
                   .compression = 3,
                   .header = 124,
                   .masks = {0x00ff0000, 0x0000ff00, 0x000000ff, 0xff000000},
                   .pixels = {0, 0, 200, 255, 0, 0, 200, 128}}));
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
