// Rendering one frame offscreen (docs/BENCHMARKS.md, "Interpolation and rendering"): the SFM mean
// face (3448 vertices) at 512 x 512, Phong, 4x MSAA, resolve and glReadPixels into the caller's
// buffer; front and side view; with 1 and 4 samples; and the per-frame texture upload of a
// texture morph frame (512 and 1024 square, with and without mipmaps).
//   build/bench/facetween_render_bench --benchmark_repetitions=10
//   --benchmark_report_aggregates_only=true
// Uses ../shared/models/sfm/sfm_shape_3448.bin (FACETWEEN_SHARED_DIR), a UV sphere of the same
// size when it is missing.

#include <benchmark/benchmark.h>
#include <sys/resource.h>

#include <filesystem>
#include <random>

#include "facetween/core/light.hpp"
#include "facetween/core/normals.hpp"
#include "facetween/model/morphable_model.hpp"
#include "facetween/render/renderer.hpp"

namespace {
using namespace facetween;

struct Scene {
    Mesh mesh;
    MatrixX3f normals;
    render::Framing framing;
};

Mesh sphere_mesh(int rings, int segments) {
    Mesh mesh;
    const int columns = segments + 1;
    mesh.vertices.resize((rings + 1) * columns, 3);
    mesh.uvs.resize(mesh.vertices.rows(), 2);
    for (int r = 0; r <= rings; ++r) {
        for (int s = 0; s <= segments; ++s) {
            const float polar = 3.14159265f * r / rings, azimuth = 6.2831853f * s / segments;
            mesh.vertices.row(r * columns + s) << 80 * std::sin(polar) * std::sin(azimuth),
                80 * std::cos(polar), 80 * std::sin(polar) * std::cos(azimuth);
            mesh.uvs.row(r * columns + s) << static_cast<float>(s) / segments,
                static_cast<float>(r) / rings;
        }
    }
    mesh.triangles.resize(2 * rings * segments, 3);
    int f = 0;
    for (int r = 0; r < rings; ++r) {
        for (int s = 0; s < segments; ++s) {
            const int i = r * columns + s;
            mesh.triangles.row(f++) << i, i + columns, i + columns + 1;
            mesh.triangles.row(f++) << i, i + columns + 1, i + 1;
        }
    }
    return mesh;
}

const Scene& scene() {
    static const Scene s = [] {
        Scene scene;
        const std::filesystem::path model =
            std::filesystem::path(FACETWEEN_SHARED_DIR) / "models/sfm/sfm_shape_3448.bin";
        if (std::filesystem::exists(model)) {
            const model::MorphableModel m = model::load_morphable_model(model);
            scene.mesh.vertices = Eigen::Map<const MatrixX3f>(m.mean.data(), m.vertex_count(), 3);
            scene.mesh.triangles = m.triangles;
            scene.mesh.uvs = m.uvs;
        } else {
            scene.mesh = sphere_mesh(40, 83);  // 3444 vertices
        }
        scene.normals.resize(scene.mesh.vertex_count(), 3);
        NormalComputer(scene.mesh.triangles, scene.mesh.vertex_count())
            .compute(scene.mesh.vertices, scene.normals);
        scene.framing = render::frame_meshes({&scene.mesh.vertices});
        return scene;
    }();
    return s;
}

/// CPU seconds of the whole process (all of llvmpipe's threads included): on a loaded machine
/// the wall time says little, the CPU time per frame still says what a frame costs.
double process_cpu_seconds() {
    rusage usage{};
    getrusage(RUSAGE_SELF, &usage);
    return usage.ru_utime.tv_sec + usage.ru_stime.tv_sec +
           1e-6 * (usage.ru_utime.tv_usec + usage.ru_stime.tv_usec);
}

void report_cpu(benchmark::State& state, double cpu_start) {
    state.counters["process_cpu_ms"] = benchmark::Counter(
        1e3 * (process_cpu_seconds() - cpu_start) / static_cast<double>(state.iterations()));
}

Image noise_texture(int size) {
    std::mt19937 rng(3);
    Image image(size, size, 3);
    for (auto& byte : image.pixels)
        byte = static_cast<std::uint8_t>(rng());
    return image;
}

/// Two lights of the shape the light stage estimates: an ambient plus a light from the upper
/// left (photo A) and from the right (photo B), halfway between them.
render::PhotoLights bench_lights() {
    render::PhotoLights lights;
    const Eigen::Vector3f directions[2] = {Eigen::Vector3f(-0.5f, 0.4f, 0.77f).normalized(),
                                           Eigen::Vector3f(0.6f, 0.1f, 0.79f).normalized()};
    for (int i = 0; i < 2; ++i) {
        const Eigen::Matrix<float, ShLight::count, 1> basis = ShLight::basis(directions[i]);
        for (int c = 0; c < 3; ++c) {
            lights.lights[i].coefficients.col(c) = 1.8f * basis;
            lights.lights[i].coefficients(0, c) += 1.2f;
        }
    }
    lights.mix = 0.5f;
    return lights;
}

/// range(0): samples, range(1): yaw in degrees, range(2): trilinear filtering (mipmaps),
/// range(3): shading (render::Shading: 0 photo, 1 relit, 2 studio).
void BM_RenderFrame(benchmark::State& state) {
    const Scene& s = scene();
    render::RenderOptions options;
    options.samples = static_cast<int>(state.range(0));
    options.mipmaps = state.range(2) != 0;
    options.shading = static_cast<render::Shading>(state.range(3));
    const render::PhotoLights lights = bench_lights();
    render::Renderer renderer(options);
    renderer.set_topology(s.mesh.triangles, s.mesh.uvs);
    renderer.set_texture(noise_texture(512));
    Image frame(options.width, options.height, 3);
    const render::View view{static_cast<double>(state.range(1)), 0};
    const double cpu_start = process_cpu_seconds();
    for (auto _ : state) {
        renderer.render(s.mesh.vertices, s.normals, view, s.framing, frame, &lights);
        benchmark::DoNotOptimize(frame.pixels.data());
    }
    report_cpu(state, cpu_start);
    state.SetLabel(renderer.gl_renderer());
}

/// range(0): texture size, range(1): mipmaps.
void BM_SetTexture(benchmark::State& state) {
    render::RenderOptions options;
    options.mipmaps = state.range(1) != 0;
    render::Renderer renderer(options);
    const Scene& s = scene();
    renderer.set_topology(s.mesh.triangles, s.mesh.uvs);
    const Image texture = noise_texture(static_cast<int>(state.range(0)));
    Image frame;
    renderer.set_texture(texture);
    renderer.render(s.mesh.vertices, s.normals, render::front_view, s.framing, frame);
    const double cpu_start = process_cpu_seconds();
    for (auto _ : state) {
        renderer.set_texture(texture);
        // A draw that samples the texture, so the upload cannot be deferred past the loop.
        renderer.render(s.mesh.vertices, s.normals, render::front_view, s.framing, frame);
        benchmark::DoNotOptimize(frame.pixels.data());
    }
    report_cpu(state, cpu_start);
}

}  // namespace

BENCHMARK(BM_RenderFrame)
    ->ArgNames({"samples", "yaw", "mipmaps", "shading"})
    ->Args({4, 0, 1, 0})
    ->Args({4, 60, 1, 0})
    ->Args({1, 0, 1, 0})
    ->Args({1, 0, 0, 0})
    ->Args({1, 0, 1, 1})
    ->Args({1, 0, 1, 2})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_SetTexture)
    ->Args({512, 0})
    ->Args({512, 1})
    ->Args({1024, 0})
    ->Args({1024, 1})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

BENCHMARK_MAIN();
