// facetween bench [--json] [--model DIR] [--photos A B] [--repetitions N]: the paper's Table 1
// (one interpolated mesh at the Surrey model's 3448, 16759 and 29587 vertices, against the memcpy
// bound, and the whole frame) and the cost of every stage of the job, as medians with their
// spread. The shared measuring code is pipeline/bench.hpp (also used by bench/*_bench.cpp).

#include <cstdlib>
#include <filesystem>
#include <memory>
#include <thread>

#include <nlohmann/json.hpp>

#include "commands.hpp"
#include "facetween/core/error.hpp"
#include "facetween/core/version.hpp"
#include "facetween/io/image_io.hpp"
#include "facetween/model/checksums.hpp"
#include "facetween/pipeline/bench.hpp"
#include "facetween/pipeline/morph_job.hpp"
#include "facetween/texture/extract.hpp"
#include "facetween/texture/fuse.hpp"

namespace facetween::cli {
namespace fs = std::filesystem;
namespace bench = pipeline::bench;

namespace {

struct BenchArgs {
    bool json = false;
    std::string model;
    std::vector<std::string> photos;
    int repetitions = 5;
};

/// Least wall time of one timed batch: calls shorter than this are repeated within a batch.
constexpr double batch_seconds = 0.02;

/// The London pair 001, the photos the figures in docs/BENCHMARKS.md are measured on: in the
/// shared data folder ($FACETWEEN_SHARED, else the one the build was configured with), else the
/// sample pair scripts/setup.sh caches (${XDG_CACHE_HOME:-~/.cache}/facetween/samples).
std::array<fs::path, 2> default_photos() {
    std::vector<fs::path> dirs;
    if (const char* env = std::getenv("FACETWEEN_SHARED"); env && *env)
        dirs.push_back(fs::path(env) / "faces" / "pairs");
#ifdef FACETWEEN_SHARED_DIR
    dirs.push_back(fs::path(FACETWEEN_SHARED_DIR) / "faces" / "pairs");
#endif
    if (const char* cache = std::getenv("XDG_CACHE_HOME"); cache && *cache)
        dirs.push_back(fs::path(cache) / "facetween" / "samples");
    else if (const char* home = std::getenv("HOME"); home && *home)
        dirs.push_back(fs::path(home) / ".cache" / "facetween" / "samples");
    std::string tried;
    for (const fs::path& dir : dirs) {
        std::array<fs::path, 2> pair{dir / "london_001_neutral.jpg", dir / "london_001_smile.jpg"};
        std::error_code ec;
        if (fs::exists(pair[0], ec) && fs::exists(pair[1], ec))
            return pair;
        tried += (tried.empty() ? "" : ", ") + dir.string();
    }
    fail(ErrorKind::input,
         "bench: the default photos london_001_neutral.jpg and london_001_smile.jpg were not found "
         "(looked in {}); pass --photos A B or run scripts/setup.sh",
         tried.empty() ? std::string("no data folder") : tried);
}

nlohmann::json spread_json(const bench::Spread& s) {
    return {{"median", s.median}, {"min", s.min}, {"max", s.max}};
}

nlohmann::json timing_json(const bench::Timing& t) {
    return {{"wall_ms", spread_json(t.wall_ms)},
            {"cpu_ms", spread_json(t.cpu_ms)},
            {"repetitions", t.wall_ms.count}};
}

/// "1.23 (1.20 .. 1.31)" with a precision that suits the magnitude.
std::string format_spread(const bench::Spread& s) {
    const auto number = [](double v) {
        if (v >= 100)
            return fmt::format("{:.0f}", v);
        if (v >= 1)
            return fmt::format("{:.2f}", v);
        return fmt::format("{:.4f}", v);
    };
    if (s.count <= 1)
        return number(s.median);
    return fmt::format("{} ({} .. {})", number(s.median), number(s.min), number(s.max));
}

/// The Table 1 row of one resolution.
struct Row {
    Eigen::Index vertices = 0, triangles = 0;
    std::string source;
    bench::Spread interpolation_ms, memcpy_ms, ratio;            // CPU time of this thread
    bench::Spread normals_ms, normals_memcpy_ms, normals_ratio;  // CPU time of this thread
    bench::Timing frame;                                         // wall and CPU
};

/// Interpolation and its memcpy bound, batch after batch in turns, so that both see the same
/// machine; the ratio is taken per pair of batches.
template <typename Work>
void time_against_memcpy(Work&& work, std::size_t traffic, int repetitions, bench::Spread& work_ms,
                         bench::Spread& memcpy_ms, bench::Spread& ratio) {
    bench::MemcpyBound bound(traffic);
    work();
    bound.run();
    std::vector<double> w, m, r;
    for (int i = 0; i < repetitions; ++i) {
        const double work_cpu = bench::time_batch(work, batch_seconds)[2];
        const double copy_cpu = bench::time_batch([&] { bound.run(); }, batch_seconds)[2];
        w.push_back(work_cpu);
        m.push_back(copy_cpu);
        r.push_back(copy_cpu > 0 ? work_cpu / copy_cpu : 0.0);
    }
    work_ms = bench::spread_of(w);
    memcpy_ms = bench::spread_of(m);
    ratio = bench::spread_of(r);
}

int run_bench(const BenchArgs& args, const GlobalOptions& global) {
    double load_average[3] = {0, 0, 0};
    if (getloadavg(load_average, 3) < 1)
        load_average[0] = -1;
    const std::array<fs::path, 2> photo_paths =
        args.photos.size() == 2 ? std::array<fs::path, 2>{args.photos[0], args.photos[1]}
                                : default_photos();
    std::array<Image, 2> photos{io::load_image(photo_paths[0]), io::load_image(photo_paths[1])};
    const int reps = args.repetitions;
    const pipeline::MorphOptions job;  // the job's defaults: textures of 1024, frames of 512

    // Stages, on the photos, as the job runs them (one photo where the job runs two in parallel).
    detail(global, "loading the detector and the model");
    std::unique_ptr<pipeline::Resources> resources;
    // Once: the detector (99 MB), the model files and the fitter's precomputation.
    const auto load_once = bench::time_batch(
        [&] { resources = std::make_unique<pipeline::Resources>(args.model, job.fit); }, 0.0);
    bench::Timing load_timing;
    load_timing.wall_ms = bench::spread_of({load_once[0]});
    load_timing.cpu_ms = bench::spread_of({load_once[1]});
    detail(global, "{}", model::describe(resources->face_model().integrity));

    detail(global, "the job's stages on {} and {}", photo_paths[0].string(),
           photo_paths[1].string());
    bench::PreparedPair pair = bench::prepare_pair(
        *resources, photos, {photo_paths[0].string(), photo_paths[1].string()}, job.texture_size);
    // Each stage again, timed, on the outputs of the one before (photo A where the job runs both
    // photos in parallel).
    const bench::Timing detect = bench::time_calls(
        [&] { resources->detector().detect_largest(photos[0], photo_paths[0].string()); }, reps,
        batch_seconds);
    const bench::Timing fit_timing = bench::time_calls(
        [&] { pair.fit = resources->fitter().fit(pair.inputs); }, reps, batch_seconds);
    const texture::UvRaster& raster = resources->uv_raster(job.texture_size);
    texture::ExtractOptions extract_options;
    extract_options.size = job.texture_size;
    const bench::Timing extraction = bench::time_calls(
        [&] {
            pair.extracted[0] =
                texture::extract_texture(photos[0], pair.fit.photos[0].mesh,
                                         pair.fit.photos[0].camera, raster, extract_options);
        },
        reps, batch_seconds);
    // The fusion (mostly inpainting) is slow and has no per-frame role: timed once.
    const auto fusion_once = bench::time_batch(
        [&] {
            pair.fused = texture::fuse_textures(pair.extracted[0], pair.extracted[1], raster,
                                                resources->symmetry(), pair.fit.photos[0].mesh);
        },
        0.0);
    bench::Timing fusion;
    fusion.wall_ms = bench::spread_of({fusion_once[0]});
    fusion.cpu_ms = bench::spread_of({fusion_once[1]});

    render::RenderOptions render_options = job.render;
    render_options.width = render_options.height = job.size;
    render_options.samples = job.animation_samples;

    // Table 1: every resolution, the same photos' identity and expressions.
    std::vector<Row> rows;
    bench::Timing texture_morph, render_timing;
    std::string gl_renderer;
    const model::FaceModel& base = resources->face_model();
    for (const Eigen::Index n : bench::table1_vertex_counts) {
        detail(global, "{} vertices", n);
        Row row;
        bench::ModelAtResolution model = bench::model_at_resolution(base, n);
        row.source = model.source;
        bench::FrameWorkload work(bench::frame_inputs(pair, model.model), render_options);
        row.vertices = work.vertex_count();
        row.triangles = work.triangle_count();
        float t = 0;
        const auto next_t = [&t] {
            t = t >= 1.0f ? 0.0f : t + 1.0f / 64.0f;
            return t;
        };
        time_against_memcpy([&] { work.interpolate(next_t()); },
                            bench::interpolation_bytes(row.vertices), reps, row.interpolation_ms,
                            row.memcpy_ms, row.ratio);
        time_against_memcpy([&] { work.interpolate_with_normals(next_t()); },
                            bench::interpolation_with_normals_bytes(row.vertices, row.triangles),
                            reps, row.normals_ms, row.normals_memcpy_ms, row.normals_ratio);
        row.frame = bench::time_calls([&] { work.frame(next_t()); }, reps, batch_seconds);
        if (rows.empty()) {
            texture_morph =
                bench::time_calls([&] { work.morph_texture(next_t()); }, reps, batch_seconds);
            render_timing = bench::time_calls([&] { work.render(); }, reps, batch_seconds);
            gl_renderer = work.gl_renderer();
        }
        rows.push_back(std::move(row));
    }

    const std::vector<std::pair<std::string, bench::Timing>> stages{
        {"load", load_timing},      {"detect_landmarks", detect},
        {"fit", fit_timing},        {"texture_extraction", extraction},
        {"texture_fusion", fusion}, {"texture_morph", texture_morph},
        {"render", render_timing},  {"per_frame", rows.front().frame},
    };

    if (args.json) {
        nlohmann::json doc;
        doc["version"] = fmt::format("{} (git {})", version_string, git_revision);
        doc["repetitions"] = reps;
        doc["load_average"] = load_average[0];
        doc["hardware_threads"] = std::thread::hardware_concurrency();
        doc["renderer"] = gl_renderer;
        doc["photos"] = {photo_paths[0].string(), photo_paths[1].string()};
        doc["texture_size"] = job.texture_size;
        doc["render_size"] = job.size;
        doc["interpolation"] = nlohmann::json::array();
        for (const Row& row : rows) {
            const double ms = row.interpolation_ms.median;
            doc["interpolation"].push_back({
                {"vertices", row.vertices},
                {"triangles", row.triangles},
                {"model", row.source},
                {"ms_per_frame", ms},
                {"fps", ms > 0 ? 1e3 / ms : 0.0},
                {"ratio_to_memcpy", row.ratio.median},
                {"memcpy_ms", row.memcpy_ms.median},
                {"spread",
                 {{"ms_per_frame", spread_json(row.interpolation_ms)},
                  {"memcpy_ms", spread_json(row.memcpy_ms)},
                  {"ratio_to_memcpy", spread_json(row.ratio)}}},
                {"with_normals",
                 {{"ms_per_frame", row.normals_ms.median},
                  {"ratio_to_memcpy", row.normals_ratio.median},
                  {"memcpy_ms", row.normals_memcpy_ms.median},
                  {"spread", spread_json(row.normals_ms)}}},
                {"frame", timing_json(row.frame)},
                {"frame_fps", row.frame.wall_ms.median > 0 ? 1e3 / row.frame.wall_ms.median : 0.0},
            });
        }
        doc["stages"] = nlohmann::json::object();
        for (const auto& [name, timing] : stages)
            doc["stages"][name] = timing_json(timing);
        fmt::print("{}\n", doc.dump(2));
        return 0;
    }

    fmt::print("facetween bench: medians (min .. max) of {} repetitions; load average {:.2f}; {}\n",
               reps, load_average[0], gl_renderer);
    fmt::print("photos: {} and {}\n\n", photo_paths[0].string(), photo_paths[1].string());
    fmt::print(
        "Table 1: one interpolated mesh (CPU ms; memcpy bound: a copy of the same traffic)\n");
    fmt::print("{:>8}  {:<28} {:>9}  {:<26} {:<28} {:<10}\n", "vertices", "ms per frame",
               "frames/s", "ratio to memcpy", "+ normals: ms per frame", "ratio");
    for (const Row& row : rows) {
        const double ms = row.interpolation_ms.median;
        fmt::print("{:>8}  {:<28} {:>9.0f}  {:<26} {:<28} {:.1f}\n", row.vertices,
                   format_spread(row.interpolation_ms), ms > 0 ? 1e3 / ms : 0.0,
                   format_spread(row.ratio), format_spread(row.normals_ms),
                   row.normals_ratio.median);
    }
    for (const Row& row : rows)
        fmt::print("  {} vertices ({} triangles): {}\n", row.vertices, row.triangles, row.source);
    fmt::print("\nWhole frame: interpolation + normals + texture morph at {} + render at {}\n",
               job.texture_size, job.size);
    fmt::print("{:>8}  {:<28} {:<28} {}\n", "vertices", "wall ms", "CPU ms, all threads",
               "frames/s (wall)");
    for (const Row& row : rows) {
        fmt::print("{:>8}  {:<28} {:<28} {:.1f}\n", row.vertices, format_spread(row.frame.wall_ms),
                   format_spread(row.frame.cpu_ms),
                   row.frame.wall_ms.median > 0 ? 1e3 / row.frame.wall_ms.median : 0.0);
    }
    fmt::print("\nStages (ms per call)        {:<28} {:<28}\n", "wall", "CPU, all threads");
    for (const auto& [name, timing] : stages) {
        fmt::print("  {:<25} {:<28} {:<28}{}\n", name, format_spread(timing.wall_ms),
                   format_spread(timing.cpu_ms), timing.wall_ms.count <= 1 ? " (once)" : "");
    }
    return 0;
}

}  // namespace

std::function<int()> setup_bench(CLI::App& app, const GlobalOptions& global) {
    auto args = std::make_shared<BenchArgs>();
    app.add_flag("--json", args->json, "print the figures as JSON on stdout");
    app.add_option("--model", args->model,
                   "folder of the model files; its sfm_shape_16759.bin / sfm_shape_29587.bin are "
                   "used where present, else the 3448-vertex model is subdivided (default: "
                   "$FACETWEEN_DATA, the user cache, the installed share folder)");
    app.add_option("--photos", args->photos,
                   "the two photos of the stage timings (default: London pair 001 of the shared "
                   "data folder, $FACETWEEN_SHARED)")
        ->expected(2);
    app.add_option("--repetitions", args->repetitions,
                   "timed repetitions of each measurement (median and spread over them)")
        ->check(CLI::Range(1, 1000));
    app.footer(
        "Exit codes: 0 ok, 2 usage, 3 a photo missing or unreadable, 4 no face, 5 model data "
        "missing or corrupt, 1 no OpenGL.");
    return [args, &global] { return run_bench(*args, global); };
}

}  // namespace facetween::cli
