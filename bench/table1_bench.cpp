// The paper's Table 1 (docs/BENCHMARKS.md, "Table 1"): one interpolated mesh at the Surrey
// model's 3448, 16759 and 29587 vertices (vertices; vertices + normals), each against a memcpy of
// the same memory traffic measured in the same benchmark, and the whole frame (interpolation +
// normals + texture morph at 1024 + render at 512) at each resolution; the render alone at 512
// and 1024.
//   build/bench/facetween_table1_bench --benchmark_repetitions=5
//   --benchmark_report_aggregates_only=true
// Inputs: the London pair 001 through the job's stages (detection, joint fit, textures) with the
// model of ../shared/models/sfm (FACETWEEN_SHARED_DIR); the finer models are its
// sfm_shape_<N>.bin where present, else model::subdivide of the 3448-vertex model (the same
// code as `facetween bench`: bench/harness).
// Counters: ratio_to_memcpy = CPU time per frame / CPU time of a memcpy moving the same bytes
// (reads + writes); ratio_to_output_copy = the same against a memcpy of the output only (the
// in-between vertices: a stricter bound that ignores the second input).

#include <benchmark/benchmark.h>

#include <filesystem>
#include <map>
#include <memory>
#include <vector>

#include "bench_harness.hpp"
#include "facetween/pipeline/morph_job.hpp"

