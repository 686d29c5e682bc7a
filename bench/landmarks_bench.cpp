// Face detection and 68-point landmark placement on real photos (dlib HOG + shape predictor).
//   build/bench/facetween_landmarks_bench [--benchmark_repetitions=5]

#include <benchmark/benchmark.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <string>

#include "facetween/io/image_io.hpp"
#include "facetween/landmarks/detector.hpp"

namespace {
namespace fs = std::filesystem;
using namespace facetween;

fs::path faces_dir() {
    if (const char* env = std::getenv("FACETWEEN_SHARED"); env && *env)
        return fs::path(env) / "faces";
    return fs::path(FACETWEEN_SHARED_DIR) / "faces";
}

const landmarks::LandmarkDetector& detector() {
    static const landmarks::LandmarkDetector instance;
    return instance;
}

const Image& photo(const char* relative) {
    static std::map<std::string, Image> cache;
    auto it = cache.find(relative);
    if (it == cache.end())
        it = cache.emplace(relative, io::load_image(faces_dir() / relative)).first;
    return it->second;
}

// Detection + 68 points, the whole landmarks stage of one photo.
void BM_DetectAndLandmarks(benchmark::State& state, const char* relative) {
    const Image& image = photo(relative);
    detector();  // the model is loaded once, outside the timing
    for (auto _ : state) {
        auto faces = detector().detect(image);
        if (faces.empty())
            state.SkipWithError("no face");
        benchmark::DoNotOptimize(faces);
    }
    state.counters["megapixels"] = image.width * image.height / 1e6;
}

// The 68 points alone, for a known box.
void BM_LandmarksOnly(benchmark::State& state, const char* relative) {
    const Image& image = photo(relative);
    const auto faces = detector().detect(image);
    if (faces.empty()) {
        state.SkipWithError("no face");
        return;
    }
    const Rect box = faces[0].landmarks.box;
    for (auto _ : state)
        benchmark::DoNotOptimize(detector().place_landmarks(image, box));
}

// Loading the 99 MB predictor (done once per process by the tool).
void BM_LoadPredictor(benchmark::State& state) {
    for (auto _ : state)
        benchmark::DoNotOptimize(landmarks::LandmarkDetector());
}

// Decoding the photo (part of the load stage).
void BM_LoadImage(benchmark::State& state, const char* relative) {
    for (auto _ : state)
        benchmark::DoNotOptimize(io::load_image(faces_dir() / relative));
}

BENCHMARK_CAPTURE(BM_DetectAndLandmarks, london_1350x1350, "pairs/london_001_neutral.jpg")
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_DetectAndLandmarks, webcam_1280x720, "pairs/webcam_B_neutral.jpg")
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_DetectAndLandmarks, tom_cruise_565x800, "dlib/Tom_Cruise_avp_2014_4.jpg")
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_LandmarksOnly, london_1350x1350, "pairs/london_001_neutral.jpg")
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_LoadPredictor)->Unit(benchmark::kMillisecond)->Iterations(3);
BENCHMARK_CAPTURE(BM_LoadImage, london_1350x1350, "pairs/london_001_neutral.jpg")
    ->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
