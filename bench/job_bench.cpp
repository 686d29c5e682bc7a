// The whole job (docs/BENCHMARKS.md, "Table 1"): pipeline::run_morph on the London pair 001
// with the defaults (every output: 60 frames at 512 x 512 in MP4 and GIF, sheet, GLB, OBJ key
// frames), and the 60-frame animation at 512 alone (MP4 only). The resources (predictor, model,
// fitter precomputation) are loaded once, outside the timing, as a long-running process would.
// Counters: the job's own stage timings (ms, wall) and the CPU time of all the process's threads
// (the encoders', OpenCV's and llvmpipe's included).
//   build/bench/facetween_job_bench --benchmark_repetitions=5
//   --benchmark_report_aggregates_only=true

#include <benchmark/benchmark.h>
#include <unistd.h>

#include <filesystem>

#include "bench_harness.hpp"
#include "facetween/pipeline/morph_job.hpp"

namespace {
namespace fs = std::filesystem;
using namespace facetween;

const fs::path shared = FACETWEEN_SHARED_DIR;

pipeline::Resources& resources() {
    static pipeline::Resources r(shared / "models" / "sfm");
    return r;
}

void run_job(benchmark::State& state, const pipeline::MorphOptions& options) {
    const fs::path dir = shared / "faces" / "pairs";
    const fs::path out =
        fs::temp_directory_path() / ("facetween_job_bench_" + std::to_string(getpid()));
    pipeline::Timings sum;
    const double cpu_start = facetween::bench::process_cpu_seconds();
    for (auto _ : state) {
        const pipeline::MorphResult result =
            pipeline::run_morph(resources(), dir / "london_001_neutral.jpg",
                                dir / "london_001_smile.jpg", out, options);
        const pipeline::Timings& t = result.timings;
        sum.load += t.load, sum.detect += t.detect, sum.landmarks += t.landmarks;
        sum.fit += t.fit, sum.texture += t.texture, sum.morph += t.morph;
        sum.render += t.render, sum.encode += t.encode, sum.total += t.total;
    }
    const double n = double(state.iterations());
    state.counters["process_cpu_ms"] =
        1e3 * (facetween::bench::process_cpu_seconds() - cpu_start) / n;
    fs::remove_all(out);
    for (const auto& [name, value] : {std::pair{"load_ms", sum.load},
                                      {"detect_ms", sum.detect},
                                      {"landmarks_ms", sum.landmarks},
                                      {"fit_ms", sum.fit},
                                      {"texture_ms", sum.texture},
                                      {"morph_ms", sum.morph},
                                      {"render_ms", sum.render},
                                      {"encode_ms", sum.encode}})
        state.counters[name] = value / n;
}

void BM_MorphJob_Defaults(benchmark::State& state) {
    pipeline::MorphOptions options;
    options.force = true;
    run_job(state, options);
}

void BM_MorphJob_Animation60At512(benchmark::State& state) {
    pipeline::MorphOptions options;
    options.force = true;
    options.frames = 60;
    options.size = 512;
    options.gif = options.glb = options.meshes = false;
    run_job(state, options);
}

}  // namespace

BENCHMARK(BM_MorphJob_Defaults)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(1);
BENCHMARK(BM_MorphJob_Animation60At512)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->Iterations(1);

BENCHMARK_MAIN();
