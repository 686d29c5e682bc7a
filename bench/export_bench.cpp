// Export stage: MP4 and GIF encoding of 60 frames at 512 x 512, GLB writing, the OBJ sequence of
// 11 key frames at 3448 vertices, and the contact sheet (docs/BENCHMARKS.md, "Export and the
// whole job").
//   build/bench/facetween_export_bench [--benchmark_repetitions=5]
// Frames are made from a London photo pair (cross-faded, turned), so the encoders see real
// image content. With FACETWEEN_EXPORT_BENCH_OUT
// set, the outputs of the last iteration are kept in that folder (for looking at them).

#include <benchmark/benchmark.h>

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include "facetween/export/gif.hpp"
#include "facetween/export/gltf.hpp"
#include "facetween/export/mesh_sequence.hpp"
#include "facetween/export/mp4.hpp"
#include "facetween/export/png.hpp"
#include "facetween/export/sheet.hpp"
#include "facetween/io/cv_image.hpp"
#include "facetween/io/image_io.hpp"
#include "facetween/model/morphable_model.hpp"

namespace {
namespace fs = std::filesystem;
using namespace facetween;

fs::path output_dir() {
    static const fs::path dir = [] {
        if (const char* env = std::getenv("FACETWEEN_EXPORT_BENCH_OUT"); env && *env) {
            fs::create_directories(env);
            return fs::path(env);
        }
        fs::path temp =
            fs::temp_directory_path() / ("facetween-export-bench-" + std::to_string(::getpid()));
        fs::create_directories(temp);
        return temp;
    }();
    return dir;
}

fs::path shared_dir() {
    if (const char* env = std::getenv("FACETWEEN_SHARED"); env && *env)
        return env;
    return FACETWEEN_SHARED_DIR;
}

/// A face-like frame of the morph at t: the two photos of London pair 001 (neutral, smile)
/// cross-faded, scaled to `size` and turned by squeezing horizontally as the yaw grows, so the
/// encoders see real skin, hair and background detail that changes from frame to frame.
Image face_frame(int size, float t, float yaw_deg) {
    static const std::array<cv::Mat, 2> photos = [] {
        std::array<cv::Mat, 2> p;
        const char* names[2] = {"london_001_neutral.jpg", "london_001_smile.jpg"};
        for (int i = 0; i < 2; ++i) {
            Image image = io::load_image(shared_dir() / "faces" / "pairs" / names[i]);
            io::mat_view(image).copyTo(p[i]);
        }
        return p;
    }();
    cv::Mat a, b, blend;
    cv::resize(photos[0], a, cv::Size(size, size), 0, 0, cv::INTER_AREA);
    cv::resize(photos[1], b, cv::Size(size, size), 0, 0, cv::INTER_AREA);
    cv::addWeighted(a, 1.0 - t, b, t, 0.0, blend);
    const double squeeze = std::cos(yaw_deg * 3.14159265 / 180.0);
    const cv::Mat turn = (cv::Mat_<double>(2, 3) << squeeze, 0,
                          (1 - squeeze) * size * 0.5 + 0.02 * size * t, 0, 1, 0);
    Image frame(size, size, 3);
    cv::Mat out = io::mat_view(frame);
    cv::warpAffine(blend, out, turn, out.size(), cv::INTER_LINEAR, cv::BORDER_CONSTANT,
                   cv::Scalar(40, 40, 40));
    return frame;
}

const std::vector<Image>& animation_frames() {
    static const std::vector<Image> frames = [] {
        std::vector<Image> f;
        for (int k = 0; k < 60; ++k) {
            const float s = k / 59.0f;
            f.push_back(face_frame(512, s, 20.0f * std::sin(6.2831853f * s)));
        }
        return f;
    }();
    return frames;
}

/// The SFM mean face (A) and the same face with the first two expression blendshapes (B).
struct Faces {
    Mesh a;
    MatrixX3f b;
};
const Faces& sfm_faces() {
    static const Faces faces = [] {
        const fs::path dir = shared_dir() / "models" / "sfm";
        model::MorphableModel m = model::load_morphable_model(dir / "sfm_shape_3448.bin");
        const model::Blendshapes blend =
            model::load_blendshapes(dir / "expression_blendshapes_3448.bin");
        m.blendshapes = blend.deformations;
        m.blendshape_names = blend.names;
        Faces f;
        f.a = m.instance({}, {});
        Eigen::VectorXf psi = Eigen::VectorXf::Zero(m.expression_count());
        psi.head(std::min<Eigen::Index>(2, psi.size())).setConstant(0.8f);
        f.b = m.instance({}, psi).vertices;
        return f;
    }();
    return faces;
}

Image texture(int size) {
    return face_frame(size, 0.3f, 0.0f);
}

void BM_Mp4_60x512(benchmark::State& state, const char* preset) {
    const auto& frames = animation_frames();
    exporter::Mp4Options options;
    options.preset = preset;
    for (auto _ : state) {
        exporter::Mp4Writer writer(output_dir() / "morph.mp4", 512, 512, 30, options);
        for (const Image& f : frames)
            writer.add(f);
        writer.finish();
    }
    state.counters["kB"] = fs::file_size(output_dir() / "morph.mp4") / 1e3;
}
BENCHMARK_CAPTURE(BM_Mp4_60x512, veryfast, "veryfast")
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MeasureProcessCPUTime();
BENCHMARK_CAPTURE(BM_Mp4_60x512, superfast, "superfast")
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MeasureProcessCPUTime();

void BM_Gif_60x512(benchmark::State& state) {
    const auto& frames = animation_frames();
    for (auto _ : state) {
        exporter::GifWriter writer(output_dir() / "morph.gif", 512, 512, 30);
        for (const Image& f : frames)
            writer.add(f);
        writer.finish();
    }
    state.counters["kB"] = fs::file_size(output_dir() / "morph.gif") / 1e3;
}
BENCHMARK(BM_Gif_60x512)->Unit(benchmark::kMillisecond)->UseRealTime()->MeasureProcessCPUTime();

void BM_Glb_3448(benchmark::State& state) {
    exporter::GlbInput input;
    input.a = sfm_faces().a;
    input.b_vertices = sfm_faces().b;
    input.texture = texture(static_cast<int>(state.range(0)));
    for (auto _ : state)
        exporter::write_glb(output_dir() / "morph.glb", input);
    state.counters["kB"] = fs::file_size(output_dir() / "morph.glb") / 1e3;
}
BENCHMARK(BM_Glb_3448)
    ->Arg(512)
    ->Arg(1024)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MeasureProcessCPUTime();

void BM_ObjSequence_11x3448(benchmark::State& state) {
    std::vector<float> t;
    std::vector<Image> textures;
    for (int i = 0; i <= 10; ++i) {
        t.push_back(i / 10.0f);
        textures.push_back(face_frame(static_cast<int>(state.range(0)), i / 10.0f, 0.0f));
    }
    for (auto _ : state)
        exporter::write_mesh_sequence(output_dir(), sfm_faces().a, sfm_faces().b, t, textures);
}
BENCHMARK(BM_ObjSequence_11x3448)
    ->Arg(512)
    ->Arg(1024)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MeasureProcessCPUTime();

struct SheetFrames {
    std::vector<Image> front, side;
    std::vector<float> t;
};
const SheetFrames& sheet_frames() {
    static const SheetFrames frames = [] {
        SheetFrames f;
        for (int i = 0; i <= 10; ++i) {
            f.t.push_back(i / 10.0f);
            f.front.push_back(face_frame(512, i / 10.0f, 0.0f));
            f.side.push_back(face_frame(512, i / 10.0f, 60.0f));
        }
        return f;
    }();
    return frames;
}

// Layout and labels of the 11 x 2 sheet of 512 x 512 frames (5728 x 1117 pixels).
void BM_Sheet_11x2x512(benchmark::State& state) {
    const SheetFrames& f = sheet_frames();
    for (auto _ : state)
        benchmark::DoNotOptimize(exporter::make_sheet({f.front, f.side}, f.t));
}
BENCHMARK(BM_Sheet_11x2x512)
    ->ArgName("cell_height")
    ->Arg(0)
    ->Arg(256)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MeasureProcessCPUTime();

// Writing that sheet: io::save_image (zlib level 3) against exporter::write_png (level 1, RLE).
void BM_SheetPng(benchmark::State& state) {
    const SheetFrames& f = sheet_frames();
    exporter::SheetOptions options;
    options.cell_height = static_cast<int>(state.range(1));
    const Image sheet = exporter::make_sheet({f.front, f.side}, f.t, options);
    const fs::path path = output_dir() / (state.range(0) ? "sheet.png" : "sheet_level3.png");
    for (auto _ : state) {
        if (state.range(0))
            exporter::write_png(path, sheet);
        else
            io::save_image(path, sheet);
    }
    state.counters["kB"] = fs::file_size(path) / 1e3;
}
BENCHMARK(BM_SheetPng)
    ->ArgNames({"fast", "cell_height"})
    ->Args({0, 0})
    ->Args({1, 0})
    ->Args({0, 256})
    ->Args({1, 256})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MeasureProcessCPUTime();

}  // namespace

BENCHMARK_MAIN();
