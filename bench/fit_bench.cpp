// Benchmarks of the fitting stage: the joint fit of two photos (landmarks detected once from a
// London pair) at the SFM's 3448 vertices and at 29587 vertices (model::subdivide, standing in
// for the licensed 29587-vertex SFM), with and without the refinement, and the per-model
// precomputation. Figures: docs/BENCHMARKS.md.

#include <benchmark/benchmark.h>

#include "facetween/core/error.hpp"
#include "facetween/fit/fit.hpp"
#include "facetween/io/image_io.hpp"
#include "facetween/landmarks/detector.hpp"
#include "facetween/model/face_model.hpp"
#include "facetween/model/subdivide.hpp"

namespace {
using namespace facetween;
namespace fs = std::filesystem;

const fs::path shared = FACETWEEN_SHARED_DIR;

const model::FaceModel& base_model() {
    static const model::FaceModel m = model::load_face_model(shared / "models" / "sfm");
    return m;
}

const model::FaceModel& large_model() {
    static const model::FaceModel m = model::subdivide(base_model(), 29587);
    return m;
}

const std::vector<fit::PhotoInput>& pair() {
    static const std::vector<fit::PhotoInput> inputs = [] {
        const landmarks::LandmarkDetector detector;
        std::vector<fit::PhotoInput> out;
        for (const char* name : {"london_001_neutral.jpg", "london_001_smile.jpg"}) {
            const Image photo = io::load_image(shared / "faces" / "pairs" / name);
            out.push_back(
                {detector.detect_largest(photo, name).landmarks, photo.width, photo.height});
        }
        return out;
    }();
    return inputs;
}

void joint_fit(benchmark::State& state, const model::FaceModel& model, bool refine) {
    fit::FitOptions options;
    options.refine = refine;
    const fit::Fitter fitter(model, options);
    const auto& inputs = pair();
    double nme = 0;
    int iterations = 0;
    for (auto _ : state) {
        const fit::JointFit result = fitter.fit(inputs);
        benchmark::DoNotOptimize(result.photos[0].mesh.vertices.data());
        nme = std::max(result.photos[0].nme_model, result.photos[1].nme_model);
        iterations = result.iterations;
    }
    state.counters["vertices"] = double(model.model.vertex_count());
    state.counters["nme_model"] = nme;
    state.counters["iterations"] = iterations;
}

void BM_JointFit2_3448(benchmark::State& state) {
    joint_fit(state, base_model(), true);
}
void BM_JointFit2_3448_NoRefine(benchmark::State& state) {
    joint_fit(state, base_model(), false);
}
void BM_JointFit2_29587(benchmark::State& state) {
    joint_fit(state, large_model(), true);
}
void BM_JointFit2_29587_NoRefine(benchmark::State& state) {
    joint_fit(state, large_model(), false);
}

void prepare(benchmark::State& state, const model::FaceModel& model) {
    for (auto _ : state) {
        const fit::Fitter fitter(model);
        benchmark::DoNotOptimize(&fitter);
    }
    state.counters["vertices"] = double(model.model.vertex_count());
}
void BM_FitterPrepare_3448(benchmark::State& state) {
    prepare(state, base_model());
}
void BM_FitterPrepare_29587(benchmark::State& state) {
    prepare(state, large_model());
}

BENCHMARK(BM_JointFit2_3448)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_JointFit2_3448_NoRefine)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_JointFit2_29587)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_JointFit2_29587_NoRefine)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_FitterPrepare_3448)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_FitterPrepare_29587)->Unit(benchmark::kMillisecond)->Iterations(1);

}  // namespace

BENCHMARK_MAIN();
