// Export stage: MP4 and GIF encoding of 60 frames at 512 x 512, GLB writing, the OBJ sequence of
// 11 key frames at 3448 vertices, and the contact sheet (docs/BENCHMARKS.md, "Export and the
// whole job").
//   build/bench/facetween_export_bench [--benchmark_repetitions=5]
// Frames are synthetic (a shaded, textured ellipsoid whose features move with t), so the
// encoders see smooth shading and detail as in a rendered face. With FACETWEEN_EXPORT_BENCH_OUT
// set, the outputs of the last iteration are kept in that folder (for looking at them).

#include <benchmark/benchmark.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <random>
#include <string>
#include <vector>

#include "facetween/export/gif.hpp"
#include "facetween/export/gltf.hpp"
#include "facetween/export/mesh_sequence.hpp"
#include "facetween/export/mp4.hpp"
#include "facetween/export/png.hpp"
#include "facetween/export/sheet.hpp"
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

/// A face-like frame: a Lambert-shaded ellipsoid seen at `yaw_deg`, skin-coloured with fine
/// noise, with eyes and a mouth that open as t goes from 0 to 1, on a grey background.
Image face_frame(int size, float t, float yaw_deg) {
    static const std::vector<float> noise = [] {
        std::mt19937 rng(7);
        std::uniform_real_distribution<float> u(-1, 1);
        std::vector<float> n(1024 * 1024);
        for (float& v : n)
            v = u(rng);
        return n;
    }();
    Image image(size, size, 3, 60);
    const float yaw = yaw_deg * 3.14159265f / 180.0f;
    const Eigen::Vector3f light = Eigen::Vector3f(0.2f, 0.3f, 1.0f).normalized();
    for (int y = 0; y < size; ++y) {
        for (int x = 0; x < size; ++x) {
            const float px = (x - size / 2.0f) / (0.36f * size),
                        py = (y - size / 2.0f) / (0.46f * size);
            const float rr = px * px + py * py;
            if (rr >= 1)
                continue;
            const Eigen::Vector3f n(px, py, std::sqrt(1 - rr));
            // Surface point in face coordinates (undo the yaw) for the features.
            const float fx = std::cos(yaw) * n.x() - std::sin(yaw) * n.z();
            const float fy = n.y();
            float albedo = 1.0f;
            const float eye_open = 0.02f + 0.06f * t, mouth_open = 0.01f + 0.12f * t;
            for (float ex : {-0.38f, 0.38f}) {
                const float dx = (fx - ex) / 0.16f, dy = (fy + 0.2f) / eye_open;
                if (dx * dx + dy * dy < 1)
                    albedo = 0.25f;
            }
            const float mx = fx / (0.3f + 0.1f * t), my = (fy - 0.45f) / mouth_open;
            if (mx * mx + my * my < 1)
                albedo = 0.35f;
            const float shade = std::max(0.0f, n.dot(light)) * 0.8f + 0.2f;
            const float grain = 1.0f + 0.06f * noise[(y % 1024) * 1024 + (x % 1024)];
            std::uint8_t* p = image.at(x, y);
            const float skin[3] = {224, 172, 150};
            for (int c = 0; c < 3; ++c)
                p[c] = static_cast<std::uint8_t>(
                    std::clamp(skin[c] * albedo * shade * grain, 0.0f, 255.0f));
        }
    }
    return image;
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
        const fs::path dir = fs::path(FACETWEEN_SHARED_DIR) / "models" / "sfm";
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
    ->UseRealTime();
BENCHMARK_CAPTURE(BM_Mp4_60x512, superfast, "superfast")
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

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
BENCHMARK(BM_Gif_60x512)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_Glb_3448(benchmark::State& state) {
    exporter::GlbInput input;
    input.a = sfm_faces().a;
    input.b_vertices = sfm_faces().b;
    input.texture = texture(static_cast<int>(state.range(0)));
    for (auto _ : state)
        exporter::write_glb(output_dir() / "morph.glb", input);
    state.counters["kB"] = fs::file_size(output_dir() / "morph.glb") / 1e3;
}
BENCHMARK(BM_Glb_3448)->Arg(512)->Arg(1024)->Unit(benchmark::kMillisecond)->UseRealTime();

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
    ->UseRealTime();

void BM_Sheet_11x2x512(benchmark::State& state) {
    std::vector<Image> front, side;
    std::vector<float> t;
    for (int i = 0; i <= 10; ++i) {
        t.push_back(i / 10.0f);
        front.push_back(face_frame(512, i / 10.0f, 0.0f));
        side.push_back(face_frame(512, i / 10.0f, 60.0f));
    }
    for (auto _ : state)
        io::save_image(output_dir() / "sheet.png", exporter::make_sheet(front, side, t));
    state.counters["kB"] = fs::file_size(output_dir() / "sheet.png") / 1e3;
}
BENCHMARK(BM_Sheet_11x2x512)
    ->ArgName("fast_png")
    ->Arg(0)
    ->Arg(1)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
