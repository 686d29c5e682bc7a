// Interpolation of mesh coordinates, per frame (docs/BENCHMARKS.md, "Interpolation and
// rendering"): vertices only, vertices + normals, and a memcpy of the same bytes for the ratio,
// at the SFM resolutions 3448 / 16759 / 29587 vertices (random meshes with 2 triangles per vertex,
// about the SFM's ratio).
//   build/bench/facetween_animate_bench --benchmark_repetitions=10
//   --benchmark_report_aggregates_only=true

#include <benchmark/benchmark.h>

#include <cstring>
#include <random>

#include "facetween/animate/interpolate.hpp"
#include "facetween/animate/mesh_morph.hpp"
#include "facetween/core/normals.hpp"

namespace {
using namespace facetween;

MatrixX3f random_vertices(Eigen::Index rows, unsigned seed) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> d(-100.0f, 100.0f);
    MatrixX3f m(rows, 3);
    for (Eigen::Index i = 0; i < m.size(); ++i)
        m.data()[i] = d(rng);
    return m;
}

/// Triangles of a grid-like mesh: neighbouring indices, as a real mesh's vertex order has
/// (random indices would measure cache misses that a model does not have).
MatrixX3i grid_triangles(Eigen::Index vertex_count) {
    const int columns = 64;
    const int rows = static_cast<int>(vertex_count / columns);
    MatrixX3i triangles(2 * (rows - 1) * (columns - 1), 3);
    int f = 0;
    for (int r = 0; r + 1 < rows; ++r) {
        for (int c = 0; c + 1 < columns; ++c) {
            const int i = r * columns + c;
            triangles.row(f++) << i, i + 1, i + columns + 1;
            triangles.row(f++) << i, i + columns + 1, i + columns;
        }
    }
    return triangles;
}

void BM_InterpolateVertices(benchmark::State& state) {
    const Eigen::Index n = state.range(0);
    const MatrixX3f a = random_vertices(n, 1), b = random_vertices(n, 2);
    MatrixX3f out(n, 3);
    float t = 0.0f;
    for (auto _ : state) {
        animate::interpolate_vertices(a, b, t, out);
        benchmark::DoNotOptimize(out.data());
        benchmark::ClobberMemory();
        t = t > 1.0f ? 0.0f : t + 0.01f;
    }
    state.SetBytesProcessed(state.iterations() * n * 3 * static_cast<int64_t>(sizeof(float)));
}

void BM_MemcpyVertices(benchmark::State& state) {
    const Eigen::Index n = state.range(0);
    const MatrixX3f a = random_vertices(n, 1);
    MatrixX3f out(n, 3);
    const std::size_t bytes = static_cast<std::size_t>(a.size()) * sizeof(float);
    for (auto _ : state) {
        std::memcpy(out.data(), a.data(), bytes);
        benchmark::DoNotOptimize(out.data());
        benchmark::ClobberMemory();
    }
    state.SetBytesProcessed(state.iterations() * static_cast<int64_t>(bytes));
}

void BM_ComputeNormals(benchmark::State& state) {
    const Eigen::Index n = state.range(0);
    const MatrixX3f a = random_vertices(n, 1);
    const MatrixX3i triangles = grid_triangles(n);
    const NormalComputer computer(triangles, n);
    MatrixX3f normals(n, 3);
    for (auto _ : state) {
        computer.compute(a, normals);
        benchmark::DoNotOptimize(normals.data());
        benchmark::ClobberMemory();
    }
    state.counters["triangles"] = static_cast<double>(triangles.rows());
}

void BM_InterpolatedFrame(benchmark::State& state) {
    const Eigen::Index n = state.range(0);
    const animate::MeshMorph morph(random_vertices(n, 1), random_vertices(n, 2), grid_triangles(n));
    MatrixX3f vertices(n, 3), normals(n, 3);
    float t = 0.0f;
    for (auto _ : state) {
        morph.evaluate(t, vertices, normals);
        benchmark::DoNotOptimize(normals.data());
        benchmark::ClobberMemory();
        t = t > 1.0f ? 0.0f : t + 0.01f;
    }
}

}  // namespace

BENCHMARK(BM_InterpolateVertices)->Arg(3448)->Arg(16759)->Arg(29587);
BENCHMARK(BM_MemcpyVertices)->Arg(3448)->Arg(16759)->Arg(29587);
BENCHMARK(BM_ComputeNormals)->Arg(3448)->Arg(16759)->Arg(29587)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_InterpolatedFrame)->Arg(3448)->Arg(16759)->Arg(29587)->Unit(benchmark::kMicrosecond);

BENCHMARK_MAIN();
