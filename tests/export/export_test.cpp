#include <gif_lib.h>
#include <tiny_gltf.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <mutex>
#include <set>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "facetween/core/error.hpp"
#include "facetween/export/gif.hpp"
#include "facetween/export/gltf.hpp"
#include "facetween/export/mesh_sequence.hpp"
#include "facetween/export/mp4.hpp"
#include "facetween/export/png.hpp"
#include "facetween/export/sheet.hpp"
#include "facetween/io/image_io.hpp"
#include "facetween/io/obj.hpp"
#include "facetween/model/morphable_model.hpp"
#include "test_meshes.hpp"
#include "test_support.hpp"

namespace facetween::exporter {
namespace {
namespace fs = std::filesystem;
using test::TempDir;

/// A smooth colour field that moves with `phase`, like a shaded face turning: frame k of an
/// animation is pattern(w, h, k / n).
Image pattern(int width, int height, float phase, int channels = 3) {
    Image image(width, height, channels);
    for (int y = 0; y < height; ++y) {
        for (int x = 0; x < width; ++x) {
            std::uint8_t* p = image.at(x, y);
            const float u = x / float(width), v = y / float(height);
            const float r = std::hypot(u - 0.3f - 0.4f * phase, v - 0.5f);
            p[0] = static_cast<std::uint8_t>(std::clamp(255.0f * (1.0f - r), 0.0f, 255.0f));
            if (channels >= 3) {
                p[1] = static_cast<std::uint8_t>(80 + 120 * v);
                p[2] = static_cast<std::uint8_t>(60 + 100 * u * (1 - phase));
            }
            if (channels == 4)
                p[3] = 255;
        }
    }
    return image;
}

/// A curved n x n grid with uvs (image convention) on [0, 1]^2.
Mesh grid_mesh(int n, float bulge) {
    Mesh mesh;
    mesh.vertices.resize(n * n, 3);
    mesh.uvs.resize(n * n, 2);
    for (int y = 0; y < n; ++y) {
        for (int x = 0; x < n; ++x) {
            const float u = x / float(n - 1), v = y / float(n - 1);
            mesh.vertices.row(y * n + x) << 80 * u - 40, 40 - 80 * v,
                bulge * (1 - (2 * u - 1) * (2 * u - 1)) * (1 - (2 * v - 1) * (2 * v - 1));
            mesh.uvs.row(y * n + x) << u, v;
        }
    }
    mesh.triangles = test::grid_triangles(n);
    return mesh;
}

struct Command {
    int status = -1;
    std::string out;
};

/// Runs a shell command and captures its stdout (stderr too when `merge`).
Command run(const std::string& command, bool merge = false) {
    Command result;
    std::FILE* pipe = ::popen((command + (merge ? " 2>&1" : " 2>/dev/null")).c_str(), "r");
    if (!pipe)
        return result;
    char buffer[4096];
    std::size_t n;
    while ((n = std::fread(buffer, 1, sizeof buffer, pipe)) > 0)
        result.out.append(buffer, n);
    const int status = ::pclose(pipe);
    result.status = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    return result;
}

bool have_program(const std::string& name) {
    return run("command -v " + name).status == 0;
}

#define REQUIRE_PROGRAM(name, why)                                             \
    do {                                                                       \
        if (!have_program(name)) {                                             \
            if (test::in_ci())                                                 \
                FAIL() << name << " is missing under CI=true (" << why << ")"; \
            GTEST_SKIP() << name << " not found (" << why << ")";              \
        }                                                                      \
    } while (0)

std::string quoted(const fs::path& path) {
    return fmt::format("'{}'", path.string());
}

double mean_abs_difference(const std::uint8_t* a, const std::uint8_t* b, std::size_t n) {
    double sum = 0;
    for (std::size_t i = 0; i < n; ++i)
        sum += std::abs(int(a[i]) - int(b[i]));
    return sum / n;
}

// ---- sheet --------------------------------------------------------------------------------

TEST(Sheet, OneLabelledColumnPerTWithFrontAndSideRows) {
    std::vector<Image> front, side;
    std::vector<float> t;
    for (int i = 0; i <= 10; ++i) {
        t.push_back(i / 10.0f);
        front.push_back(Image(64, 80, 3, static_cast<std::uint8_t>(20 * i)));
        side.push_back(Image(48, 80, 4, 0));  // fully transparent: shows the background
    }
    SheetOptions options;
    options.margin = 6;
    const Image sheet = make_sheet({front, side}, t, options);
    ASSERT_EQ(sheet.channels, 3);
    EXPECT_EQ(sheet.width, 6 + 11 * (64 + 6));
    EXPECT_GT(sheet.height, 6 + 80 + 6 + 80 + 6);  // plus the label band
    const int label_band = sheet.height - (6 + 80 + 6 + 80 + 6);
    EXPECT_GT(label_band, 8);
    EXPECT_LT(label_band, 60);

    for (int i = 0; i <= 10; ++i) {
        const int left = 6 + i * 70;
        // The front frame's grey value fills its cell.
        const std::uint8_t* p = sheet.at(left + 32, 6 + label_band + 40);
        EXPECT_EQ(p[0], 20 * i);
        EXPECT_EQ(p[2], 20 * i);
        // The transparent side frame shows the white background.
        const std::uint8_t* q = sheet.at(left + 32, sheet.height - 6 - 40);
        EXPECT_EQ(q[0], 255);
        // The label above the column has ink in it, and none spills into the margin.
        int ink = 0;
        for (int y = 0; y < 6 + label_band - 1; ++y)
            for (int x = left; x < left + 64; ++x)
                ink += sheet.at(x, y)[0] < 128;
        EXPECT_GT(ink, 20) << "column " << i << " has no label";
    }
    TempDir dir;
    io::save_image(dir / "sheet.png", sheet);
}

TEST(Sheet, FrontRowOnlyAndBadInput) {
    const std::vector<float> t = {0.0f, 0.5f, 1.0f};
    const std::vector<Image> front(3, pattern(40, 30, 0.5f));
    const Image sheet = make_sheet({front}, t);
    EXPECT_EQ(sheet.width, 8 + 3 * 48);
    // Scaled cells: 40 x 30 frames at cell height 15 are 20 wide; with the same label size the
    // sheet grows by the side row (15 + margin) and shrinks by 15 in the front row.
    SheetOptions fixed;
    fixed.label_scale = 0.5;
    const Image big = make_sheet({front}, t, fixed);
    SheetOptions half = fixed;
    half.cell_height = 15;
    const Image small =
        make_sheet({front, std::vector<Image>(3, pattern(40, 30, 0.5f, 4))}, t, half);
    EXPECT_EQ(small.width, 8 + 3 * (20 + 8));
    EXPECT_EQ(small.height - big.height, 15 + 8 - 15);
    EXPECT_THROW(make_sheet({front}, {0.0f, 1.0f}), Error);
    EXPECT_THROW(make_sheet({front, std::vector<Image>(2, pattern(40, 30, 0))}, t), Error);
    EXPECT_THROW(make_sheet({}, t), Error);
    EXPECT_THROW(make_sheet({{}}, {}), Error);
    std::vector<Image> bad = front;
    bad[1] = Image();
    EXPECT_THROW(make_sheet({bad}, t), Error);
    // A third row of wider frames (the photo view): the columns widen to it, each row as high as
    // its frames.
    const Image three =
        make_sheet({front, front, std::vector<Image>(3, pattern(60, 30, 0.25f))}, t, fixed);
    EXPECT_EQ(three.width, 8 + 3 * (60 + 8));
    EXPECT_EQ(three.height - big.height, 2 * (30 + 8));
}

TEST(ContactSheet, FramesInRowsOfColumnsWithGapsAndBadInput) {
    std::vector<Image> frames;
    for (int i = 0; i < 5; ++i)
        frames.push_back(Image(40, 30, 3, static_cast<std::uint8_t>(40 * i)));
    const Image sheet = contact_sheet(frames, 3, 15);  // cells of 20 x 15, two rows
    ASSERT_EQ(sheet.channels, 3);
    EXPECT_EQ(sheet.width, 4 + 3 * (20 + 4));
    EXPECT_EQ(sheet.height, 4 + 2 * (15 + 4));
    for (int i = 0; i < 6; ++i) {
        const int left = 4 + (i % 3) * 24, top = 4 + (i / 3) * 19;
        const int inside = i < 5 ? 40 * i : 255;  // the sixth cell is background
        EXPECT_EQ(sheet.at(left, top)[1], inside) << "cell " << i;
        EXPECT_EQ(sheet.at(left + 19, top + 14)[1], inside) << "cell " << i;
        EXPECT_EQ(sheet.at(left - 1, top + 7)[1], 255) << "the gap left of cell " << i;
        EXPECT_EQ(sheet.at(left + 10, top + 15)[1], 255) << "the gap below cell " << i;
    }
    // Fewer frames than columns: one row, as wide as the frames need.
    EXPECT_EQ(contact_sheet({frames[0], frames[1]}, 5, 15).width, 4 + 2 * 24);
    EXPECT_THROW(contact_sheet({}, 3, 15), Error);
    EXPECT_THROW(contact_sheet(frames, 0, 15), Error);
    EXPECT_THROW(contact_sheet(frames, 3, 0), Error);
    std::vector<Image> mixed = frames;
    mixed[2] = Image(20, 30, 3);
    EXPECT_THROW(contact_sheet(mixed, 3, 15), Error);
    mixed[2] = Image(40, 30, 4);
    EXPECT_THROW(contact_sheet(mixed, 3, 15), Error);
}

// ---- PNG ----------------------------------------------------------------------------------

TEST(Png, FastPngDecodesToTheSamePixels) {
    TempDir dir;
    for (int channels : {1, 3, 4}) {
        const Image image = pattern(37, 23, 0.4f, channels);
        const fs::path path = dir / ("p" + std::to_string(channels) + ".png");
        write_png(path, image);
        const std::vector<std::uint8_t> bytes = encode_png(image);
        ASSERT_GT(bytes.size(), 8u);
        EXPECT_EQ(bytes[1], 'P');
        const Image back = io::load_image(path);  // decoded as RGB
        ASSERT_EQ(back.width, 37);
        ASSERT_EQ(back.height, 23);
        for (int y = 0; y < 23; ++y)
            for (int x = 0; x < 37; ++x)
                for (int c = 0; c < 3; ++c)
                    ASSERT_EQ(back.at(x, y)[c], image.at(x, y)[channels == 1 ? 0 : c]);
    }
    EXPECT_THROW(encode_png(Image()), Error);
    EXPECT_THROW(write_png(dir / "missing" / "x.png", pattern(4, 4, 0)), Error);
}

// ---- MP4 ----------------------------------------------------------------------------------

TEST(Mp4, FfprobeSeesH264Yuv420pAndEveryFrame) {
    REQUIRE_PROGRAM("ffprobe", "FFmpeg's command-line tools check the video");
    TempDir dir;
    const fs::path path = dir / "morph.mp4";
    const int frames = 60;
    {
        Mp4Writer writer(path, 128, 96, 30);
        for (int k = 0; k < frames; ++k)
            writer.add(pattern(128, 96, k / float(frames - 1)));
        EXPECT_FALSE(fs::exists(path));  // nothing at the target before finish()
        writer.finish();
        EXPECT_EQ(writer.frame_count(), frames);
    }
    ASSERT_TRUE(fs::exists(path));
    const Command probe =
        run("ffprobe -v error -select_streams v:0 -count_frames -show_entries "
            "stream=codec_name,pix_fmt,nb_read_frames,width,height,r_frame_rate "
            "-of json " +
            quoted(path));
    ASSERT_EQ(probe.status, 0) << probe.out;
    const auto json = nlohmann::json::parse(probe.out);
    const auto& stream = json.at("streams").at(0);
    EXPECT_EQ(stream.at("codec_name"), "h264");
    EXPECT_EQ(stream.at("pix_fmt"), "yuv420p");
    EXPECT_EQ(stream.at("nb_read_frames"), std::to_string(frames));
    EXPECT_EQ(stream.at("width"), 128);
    EXPECT_EQ(stream.at("height"), 96);
    EXPECT_EQ(stream.at("r_frame_rate"), "30/1");
    // Only the video and its temporary file's rename: nothing else beside it.
    EXPECT_EQ(std::distance(fs::directory_iterator(dir.path()), fs::directory_iterator()), 1);

    // The decoded middle frame matches what was encoded.
    REQUIRE_PROGRAM("ffmpeg", "decodes a frame back");
    const Command raw = run("ffmpeg -v error -i " + quoted(path) +
                            " -vf 'select=eq(n\\,30)' -frames:v 1 -f rawvideo -pix_fmt rgb24 -");
    ASSERT_EQ(raw.out.size(), 128u * 96 * 3);
    const Image expected = pattern(128, 96, 30 / float(frames - 1));
    EXPECT_LT(mean_abs_difference(reinterpret_cast<const std::uint8_t*>(raw.out.data()),
                                  expected.pixels.data(), expected.pixels.size()),
              4.0);
}

TEST(Mp4, OddSizeIsPaddedToEven) {
    REQUIRE_PROGRAM("ffprobe", "FFmpeg's command-line tools check the video");
    TempDir dir;
    Mp4Writer writer(dir / "odd.mp4", 65, 49, 24);
    for (int k = 0; k < 5; ++k)
        writer.add(pattern(65, 49, k / 4.0f, 4));
    writer.finish();
    const Command probe =
        run("ffprobe -v error -select_streams v:0 -count_frames -show_entries "
            "stream=nb_read_frames,width,height -of json " +
            quoted(dir / "odd.mp4"));
    const auto stream = nlohmann::json::parse(probe.out).at("streams").at(0);
    EXPECT_EQ(stream.at("width"), 66);
    EXPECT_EQ(stream.at("height"), 50);
    EXPECT_EQ(stream.at("nb_read_frames"), "5");
}

TEST(Mp4, UnfinishedWriterLeavesNothingAndBadCallsThrow) {
    TempDir dir;
    {
        Mp4Writer writer(dir / "gone.mp4", 64, 64, 30);
        writer.add(pattern(64, 64, 0));
        EXPECT_THROW(writer.add(pattern(32, 64, 0)), Error);
    }
    EXPECT_EQ(std::distance(fs::directory_iterator(dir.path()), fs::directory_iterator()), 0);
    EXPECT_THROW(Mp4Writer(dir / "x.mp4", 0, 64, 30), Error);
    EXPECT_THROW(Mp4Writer(dir / "x.mp4", 64, 64, 0), Error);
    try {
        Mp4Writer writer(dir / "missing" / "folder" / "x.mp4", 64, 64, 30);
        FAIL() << "expected Error(output)";
    } catch (const Error& e) {
        EXPECT_EQ(e.kind(), ErrorKind::output);
        EXPECT_NE(std::string(e.what()).find("x.mp4"), std::string::npos) << e.what();
    }
    Mp4Writer empty(dir / "empty.mp4", 64, 64, 30);
    EXPECT_THROW(empty.finish(), Error);
}

// ---- GIF ----------------------------------------------------------------------------------

/// Whether the GIF's first extension blocks hold NETSCAPE2.0 with loop count `loops`.
bool has_loop_extension(const GifFileType* gif, int loops) {
    for (int i = 0; i < gif->ImageCount; ++i) {
        const SavedImage& image = gif->SavedImages[i];
        for (int k = 0; k + 1 < image.ExtensionBlockCount; ++k) {
            const ExtensionBlock& block = image.ExtensionBlocks[k];
            if (block.Function == APPLICATION_EXT_FUNC_CODE && block.ByteCount == 11 &&
                std::memcmp(block.Bytes, "NETSCAPE2.0", 11) == 0) {
                const ExtensionBlock& data = image.ExtensionBlocks[k + 1];
                return data.ByteCount == 3 && data.Bytes[0] == 1 &&
                       (data.Bytes[1] | (data.Bytes[2] << 8)) == loops;
            }
        }
    }
    return false;
}

/// A GIF decoded by giflib as a viewer shows it: every frame composited over the ones before
/// (each image a rectangle of the screen, its transparent index leaving the pixel as it was;
/// the encoder's frames all use disposal 1, "do not dispose", which the decoder checks).
struct DecodedGif {
    int width = 0, height = 0;
    std::vector<std::vector<std::uint8_t>> frames;  // RGB, width x height x 3 each
    std::vector<GifImageDesc> images;
    std::vector<GraphicsControlBlock> controls;
    int colour_table_size = 0;
    bool loops_forever = false;
};

DecodedGif decode_gif(const fs::path& path) {
    DecodedGif out;
    int error = 0;
    GifFileType* gif = DGifOpenFileName(path.c_str(), &error);
    if (!gif)
        throw std::runtime_error(GifErrorString(error));
    if (DGifSlurp(gif) != GIF_OK) {
        DGifCloseFile(gif, &error);
        throw std::runtime_error("DGifSlurp failed");
    }
    out.width = gif->SWidth;
    out.height = gif->SHeight;
    out.colour_table_size = gif->SColorMap ? gif->SColorMap->ColorCount : 0;
    out.loops_forever = has_loop_extension(gif, 0);
    std::vector<std::uint8_t> canvas(static_cast<std::size_t>(out.width) * out.height * 3, 0);
    for (int f = 0; f < gif->ImageCount; ++f) {
        const SavedImage& image = gif->SavedImages[f];
        GraphicsControlBlock control{};
        control.TransparentColor = NO_TRANSPARENT_COLOR;
        DGifSavedExtensionToGCB(gif, f, &control);
        const GifImageDesc& d = image.ImageDesc;
        const ColorMapObject* map = d.ColorMap ? d.ColorMap : gif->SColorMap;
        for (int y = 0; y < d.Height; ++y) {
            for (int x = 0; x < d.Width; ++x) {
                const int index = image.RasterBits[y * d.Width + x];
                if (index == control.TransparentColor)
                    continue;
                const GifColorType c = map->Colors[index];
                std::uint8_t* p = &canvas[((d.Top + y) * out.width + d.Left + x) * 3];
                p[0] = c.Red;
                p[1] = c.Green;
                p[2] = c.Blue;
            }
        }
        out.frames.push_back(canvas);
        out.images.push_back(d);
        out.controls.push_back(control);
    }
    DGifCloseFile(gif, &error);
    return out;
}

/// PSNR in dB of `decoded` against `source` (99 when equal).
double psnr(const std::vector<std::uint8_t>& decoded, const Image& source) {
    double squared = 0;
    for (std::size_t i = 0; i < decoded.size(); ++i) {
        const double e = double(decoded[i]) - source.pixels[i];
        squared += e * e;
    }
    return squared == 0 ? 99.0 : 10 * std::log10(255.0 * 255.0 * decoded.size() / squared);
}

void write_gif(const fs::path& path, const std::vector<Image>& frames, int fps = 30,
               const GifOptions& options = {}) {
    GifWriter writer(path, frames[0].width, frames[0].height, fps, true, options);
    for (const Image& frame : frames)
        writer.add(frame);
    writer.finish();
}

TEST(Gif, ReadsBackWithFramesLoopSizeAndColours) {
    TempDir dir;
    const fs::path path = dir / "morph.gif";
    const int frames = 24, width = 96, height = 72;
    std::vector<Image> source;
    for (int k = 0; k < frames; ++k)
        source.push_back(pattern(width, height, k / float(frames - 1)));
    source.push_back(source.back());  // an unchanged frame is kept too
    write_gif(path, source);
    const DecodedGif gif = decode_gif(path);
    EXPECT_EQ(gif.width, width);
    EXPECT_EQ(gif.height, height);
    ASSERT_EQ(gif.frames.size(), source.size());
    EXPECT_TRUE(gif.loops_forever);
    EXPECT_EQ(gif.colour_table_size, 256);
    int total_delay = 0;
    double worst_psnr = 99, worst_difference = 0;
    for (std::size_t f = 0; f < source.size(); ++f) {
        total_delay += gif.controls[f].DelayTime;
        EXPECT_EQ(gif.controls[f].DisposalMode, DISPOSE_DO_NOT);
        // The first frame is whole and opaque, the others transparent where unchanged.
        EXPECT_EQ(gif.controls[f].TransparentColor, f == 0 ? NO_TRANSPARENT_COLOR : 255);
        worst_psnr = std::min(worst_psnr, psnr(gif.frames[f], source[f]));
        worst_difference = std::max(
            worst_difference, mean_abs_difference(gif.frames[f].data(), source[f].pixels.data(),
                                                  gif.frames[f].size()));
    }
    EXPECT_EQ(gif.images[0].Width, width);
    EXPECT_EQ(gif.images[0].Height, height);
    // 255 colours for a field that spans much of the RGB cube, and an 8 x 8 ordered dither of
    // 12 levels: a few levels on average.
    EXPECT_GT(worst_psnr, 32.0);
    EXPECT_LT(worst_difference, 5.0);
    EXPECT_NEAR(total_delay, (frames + 1) * 100 / 30, 1);
}

TEST(Gif, WithoutDitherTheDecodedFramesAreTheNearestColours) {
    TempDir dir;
    std::vector<Image> source;
    for (int k = 0; k < 8; ++k)
        source.push_back(pattern(64, 48, k / 7.0f));
    GifOptions options;
    options.dither = false;
    write_gif(dir / "plain.gif", source, 30, options);
    const DecodedGif gif = decode_gif(dir / "plain.gif");
    ASSERT_EQ(gif.frames.size(), source.size());
    for (std::size_t f = 0; f < source.size(); ++f)
        EXPECT_GT(psnr(gif.frames[f], source[f]), 34.0) << "frame " << f;
}

TEST(Gif, AnUnchangedFrameIsOneTransparentPixelAndDecodesEqual) {
    TempDir dir;
    const Image a = pattern(80, 60, 0.2f);
    Image b = a;  // a with a square of another picture
    const Image other = pattern(80, 60, 0.9f);
    for (int y = 20; y < 40; ++y)
        for (int x = 30; x < 55; ++x)
            std::copy_n(other.at(x, y), 3, b.at(x, y));
    // b twice, then back to a: the third frame changes nothing, the fourth what b changed.
    write_gif(dir / "same.gif", {a, b, b, a});
    const DecodedGif gif = decode_gif(dir / "same.gif");
    ASSERT_EQ(gif.frames.size(), 4u);
    EXPECT_EQ(gif.frames[2], gif.frames[1]);
    const GifImageDesc& unchanged = gif.images[2];
    EXPECT_EQ(unchanged.Width * unchanged.Height, 1);
    // The same picture maps to the same indices (the dither is keyed to the position), so
    // coming back to a shows exactly what the first frame showed.
    EXPECT_EQ(gif.frames[3], gif.frames[0]);
    // Only the changed rectangle is stored, within the square.
    const GifImageDesc& square = gif.images[1];
    EXPECT_GE(square.Left, 30);
    EXPECT_GE(square.Top, 20);
    EXPECT_LE(square.Left + square.Width, 55);
    EXPECT_LE(square.Top + square.Height, 40);
    EXPECT_GT(square.Width * square.Height, 0);
    EXPECT_GT(psnr(gif.frames[1], b), 32.0);
}

TEST(Gif, FrameChangingInOnePixelStoresThatPixel) {
    TempDir dir;
    Image a(40, 30, 3, 128), b = a;
    b.at(17, 11)[0] = 250;  // far enough to reach another palette entry
    write_gif(dir / "pixel.gif", {a, b});
    const DecodedGif gif = decode_gif(dir / "pixel.gif");
    ASSERT_EQ(gif.frames.size(), 2u);
    const GifImageDesc& d = gif.images[1];
    EXPECT_EQ(d.Left, 17);
    EXPECT_EQ(d.Top, 11);
    EXPECT_EQ(d.Width, 1);
    EXPECT_EQ(d.Height, 1);
    EXPECT_EQ(gif.frames[0], std::vector<std::uint8_t>(a.pixels.begin(), a.pixels.end()));
    EXPECT_EQ(gif.frames[1], std::vector<std::uint8_t>(b.pixels.begin(), b.pixels.end()));
}

TEST(Gif, PaletteEdgeCases) {
    TempDir dir;
    // One colour: a table of 2 entries (the colour and the transparent one), decoded exactly.
    {
        const Image grey(33, 17, 3, 77);
        write_gif(dir / "one.gif", {grey, grey, grey});
        const DecodedGif gif = decode_gif(dir / "one.gif");
        ASSERT_EQ(gif.frames.size(), 3u);
        EXPECT_EQ(gif.colour_table_size, 2);
        for (const auto& frame : gif.frames)
            EXPECT_EQ(frame, std::vector<std::uint8_t>(grey.pixels.begin(), grey.pixels.end()));
    }
    // 1 x 1 frames, a new colour each.
    {
        std::vector<Image> source;
        for (int k = 0; k < 5; ++k)
            source.push_back(Image(1, 1, 3, static_cast<std::uint8_t>(40 * k)));
        write_gif(dir / "tiny.gif", source);
        const DecodedGif gif = decode_gif(dir / "tiny.gif");
        ASSERT_EQ(gif.frames.size(), 5u);
        for (int k = 0; k < 5; ++k)
            EXPECT_EQ(gif.frames[k], std::vector<std::uint8_t>(3, std::uint8_t(40 * k)));
    }
    // Far more than 256 colours (every 6-bit r and g with two b): 255 of them, dithered.
    {
        Image many(256, 128, 3);
        for (int y = 0; y < 128; ++y)
            for (int x = 0; x < 256; ++x) {
                std::uint8_t* p = many.at(x, y);
                p[0] = static_cast<std::uint8_t>(x);
                p[1] = static_cast<std::uint8_t>(2 * y);
                p[2] = static_cast<std::uint8_t>((x + y) % 2 ? 40 : 200);
            }
        write_gif(dir / "many.gif", {many, pattern(256, 128, 0.5f)});
        const DecodedGif gif = decode_gif(dir / "many.gif");
        ASSERT_EQ(gif.frames.size(), 2u);
        EXPECT_EQ(gif.colour_table_size, 256);
        EXPECT_GT(psnr(gif.frames[0], many), 24.0);
        EXPECT_GT(psnr(gif.frames[1], pattern(256, 128, 0.5f)), 30.0);
    }
}

TEST(Gif, GreyAndRgbaFramesEncodeAsTheirRgb) {
    TempDir dir;
    std::vector<Image> rgb, rgba, grey;
    for (int k = 0; k < 3; ++k) {
        rgba.push_back(pattern(50, 40, k / 2.0f, 4));
        grey.push_back(pattern(50, 40, k / 2.0f, 1));
        Image r(50, 40, 3), g(50, 40, 3);
        for (int i = 0; i < 50 * 40; ++i) {
            std::copy_n(&rgba.back().pixels[4 * i], 3, &r.pixels[3 * i]);
            std::fill_n(&g.pixels[3 * i], 3, grey.back().pixels[i]);
        }
        rgb.push_back(r);
        rgb.push_back(g);
    }
    write_gif(dir / "rgba.gif", rgba);
    write_gif(dir / "grey.gif", grey);
    std::vector<Image> rgb_of_rgba, rgb_of_grey;
    for (int k = 0; k < 3; ++k) {
        rgb_of_rgba.push_back(rgb[2 * k]);
        rgb_of_grey.push_back(rgb[2 * k + 1]);
    }
    write_gif(dir / "rgb_a.gif", rgb_of_rgba);
    write_gif(dir / "rgb_g.gif", rgb_of_grey);
    EXPECT_EQ(decode_gif(dir / "rgba.gif").frames, decode_gif(dir / "rgb_a.gif").frames);
    EXPECT_EQ(decode_gif(dir / "grey.gif").frames, decode_gif(dir / "rgb_g.gif").frames);
}

TEST(Gif, FfmpegDecodesEveryFrameWithItsDuration) {
    REQUIRE_PROGRAM("ffprobe", "FFmpeg's command-line tools read the GIF as a player would");
    TempDir dir;
    const fs::path path = dir / "morph.gif";
    std::vector<Image> source;
    for (int k = 0; k < 30; ++k)
        source.push_back(pattern(160, 120, k / 29.0f));
    write_gif(path, source);
    const Command probe =
        run("ffprobe -v error -select_streams v:0 -count_frames -show_entries "
            "stream=codec_name,nb_read_frames,width,height:format=duration -of json " +
            quoted(path));
    ASSERT_EQ(probe.status, 0) << probe.out;
    const auto json = nlohmann::json::parse(probe.out);
    const auto& stream = json.at("streams").at(0);
    EXPECT_EQ(stream.at("codec_name"), "gif");
    EXPECT_EQ(stream.at("nb_read_frames"), "30");
    EXPECT_EQ(stream.at("width"), 160);
    EXPECT_EQ(stream.at("height"), 120);
    EXPECT_NEAR(std::stod(json.at("format").at("duration").get<std::string>()), 1.0, 0.011);
    // FFmpeg's decoder composites the frames as giflib's does here.
    REQUIRE_PROGRAM("ffmpeg", "decodes the frames");
    const Command raw = run("ffmpeg -v error -i " + quoted(path) + " -f rawvideo -pix_fmt rgb24 -");
    const DecodedGif gif = decode_gif(path);
    ASSERT_EQ(raw.out.size(), 30u * 160 * 120 * 3);
    for (int f = 0; f < 30; ++f)
        EXPECT_EQ(0, std::memcmp(raw.out.data() + f * 160 * 120 * 3, gif.frames[f].data(),
                                 gif.frames[f].size()))
            << "frame " << f;
}

TEST(Gif, NoLoopExtensionWhenAskedAndErrors) {
    TempDir dir;
    {
        GifWriter writer(dir / "once.gif", 16, 16, 10, false);
        writer.add(pattern(16, 16, 0, 1));
        writer.finish();
    }
    int error = 0;
    GifFileType* gif = DGifOpenFileName((dir / "once.gif").c_str(), &error);
    ASSERT_NE(gif, nullptr);
    ASSERT_EQ(DGifSlurp(gif), GIF_OK);
    EXPECT_EQ(gif->ImageCount, 1);
    EXPECT_FALSE(has_loop_extension(gif, 0));
    DGifCloseFile(gif, &error);

    EXPECT_THROW(GifWriter(dir / "x.gif", 16, 0, 10), Error);
    GifWriter writer(dir / "x.gif", 16, 16, 10);
    EXPECT_THROW(writer.add(pattern(8, 16, 0)), Error);
    EXPECT_THROW(writer.finish(), Error);  // no frame
    GifOptions bad;
    bad.dither_amplitude = -1;
    EXPECT_THROW(GifWriter(dir / "x.gif", 16, 16, 10, true, bad), Error);
    bad = {};
    bad.palette_sample_pixels = 0;
    EXPECT_THROW(bad.validate(), Error);
    bad = {};
    bad.palette_refine_steps = 101;
    try {
        bad.validate();
        FAIL() << "expected Error(usage)";
    } catch (const Error& e) {
        EXPECT_EQ(e.kind(), ErrorKind::usage);
        EXPECT_NE(std::string(e.what()).find("palette_refine_steps"), std::string::npos);
    }
    GifWriter unwritable(dir / "missing" / "x.gif", 16, 16, 10);
    unwritable.add(pattern(16, 16, 0));
    try {
        unwritable.finish();
        FAIL() << "expected Error(output)";
    } catch (const Error& e) {
        EXPECT_EQ(e.kind(), ErrorKind::output);
        EXPECT_NE(std::string(e.what()).find("x.gif"), std::string::npos);
    }
}

// ---- GLB ----------------------------------------------------------------------------------

GlbInput synthetic_glb() {
    GlbInput input;
    input.a = grid_mesh(17, 10);
    input.b_vertices = grid_mesh(17, -6).vertices;
    input.texture = pattern(64, 64, 0.3f);
    return input;
}

/// The validator's report on `path`; skips (fails under CI=true) when node or the validator
/// package is missing.
nlohmann::json validate(const fs::path& path) {
    const Command result = run("node " + quoted(FACETWEEN_VALIDATOR) + " " + quoted(path));
    if (result.status != 0 && result.status != 1) {
        ADD_FAILURE() << "validator did not run: " << result.out;
        return {};
    }
    return nlohmann::json::parse(result.out);
}

#define REQUIRE_VALIDATOR()                                                                  \
    do {                                                                                     \
        REQUIRE_PROGRAM("node", "runs the Khronos glTF validator");                          \
        const fs::path package =                                                             \
            fs::path(FACETWEEN_VALIDATOR).parent_path() / "node_modules" / "gltf-validator"; \
        FACETWEEN_REQUIRE_DATA(package);                                                     \
    } while (0)

TEST(Glb, PassesTheKhronosValidator) {
    REQUIRE_VALIDATOR();
    TempDir dir;
    const GlbInput input = synthetic_glb();
    write_glb(dir / "morph.glb", input);
    const nlohmann::json report = validate(dir / "morph.glb");
    ASSERT_TRUE(report.contains("issues")) << report.dump(2);
    EXPECT_EQ(report["issues"]["numErrors"], 0) << report["issues"].dump(2);
    EXPECT_EQ(report["issues"]["numWarnings"], 0) << report["issues"].dump(2);
    const auto& info = report["info"];
    EXPECT_EQ(info["animationCount"], 1);
    EXPECT_EQ(info["hasMorphTargets"], true) << info.dump(2);
    EXPECT_EQ(info["totalVertexCount"], input.a.vertex_count());
    EXPECT_EQ(info["totalTriangleCount"], input.a.triangle_count());
}

TEST(Glb, WithoutTextureAndWithGivenNormalsStillValid) {
    REQUIRE_VALIDATOR();
    TempDir dir;
    GlbInput input = synthetic_glb();
    input.texture = Image();
    input.a.normals = MatrixX3f::Constant(input.a.vertex_count(), 3, 2.0f);  // renormalised
    input.b_normals = MatrixX3f::Constant(input.a.vertex_count(), 3, -1.0f);
    write_glb(dir / "plain.glb", input);
    const nlohmann::json report = validate(dir / "plain.glb");
    EXPECT_EQ(report["issues"]["numErrors"], 0) << report["issues"].dump(2);
}

TEST(Glb, LoadsBackWithMorphTargetAnimationAndTexture) {
    TempDir dir;
    const GlbInput input = synthetic_glb();
    write_glb(dir / "morph.glb", input);
    tinygltf::Model model;
    tinygltf::TinyGLTF loader;
    std::string error, warning;
    ASSERT_TRUE(loader.LoadBinaryFromFile(&model, &error, &warning, (dir / "morph.glb").string()))
        << error;
    ASSERT_EQ(model.meshes.size(), 1u);
    const tinygltf::Primitive& primitive = model.meshes[0].primitives.at(0);
    ASSERT_EQ(primitive.targets.size(), 1u);
    EXPECT_EQ(model.meshes[0].weights, std::vector<double>{0.0});
    ASSERT_EQ(model.animations.size(), 1u);
    EXPECT_EQ(model.animations[0].channels.at(0).target_path, "weights");
    ASSERT_EQ(model.images.size(), 1u);
    EXPECT_EQ(model.images[0].mimeType, "image/png");

    // POSITION + weight 1 * target delta = mesh B.
    const auto read_vec3 = [&](int accessor_index, Eigen::Index row) {
        const tinygltf::Accessor& accessor = model.accessors[accessor_index];
        const tinygltf::BufferView& view = model.bufferViews[accessor.bufferView];
        const auto* data = reinterpret_cast<const float*>(model.buffers[view.buffer].data.data() +
                                                          view.byteOffset + accessor.byteOffset);
        return Eigen::Vector3f(data[row * 3], data[row * 3 + 1], data[row * 3 + 2]);
    };
    for (Eigen::Index v : {Eigen::Index(0), Eigen::Index(140), input.a.vertex_count() - 1}) {
        const Eigen::Vector3f b = read_vec3(primitive.attributes.at("POSITION"), v) +
                                  read_vec3(primitive.targets[0].at("POSITION"), v);
        EXPECT_LT((b - input.b_vertices.row(v).transpose()).norm(), 1e-4f);
    }
}

TEST(Glb, InconsistentInputIsRefused) {
    TempDir dir;
    GlbInput input = synthetic_glb();
    input.b_vertices.conservativeResize(10, 3);
    EXPECT_THROW(write_glb(dir / "x.glb", input), Error);
    input = synthetic_glb();
    input.a.vertices(3, 1) = std::nanf("");
    EXPECT_THROW(write_glb(dir / "x.glb", input), Error);
    input = synthetic_glb();
    input.duration_s = 0;
    EXPECT_THROW(write_glb(dir / "x.glb", input), Error);
    try {
        write_glb(dir / "missing" / "x.glb", synthetic_glb());
        FAIL() << "expected Error(output)";
    } catch (const Error& e) {
        EXPECT_EQ(e.kind(), ErrorKind::output);
    }
}

TEST(Glb, SfmReferenceMeshPassesTheValidator) {
    const fs::path obj = test::model_dir() / "sfm_reference.obj";
    FACETWEEN_REQUIRE_DATA(obj);
    REQUIRE_VALIDATOR();
    GlbInput input;
    input.a = io::read_obj(obj);
    // Planar uvs from x / y, like a frontal texture.
    const Eigen::RowVector3f lo = input.a.vertices.colwise().minCoeff(),
                             hi = input.a.vertices.colwise().maxCoeff();
    input.a.uvs.resize(input.a.vertex_count(), 2);
    for (Eigen::Index v = 0; v < input.a.vertex_count(); ++v)
        input.a.uvs.row(v) << (input.a.vertices(v, 0) - lo.x()) / (hi.x() - lo.x()),
            (hi.y() - input.a.vertices(v, 1)) / (hi.y() - lo.y());
    input.b_vertices = input.a.vertices;
    input.b_vertices.col(2) *= 1.1f;
    input.texture = pattern(128, 128, 0.5f);
    TempDir dir;
    write_glb(dir / "sfm.glb", input);
    const nlohmann::json report = validate(dir / "sfm.glb");
    EXPECT_EQ(report["issues"]["numErrors"], 0) << report["issues"].dump(2);
    EXPECT_EQ(report["info"]["totalVertexCount"], 845);
}

/// The SFM mean face (A) and a smiling, surprised variant (B), 3448 vertices with the model's uvs.
struct SfmPair {
    Mesh a;
    MatrixX3f b;
};
SfmPair sfm_pair() {
    const fs::path dir = test::model_dir();
    model::MorphableModel m = model::load_morphable_model(dir / "sfm_shape_3448.bin");
    m.blendshapes = model::load_blendshapes(dir / "expression_blendshapes_3448.bin").deformations;
    SfmPair pair;
    pair.a = m.instance({}, {});
    Eigen::VectorXf psi = Eigen::VectorXf::Zero(m.blendshapes.cols());
    psi.head(std::min<Eigen::Index>(psi.size(), 3)).setConstant(0.7f);
    pair.b = m.instance({}, psi).vertices;
    return pair;
}

TEST(Glb, SfmModelFaceWithItsUvsPassesTheValidator) {
    FACETWEEN_REQUIRE_DATA(test::model_dir() / "sfm_shape_3448.bin");
    REQUIRE_VALIDATOR();
    const SfmPair pair = sfm_pair();
    ASSERT_EQ(pair.a.vertex_count(), 3448);
    GlbInput input;
    input.a = pair.a;
    input.b_vertices = pair.b;
    input.texture = pattern(256, 256, 0.2f);
    TempDir dir;
    write_glb(dir / "sfm.glb", input);
    const nlohmann::json report = validate(dir / "sfm.glb");
    EXPECT_EQ(report["issues"]["numErrors"], 0) << report["issues"].dump(2);
    EXPECT_EQ(report["issues"]["numWarnings"], 0) << report["issues"].dump(2);
    EXPECT_EQ(report["info"]["totalVertexCount"], 3448);
}

// ---- OBJ sequence -------------------------------------------------------------------------

/// Eleven key frames t = 0, 0.1, ..., 1 between two bulging grids, a texture each.
struct ElevenKeyFrames {
    Mesh a = grid_mesh(9, 10);
    MatrixX3f b = grid_mesh(9, -10).vertices;
    std::vector<float> t;
    std::vector<Image> textures;
    ElevenKeyFrames() {
        for (int i = 0; i <= 10; ++i) {
            t.push_back(i / 10.0f);
            textures.push_back(pattern(32, 32, i / 10.0f));
        }
    }
};

TEST(MeshSequence, ElevenKeyFramesReloadInterpolated) {
    TempDir dir;
    const ElevenKeyFrames keys;
    const Mesh& a = keys.a;
    const MatrixX3f& b = keys.b;
    const std::vector<float>& t = keys.t;
    const std::vector<Image>& textures = keys.textures;
    write_mesh_sequence(dir.path(), a, b, t, textures);
    for (int i = 0; i <= 10; ++i) {
        const std::string stem = fmt::format("t{:.1f}", i / 10.0f);
        const fs::path obj = dir / "meshes" / (stem + ".obj");
        ASSERT_TRUE(fs::exists(obj)) << obj;
        const Mesh mesh = io::read_obj(obj);
        ASSERT_EQ(mesh.vertex_count(), a.vertex_count());
        EXPECT_EQ(mesh.triangles, a.triangles);
        EXPECT_LT((mesh.uvs - a.uvs).cwiseAbs().maxCoeff(), 1e-6f);
        const MatrixX3f expected = (1 - t[i]) * a.vertices + t[i] * b;
        EXPECT_LT((mesh.vertices - expected).cwiseAbs().maxCoeff(), 1e-4f);
        ASSERT_EQ(mesh.normals.rows(), a.vertex_count());
        // Normals follow the surface: the bulge's centre faces +z at t = 0 and t = 1 (no
        // flattening there: it bulges the other way), and all are unit length.
        EXPECT_LT((mesh.normals.rowwise().norm().array() - 1.0f).abs().maxCoeff(), 1e-4f);
        EXPECT_GT(mesh.normals(40, 2), 0.99f);
        const std::string mtl = test::read_bytes(dir / "meshes" / (stem + ".mtl"));
        EXPECT_NE(mtl.find("map_Kd textures/" + stem + ".png"), std::string::npos) << mtl;
        const Image texture = io::load_image(dir / "meshes" / "textures" / (stem + ".png"));
        EXPECT_EQ(texture.pixels, textures[i].pixels);
    }
}

// The textures made as they are written give the same files as the textures given, each made
// once, from two threads, no more than two at a time.
TEST(MeshSequence, TexturesMadeAsWrittenMatchTheGivenOnes) {
    const ElevenKeyFrames keys;
    const Mesh& a = keys.a;
    const MatrixX3f& b = keys.b;
    const std::vector<float>& t = keys.t;
    TempDir given, made;
    write_mesh_sequence(given.path(), a, b, t, keys.textures);
    std::mutex mutex;
    std::vector<int> calls(t.size());
    std::set<std::thread::id> threads;
    write_mesh_sequence_from(made.path(), a, b, t, [&](std::size_t i, Image& out) {
        out = pattern(32, 32, t[i]);
        const std::lock_guard lock(mutex);
        ++calls[i];
        threads.insert(std::this_thread::get_id());
    });
    EXPECT_EQ(calls, std::vector<int>(t.size(), 1));
    EXPECT_EQ(threads.size(), 2u);
    for (const auto& entry : fs::recursive_directory_iterator(given / "meshes")) {
        if (!entry.is_regular_file())
            continue;
        const fs::path relative = fs::relative(entry.path(), given.path());
        EXPECT_EQ(test::read_bytes(entry.path()), test::read_bytes(made / relative)) << relative;
    }
    EXPECT_THROW(write_mesh_sequence_from(made.path(), a, b, {0.0f, 2.0f},
                                          [](std::size_t, Image& out) { out = pattern(8, 8, 0); }),
                 Error);
}

TEST(MeshSequence, SfmKeyFramesReloadWithTheModelsVertexCount) {
    FACETWEEN_REQUIRE_DATA(test::model_dir() / "sfm_shape_3448.bin");
    const SfmPair pair = sfm_pair();
    TempDir dir;
    const std::vector<float> t = {0.0f, 0.5f, 1.0f};
    write_mesh_sequence(dir.path(), pair.a, pair.b, t,
                        {pattern(64, 64, 0), pattern(64, 64, 0.5f), pattern(64, 64, 1)});
    for (std::size_t i = 0; i < t.size(); ++i) {
        const Mesh mesh = io::read_obj(dir / "meshes" / (key_frame_stem(t[i], t) + ".obj"));
        EXPECT_EQ(mesh.vertex_count(), 3448);
        EXPECT_EQ(mesh.triangles, pair.a.triangles);
        EXPECT_LT((mesh.uvs - pair.a.uvs).cwiseAbs().maxCoeff(), 1e-6f);
        EXPECT_LT(
            (mesh.vertices - ((1 - t[i]) * pair.a.vertices + t[i] * pair.b)).cwiseAbs().maxCoeff(),
            1e-3f);
    }
}

TEST(MeshSequence, SharedTextureNamesAndErrors) {
    TempDir dir;
    const Mesh a = grid_mesh(5, 3);
    write_mesh_sequence(dir.path(), a, a.vertices, {0.0f, 0.05f, 0.1f}, {pattern(8, 8, 0)});
    EXPECT_TRUE(fs::exists(dir / "meshes" / "t0.05.obj"));
    EXPECT_TRUE(fs::exists(dir / "meshes" / "textures" / "texture.png"));
    EXPECT_NE(test::read_bytes(dir / "meshes" / "t0.10.mtl").find("map_Kd textures/texture.png"),
              std::string::npos);
    EXPECT_EQ(key_frame_stem(0.3f, {0.0f, 0.3f, 1.0f}), "t0.3");

    EXPECT_THROW(write_mesh_sequence(dir.path(), a, a.vertices, {1.5f}, {}), Error);
    EXPECT_THROW(write_mesh_sequence(dir.path(), a, a.vertices.topRows(3), {0.0f}, {}), Error);
    EXPECT_THROW(write_mesh_sequence(dir.path(), a, a.vertices, {0.0f, 1.0f},
                                     std::vector<Image>(3, pattern(8, 8, 0))),
                 Error);
    const fs::path file = dir / "a_file";
    test::write_bytes(file, "x");
    try {
        write_mesh_sequence(file, a, a.vertices, {0.0f}, {});
        FAIL() << "expected Error(output)";
    } catch (const Error& e) {
        EXPECT_EQ(e.kind(), ErrorKind::output);
    }
}

}  // namespace
}  // namespace facetween::exporter
