// Loading the face model and making the finer models (docs/BENCHMARKS.md, "Table 1"): the SFM
// folder (shape model, blendshapes, landmark mapping, contours, edge topology), the shape file
// alone, everything the job loads once per process (pipeline::Resources: the dlib predictor,
// the model and the fitter's precomputation), and model::subdivide to 16759 and 29587 vertices.
// The dlib predictor alone: BM_LoadPredictor in landmarks_bench.cpp.
//   build/bench/facetween_model_bench --benchmark_repetitions=5
//   --benchmark_report_aggregates_only=true

#include <benchmark/benchmark.h>

#include <filesystem>

#include "facetween/model/face_model.hpp"
#include "facetween/model/subdivide.hpp"
#include "facetween/pipeline/morph_job.hpp"

namespace {
namespace fs = std::filesystem;
using namespace facetween;

const fs::path model_dir = fs::path(FACETWEEN_SHARED_DIR) / "models" / "sfm";

void BM_LoadFaceModel(benchmark::State& state) {
    for (auto _ : state) {
        const model::FaceModel face = model::load_face_model(model_dir);
        benchmark::DoNotOptimize(face.model.mean.data());
    }
}

void BM_LoadShapeFile(benchmark::State& state) {
    for (auto _ : state) {
        const model::MorphableModel m =
            model::load_morphable_model(model_dir / "sfm_shape_3448.bin");
        benchmark::DoNotOptimize(m.mean.data());
    }
}

void BM_LoadResources(benchmark::State& state) {
    for (auto _ : state) {
        const pipeline::Resources resources(model_dir);
        benchmark::DoNotOptimize(&resources.fitter());
    }
}

void BM_Subdivide(benchmark::State& state) {
    static const model::FaceModel base = model::load_face_model(model_dir);
    for (auto _ : state) {
        const model::FaceModel fine = model::subdivide(base, state.range(0));
        benchmark::DoNotOptimize(fine.model.basis.data());
    }
    state.counters["triangles"] =
        double(model::subdivide(base.model, state.range(0)).triangles.rows());
}

}  // namespace

BENCHMARK(BM_LoadFaceModel)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_LoadShapeFile)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_LoadResources)->Unit(benchmark::kMillisecond)->Iterations(2);
BENCHMARK(BM_Subdivide)->Arg(16759)->Arg(29587)->Unit(benchmark::kMillisecond);

BENCHMARK_MAIN();
