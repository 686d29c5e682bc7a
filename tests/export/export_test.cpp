#include <gif_lib.h>
#include <tiny_gltf.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>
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
    const Image sheet = make_sheet(front, side, t, options);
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
    const Image sheet = make_sheet(front, {}, t);
    EXPECT_EQ(sheet.width, 8 + 3 * 48);
    // Scaled cells: 40 x 30 frames at cell height 15 are 20 wide; with the same label size the
    // sheet grows by the side row (15 + margin) and shrinks by 15 in the front row.
    SheetOptions fixed;
    fixed.label_scale = 0.5;
    const Image big = make_sheet(front, {}, t, fixed);
    SheetOptions half = fixed;
    half.cell_height = 15;
    const Image small = make_sheet(front, std::vector<Image>(3, pattern(40, 30, 0.5f, 4)), t, half);
    EXPECT_EQ(small.width, 8 + 3 * (20 + 8));
    EXPECT_EQ(small.height - big.height, 15 + 8 - 15);
    EXPECT_THROW(make_sheet(front, {}, {0.0f, 1.0f}), Error);
    EXPECT_THROW(make_sheet(front, std::vector<Image>(2, pattern(40, 30, 0)), t), Error);
    EXPECT_THROW(make_sheet({}, {}, {}), Error);
    std::vector<Image> bad = front;
    bad[1] = Image();
    EXPECT_THROW(make_sheet(bad, {}, t), Error);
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

TEST(Gif, ReadsBackWithFramesLoopSizeAndColours) {
    TempDir dir;
    const fs::path path = dir / "morph.gif";
    const int frames = 24, width = 96, height = 72;
    std::vector<Image> source;
    for (int k = 0; k < frames; ++k)
        source.push_back(pattern(width, height, k / float(frames - 1)));
    source.push_back(source.back());  // an unchanged frame is kept too
    {
        GifWriter writer(path, width, height, 30);
        for (const Image& frame : source)
            writer.add(frame);
        writer.finish();
    }
    int error = 0;
    GifFileType* gif = DGifOpenFileName(path.c_str(), &error);
    ASSERT_NE(gif, nullptr) << GifErrorString(error);
    ASSERT_EQ(DGifSlurp(gif), GIF_OK) << GifErrorString(gif->Error);
    EXPECT_EQ(gif->SWidth, width);
    EXPECT_EQ(gif->SHeight, height);
    EXPECT_EQ(gif->ImageCount, frames + 1);
    EXPECT_TRUE(has_loop_extension(gif, 0));
    ASSERT_NE(gif->SColorMap, nullptr);

    // Composite the frames (each stores the changed rectangle) and compare with the source.
    std::vector<std::uint8_t> canvas(static_cast<std::size_t>(width) * height * 3, 0);
    int total_delay = 0;
    double worst = 0;
    for (int f = 0; f < gif->ImageCount; ++f) {
        const SavedImage& image = gif->SavedImages[f];
        GraphicsControlBlock control;
        ASSERT_EQ(DGifSavedExtensionToGCB(gif, f, &control), GIF_OK);
        total_delay += control.DelayTime;
        const GifImageDesc& d = image.ImageDesc;
        const ColorMapObject* map = d.ColorMap ? d.ColorMap : gif->SColorMap;
        for (int y = 0; y < d.Height; ++y) {
            for (int x = 0; x < d.Width; ++x) {
                const GifColorType c = map->Colors[image.RasterBits[y * d.Width + x]];
                std::uint8_t* p = &canvas[((d.Top + y) * width + d.Left + x) * 3];
                p[0] = c.Red;
                p[1] = c.Green;
                p[2] = c.Blue;
            }
        }
        worst = std::max(
            worst, mean_abs_difference(canvas.data(), source[f].pixels.data(), canvas.size()));
    }
    EXPECT_LT(worst, 6.0);  // 256 colours + dither on a smooth field: a few levels on average
    EXPECT_NEAR(total_delay, (frames + 1) * 100 / 30, 1);
    int closed = 0;
    DGifCloseFile(gif, &closed);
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

TEST(MeshSequence, ElevenKeyFramesReloadInterpolated) {
    TempDir dir;
    const Mesh a = grid_mesh(9, 10);
    const MatrixX3f b = grid_mesh(9, -10).vertices;
    std::vector<float> t;
    std::vector<Image> textures;
    for (int i = 0; i <= 10; ++i) {
        t.push_back(i / 10.0f);
        textures.push_back(pattern(32, 32, i / 10.0f));
    }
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