namespace {
namespace fs = std::filesystem;
using namespace facetween;
namespace fb = facetween::bench;

const fs::path shared = FACETWEEN_SHARED_DIR;

struct Setup {
    std::unique_ptr<pipeline::Resources> resources;
    pipeline::PairResult pair;
    std::map<Eigen::Index, std::unique_ptr<fb::FrameWorkload>> workloads;  ///< by vertices, size
};

Setup& setup() {
    static Setup s = [] {
        Setup s;
        s.resources = std::make_unique<pipeline::Resources>(shared / "models" / "sfm");
        const fs::path dir = shared / "faces" / "pairs";
        s.pair = pipeline::prepare(*s.resources,
                                   {dir / "london_001_neutral.jpg", dir / "london_001_smile.jpg"});
        return s;
    }();
    return s;
}

/// The frame workload at `vertices` rendered at `size` x `size` (made on first use), with the
/// job's animation render settings (1 sample per pixel).
fb::FrameWorkload& workload(Eigen::Index vertices, int size = pipeline::MorphOptions{}.size) {
    Setup& s = setup();
    const Eigen::Index key = vertices * 100000 + size;
    auto it = s.workloads.find(key);
    if (it == s.workloads.end()) {
        const fb::ModelAtResolution model =
            fb::model_at_resolution(s.resources->face_model(), vertices);
        pipeline::MorphOptions job;
        job.size = size;
        it = s.workloads
                 .emplace(key, std::make_unique<fb::FrameWorkload>(
                                   fb::scene_at_resolution(s.pair, model.model),
                                   fb::frame_render_options(job)))
                 .first;
    }
    return *it->second;
}

/// CPU ms (this thread) of one memcpy moving `traffic` bytes: median of 5 batches of 10 ms.
double memcpy_cpu_ms(std::size_t traffic) {
    fb::MemcpyBound bound(traffic);
    bound.run();
    std::vector<double> samples;
    for (int r = 0; r < 5; ++r)
        samples.push_back(fb::time_batch([&] { bound.run(); }, 0.01)[2]);
    return fb::spread_of(samples).median;
}

/// CPU ms (this thread) per iteration of the loop that started at `thread_start`.
double cpu_ms_per_iteration(const benchmark::State& state, double thread_start) {
    return 1e3 * (fb::thread_cpu_seconds() - thread_start) / double(state.iterations());
}

float next_t(float& t) {
    t = t >= 1.0f ? 0.0f : t + 1.0f / 64.0f;
    return t;
}

void BM_Interpolate(benchmark::State& state) {
    fb::FrameWorkload& work = workload(state.range(0));
    const std::size_t traffic = fb::interpolation_bytes(work.vertex_count());
    const double bound = memcpy_cpu_ms(traffic);
    const double output_copy = memcpy_cpu_ms(2 * std::size_t(work.vertex_count()) * 12);
    float t = 0;
    const double start = fb::thread_cpu_seconds();
    for (auto _ : state) {
        work.interpolate(next_t(t));
        benchmark::ClobberMemory();
    }
    const double ms = cpu_ms_per_iteration(state, start);
    state.counters["memcpy_us"] = 1e3 * bound;
    state.counters["ratio_to_memcpy"] = ms / bound;
    state.counters["ratio_to_output_copy"] = ms / output_copy;
    state.SetBytesProcessed(state.iterations() * int64_t(traffic));
}

void BM_InterpolateWithNormals(benchmark::State& state) {
    fb::FrameWorkload& work = workload(state.range(0));
    const std::size_t traffic =
        fb::interpolation_with_normals_bytes(work.vertex_count(), work.triangle_count());
    const double bound = memcpy_cpu_ms(traffic);
    float t = 0;
    const double start = fb::thread_cpu_seconds();
    for (auto _ : state) {
        work.interpolate_with_normals(next_t(t));
        benchmark::ClobberMemory();
    }
    state.counters["memcpy_us"] = 1e3 * bound;
    state.counters["ratio_to_memcpy"] = cpu_ms_per_iteration(state, start) / bound;
}

/// The bound itself: a memcpy moving an interpolation frame's bytes.
void BM_MemcpyBound(benchmark::State& state) {
    const std::size_t traffic = fb::interpolation_bytes(state.range(0));
    fb::MemcpyBound bound(traffic);
    for (auto _ : state)
        bound.run();
    state.SetBytesProcessed(state.iterations() * int64_t(traffic));
}

/// Process CPU per iteration (llvmpipe's and OpenCV's threads included) as a counter.
void report_process_cpu(benchmark::State& state, double cpu_start) {
    state.counters["process_cpu_ms"] =
        1e3 * (fb::process_cpu_seconds() - cpu_start) / double(state.iterations());
}

void BM_TextureMorph1024(benchmark::State& state) {
    fb::FrameWorkload& work = workload(3448);
    float t = 0;
    const double cpu = fb::process_cpu_seconds();
    for (auto _ : state)
        work.morph_texture(next_t(t));
    report_process_cpu(state, cpu);
}

/// range(0): vertices, range(1): frame width and height.
void BM_Render(benchmark::State& state) {
    fb::FrameWorkload& work = workload(state.range(0), int(state.range(1)));
    work.render();
    const double cpu = fb::process_cpu_seconds();
    for (auto _ : state)
        work.render();
    report_process_cpu(state, cpu);
    state.SetLabel(work.gl_renderer());
}

void BM_WholeFrame(benchmark::State& state) {
    fb::FrameWorkload& work = workload(state.range(0));
    float t = 0;
    work.frame(t);
    const double cpu = fb::process_cpu_seconds();
    for (auto _ : state)
        work.frame(next_t(t));
    report_process_cpu(state, cpu);
    state.counters["fps"] =
        benchmark::Counter(double(state.iterations()), benchmark::Counter::kIsRate);
}

void table1_sizes(benchmark::internal::Benchmark* b) {
    for (const Eigen::Index n : fb::table1_vertex_counts)
        b->Arg(n);
}

}  // namespace

BENCHMARK(BM_Interpolate)->Apply(table1_sizes)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_MemcpyBound)->Apply(table1_sizes)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_InterpolateWithNormals)->Apply(table1_sizes)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_TextureMorph1024)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Render)
    ->Args({3448, 512})
    ->Args({16759, 512})
    ->Args({29587, 512})
    ->Args({3448, 1024})
    ->Args({29587, 1024})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_WholeFrame)->Apply(table1_sizes)->Unit(benchmark::kMillisecond)->UseRealTime();

BENCHMARK_MAIN();
