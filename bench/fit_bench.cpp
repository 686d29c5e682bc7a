// Benchmarks of the fitting stage: the joint fit of two photos (landmarks detected once from a
// London pair) at the SFM's 3448 vertices and at 29587 vertices (model::subdivide, standing in
// for the licensed 29587-vertex SFM), with and without the refinement, and the per-model
// precomputation; at 3448 vertices also with each camera (orthographic, the pinhole with its
// focal length estimated, automatic: a pinhole fit, then the orthographic one for these
// portraits) and the pinhole on the phone photos at 30 and 45 cm. Figures: docs/BENCHMARKS.md.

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

std::vector<fit::PhotoInput> detect_pair(const char* a, const char* b) {
    const landmarks::LandmarkDetector detector;
    std::vector<fit::PhotoInput> out;
    for (const char* name : {a, b}) {
        const Image photo = io::load_image(shared / "faces" / name);
        out.push_back({detector.detect_largest(photo, name).landmarks, photo.width, photo.height});
    }
    return out;
}

const std::vector<fit::PhotoInput>& pair() {
    static const std::vector<fit::PhotoInput> inputs =
        detect_pair("pairs/london_001_neutral.jpg", "pairs/london_001_smile.jpg");
    return inputs;
}

const std::vector<fit::PhotoInput>& close_pair() {
    static const std::vector<fit::PhotoInput> inputs =
        detect_pair("distance/stim_zoom_30cm.jpg", "distance/stim_zoom_45cm.jpg");
    return inputs;
}

void joint_fit(benchmark::State& state, const model::FaceModel& model, bool refine,
               fit::CameraChoice camera = fit::CameraChoice::orthographic,
               const std::vector<fit::PhotoInput>& inputs = pair()) {
    fit::FitOptions options;
    options.refine = refine;
    options.camera = camera;
    const fit::Fitter fitter(model, options);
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
void BM_JointFit2_3448_Perspective(benchmark::State& state) {
    joint_fit(state, base_model(), true, fit::CameraChoice::perspective);
}
void BM_JointFit2_3448_Auto(benchmark::State& state) {
    joint_fit(state, base_model(), true, fit::CameraChoice::automatic);
}
void BM_JointFit2_3448_Close_Orthographic(benchmark::State& state) {
    joint_fit(state, base_model(), true, fit::CameraChoice::orthographic, close_pair());
}
void BM_JointFit2_3448_Close_Perspective(benchmark::State& state) {
    joint_fit(state, base_model(), true, fit::CameraChoice::perspective, close_pair());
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
BENCHMARK(BM_JointFit2_3448_Perspective)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_JointFit2_3448_Auto)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_JointFit2_3448_Close_Orthographic)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_JointFit2_3448_Close_Perspective)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_JointFit2_29587)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_JointFit2_29587_NoRefine)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_FitterPrepare_3448)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_FitterPrepare_29587)->Unit(benchmark::kMillisecond)->Iterations(1);

}  // namespace

BENCHMARK_MAIN();
