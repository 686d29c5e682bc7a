// Benchmarks of the fitting stage: the joint fit of two photos (landmarks detected once from a
// London pair) at the SFM's 3448 vertices and at an upsampled copy of about 30k vertices (two
// 1-to-3 centroid splits, standing in for the licensed 29587-vertex SFM), with and without the
// refinement, and the per-model precomputation. Figures: docs/BENCHMARKS.md.

#include <benchmark/benchmark.h>

#include <map>

#include "facetween/core/error.hpp"
#include "facetween/fit/fit.hpp"
#include "facetween/io/image_io.hpp"
#include "facetween/landmarks/detector.hpp"
#include "facetween/model/face_model.hpp"

namespace {
using namespace facetween;
namespace fs = std::filesystem;

const fs::path shared = FACETWEEN_SHARED_DIR;

const model::FaceModel& base_model() {
    static const model::FaceModel m = model::load_face_model(shared / "models" / "sfm");
    return m;
}

/// Splits every triangle at its centroid (1 -> 3); the new vertex is the mean of the corners in
/// every model array, so the result is still a morphable model. Original vertices keep their
/// indices (landmark mapping and contours stay valid).
model::FaceModel split_centroids(const model::FaceModel& in) {
    model::FaceModel out = in;
    const model::MorphableModel& m = in.model;
    const Eigen::Index v = m.vertex_count(), f = m.triangles.rows();
    model::MorphableModel& o = out.model;
    o.mean.resize(3 * (v + f));
    o.basis.resize(3 * (v + f), m.basis.cols());
    o.blendshapes.resize(3 * (v + f), m.blendshapes.cols());
    o.uvs.resize(v + f, 2);
    o.mean.head(3 * v) = m.mean;
    o.basis.topRows(3 * v) = m.basis;
    o.blendshapes.topRows(3 * v) = m.blendshapes;
    o.uvs.topRows(v) = m.uvs;
    o.triangles.resize(3 * f, 3);
    for (Eigen::Index t = 0; t < f; ++t) {
        const int a = m.triangles(t, 0), b = m.triangles(t, 1), c = m.triangles(t, 2);
        const int n = int(v + t);
        for (int k = 0; k < 3; ++k) {
            o.mean(3 * n + k) = (m.mean(3 * a + k) + m.mean(3 * b + k) + m.mean(3 * c + k)) / 3;
            o.basis.row(3 * n + k) =
                (m.basis.row(3 * a + k) + m.basis.row(3 * b + k) + m.basis.row(3 * c + k)) / 3;
            o.blendshapes.row(3 * n + k) =
                (m.blendshapes.row(3 * a + k) + m.blendshapes.row(3 * b + k) +
                 m.blendshapes.row(3 * c + k)) /
                3;
        }
        o.uvs.row(n) = (m.uvs.row(a) + m.uvs.row(b) + m.uvs.row(c)) / 3;
        o.triangles.row(3 * t) << a, b, n;
        o.triangles.row(3 * t + 1) << b, c, n;
        o.triangles.row(3 * t + 2) << c, a, n;
    }
    // Edge topology of the new mesh.
    std::map<std::pair<int, int>, std::array<int, 2>> edges;
    for (Eigen::Index t = 0; t < o.triangles.rows(); ++t)
        for (int k = 0; k < 3; ++k) {
            const int a = o.triangles(t, k), b = o.triangles(t, (k + 1) % 3);
            auto [it, inserted] =
                edges.try_emplace({std::min(a, b), std::max(a, b)}, std::array<int, 2>{int(t), -1});
            if (!inserted)
                it->second[1] = int(t);
        }
    out.edges = {};
    for (const auto& [key, faces] : edges) {
        out.edges.adjacent_vertices.push_back({key.first, key.second});
        out.edges.adjacent_faces.push_back(faces);
    }
    return out;
}

const model::FaceModel& large_model() {
    static const model::FaceModel m = split_centroids(split_centroids(base_model()));
    return m;
}

const std::vector<fit::PhotoInput>& pair() {
    static const std::vector<fit::PhotoInput> inputs = [] {
        const landmarks::LandmarkDetector detector;
        std::vector<fit::PhotoInput> out;
        for (const char* name : {"london_001_neutral.jpg", "london_001_smile.jpg"}) {
            const Image photo = io::load_image(shared / "faces" / "pairs" / name);
            const auto faces = detector.detect(photo);
            if (faces.empty())
                throw Error(ErrorKind::no_face, name);
            out.push_back({faces.front().landmarks, photo.width, photo.height});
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
void BM_JointFit2_Upsampled(benchmark::State& state) {
    joint_fit(state, large_model(), true);
}
void BM_JointFit2_Upsampled_NoRefine(benchmark::State& state) {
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
void BM_FitterPrepare_Upsampled(benchmark::State& state) {
    prepare(state, large_model());
}

BENCHMARK(BM_JointFit2_3448)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_JointFit2_3448_NoRefine)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_JointFit2_Upsampled)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_JointFit2_Upsampled_NoRefine)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_FitterPrepare_3448)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_FitterPrepare_Upsampled)->Unit(benchmark::kMillisecond)->Iterations(1);

}  // namespace

BENCHMARK_MAIN();
