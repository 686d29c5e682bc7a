// facetween bench [--json] [--model DIR] [--photos A B] [--repetitions N]: the paper's Table 1
// (one interpolated mesh at the Surrey model's 3448, 16759 and 29587 vertices, against the memcpy
// bound, and the whole frame) and the cost of every stage of the job, as medians with their
// spread. The shared measuring code is bench/harness (also used by bench/*_bench.cpp).

#include <cstdlib>
#include <filesystem>
#include <functional>
#include <memory>
#include <thread>

#include <nlohmann/json.hpp>

#include "bench_harness.hpp"
#include "commands.hpp"
#include "facetween/core/error.hpp"
#include "facetween/core/version.hpp"
#include "facetween/io/image_io.hpp"
#include "facetween/model/checksums.hpp"
#include "facetween/pipeline/morph_job.hpp"
#include "facetween/pipeline/prepare.hpp"
#include "facetween/texture/extract.hpp"
#include "facetween/texture/fuse.hpp"

namespace facetween::cli {
namespace fs = std::filesystem;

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
    Eigen::Index vertices = 0, triangles = 0;  ///< the model's resolution (the table's row)
    Eigen::Index drawn_vertices = 0;           ///< with the eyes' and the mouth's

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

using Stages = std::vector<std::pair<std::string, bench::Timing>>;

/// A slow call timed once.
bench::Timing time_once(const std::function<void()>& fn) {
    const auto once = bench::time_batch(fn, 0.0);
    bench::Timing timing;
    timing.wall_ms = bench::spread_of({once[0]});
    timing.cpu_ms = bench::spread_of({once[1]});
    return timing;
}

/// The job's first half, pipeline::prepare() on the photos, as a whole and stage by stage (the
/// stage functions prepare() is made of), plus the library calls of one photo inside them.
Stages measure_stages(pipeline::Resources& resources, pipeline::PairResult& pair,
                      const std::array<fs::path, 2>& paths, const pipeline::MorphOptions& job,
                      int reps) {
    Stages stages;
    const bench::Timing whole = bench::time_calls(
        [&] { pair = pipeline::prepare(resources, paths, job); }, reps, batch_seconds);
    stages.emplace_back(
        "detect_landmarks",
        bench::time_calls(
            [&] { resources.detector().detect_largest(pair.photos[0].photo, pair.photos[0].name); },
            reps, batch_seconds));
    stages.emplace_back(
        "landmarks_pair",
        bench::time_calls([&] { pipeline::find_landmarks(resources, pair); }, reps, batch_seconds));
    stages.emplace_back("fit", bench::time_calls([&] { pipeline::fit_pair(resources, pair); }, reps,
                                                 batch_seconds));
    const texture::UvRaster& raster = resources.uv_raster(job.texture_size);
    texture::ExtractOptions extract = job.extract;
    extract.size = job.texture_size;
    const pipeline::PhotoResult& a = pair.photos[0];
    stages.emplace_back(
        "texture_extraction",
        bench::time_calls(
            [&] { texture::extract_texture(a.photo, a.fit.mesh, a.fit.camera, raster, extract); },
            reps, batch_seconds));
    // The fusion (mostly inpainting) is slow and has no per-frame role: timed once.
    stages.emplace_back("texture_fusion", time_once([&] {
                            texture::fuse_textures(pair.photos[0].extracted,
                                                   pair.photos[1].extracted, raster,
                                                   resources.symmetry(), a.fit.mesh, job.fuse);
                        }));
    stages.emplace_back("textures_pair",
                        time_once([&] { pipeline::make_textures(resources, pair); }));
    stages.emplace_back("prepare", whole);
    return stages;
}

/// The photo view at the photo's own size (London 001: 1350 x 1350): the face rendered through
/// photo A's camera, then composited into the photo (warp, matte, blend), for frames at t spread
/// over [0, 1] whose mesh and texture are made beforehand (the per-frame work of every view).
/// Timed with the stills' sampling ("in_photo_WxH") and with the animation's as a job of
/// `--size` the photo's height would render its animation frames ("..._animation"), then the
/// composite alone.
void measure_in_photo(const pipeline::PairResult& pair, const pipeline::MorphOptions& job, int reps,
                      Stages& stages) {
    const pipeline::FrameEngine engine(pair.scene, 0, job.texture_morph, job.render.shading);
    pipeline::MorphOptions at_photo_size = job;
    at_photo_size.size = pair.photos[std::size_t(job.in_photo.photo)].photo.height;
    std::vector<pipeline::Frame> frames(8);
    for (std::size_t i = 0; i < frames.size(); ++i)
        engine.frame(float(i) / float(frames.size() - 1), frames[i]);
    std::size_t next = 0;
    Image out;
    for (const bool animation : {false, true}) {
        pipeline::InPhotoView view(
            pair, engine, job.in_photo,
            animation ? at_photo_size.animation_render_options() : job.still_render_options(), 0);
        stages.emplace_back(fmt::format("in_photo_{}x{}{}", view.width(), view.height(),
                                        animation ? "_animation" : ""),
                            bench::time_calls(
                                [&] {
                                    view.render(frames[next], out);
                                    next = (next + 1) % frames.size();
                                },
                                reps, batch_seconds));
        if (animation)
            continue;
        std::vector<Image> faces(frames.size());
        std::vector<morph::ProjectedPoints> points(frames.size());
        for (std::size_t i = 0; i < frames.size(); ++i) {
            faces[i] = view.face(frames[i]);
            view.project(frames[i], points[i]);
        }
        stages.emplace_back("in_photo_composite", bench::time_calls(
                                                      [&] {
                                                          view.composite().frame(faces[next],
                                                                                 points[next], out);
                                                          next = (next + 1) % frames.size();
                                                      },
                                                      reps, batch_seconds));
    }
}

/// Table 1: every resolution, the same photos' identity and expressions, through the job's
/// frame engine. The texture morph and the render are timed on the first.
std::vector<Row> measure_rows(const pipeline::Resources& resources,
                              const pipeline::PairResult& pair, const pipeline::MorphOptions& job,
                              int reps, Stages& stages, std::string& gl_renderer,
                              const GlobalOptions& global) {
    std::vector<Row> rows;
    for (const Eigen::Index n : bench::table1_vertex_counts) {
        detail(global, "{} vertices", n);
        Row row;
        const bench::ModelAtResolution model =
            bench::model_at_resolution(resources.face_model(), n);
        row.source = model.source;
        bench::FrameWorkload work(bench::scene_at_resolution(pair, model.model),
                                  bench::frame_render_options(job));
        row.vertices = model.model.vertex_count();
        row.drawn_vertices = work.vertex_count();
        row.triangles = work.triangle_count();
        float t = 0;
        const auto next_t = [&t] {
            t = t >= 1.0f ? 0.0f : t + 1.0f / 64.0f;
            return t;
        };
        time_against_memcpy([&] { work.interpolate(next_t()); },
                            bench::interpolation_bytes(row.drawn_vertices), reps,
                            row.interpolation_ms, row.memcpy_ms, row.ratio);
        time_against_memcpy(
            [&] { work.interpolate_with_normals(next_t()); },
            bench::interpolation_with_normals_bytes(row.drawn_vertices, row.triangles), reps,
            row.normals_ms, row.normals_memcpy_ms, row.normals_ratio);
        row.frame = bench::time_calls([&] { work.frame(next_t()); }, reps, batch_seconds);
        if (rows.empty()) {
            stages.emplace_back(
                "texture_morph",
                bench::time_calls([&] { work.morph_texture(next_t()); }, reps, batch_seconds));
            stages.emplace_back("render",
                                bench::time_calls([&] { work.render(); }, reps, batch_seconds));
            gl_renderer = work.gl_renderer();
        }
        rows.push_back(std::move(row));
    }
    stages.emplace_back("per_frame", rows.front().frame);
    measure_in_photo(pair, job, reps, stages);
    return rows;
}

void print_json(const std::vector<Row>& rows, const Stages& stages, const BenchArgs& args,
                const std::array<fs::path, 2>& photo_paths, const pipeline::MorphOptions& job,
                double load_average, const std::string& gl_renderer) {
    nlohmann::json doc;
    doc["version"] = fmt::format("{} (git {})", version_string, git_revision);
    doc["repetitions"] = args.repetitions;
    doc["load_average"] = load_average;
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
            {"drawn_vertices", row.drawn_vertices},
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
}

void print_text(const std::vector<Row>& rows, const Stages& stages, const BenchArgs& args,
                const std::array<fs::path, 2>& photo_paths, const pipeline::MorphOptions& job,
                double load_average, const std::string& gl_renderer) {
    fmt::print("facetween bench: medians (min .. max) of {} repetitions; load average {:.2f}; {}\n",
               args.repetitions, load_average, gl_renderer);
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
}

int run_bench(const BenchArgs& args, const GlobalOptions& global) {
    double load_average[3] = {0, 0, 0};
    if (getloadavg(load_average, 3) < 1)
        load_average[0] = -1;
    const std::array<fs::path, 2> photo_paths =
        args.photos.size() == 2 ? std::array<fs::path, 2>{args.photos[0], args.photos[1]}
                                : default_photos();
    const pipeline::MorphOptions job;  // the job's defaults: textures of 1024, frames of 512

    detail(global, "loading the detector and the model");
    std::unique_ptr<pipeline::Resources> resources;
    // Once: the detector (99 MB), the model files and the fitter's precomputation.
    Stages stages{{"load", time_once([&] {
                       resources = std::make_unique<pipeline::Resources>(args.model, job.fit);
                   })}};
    detail(global, "{}", model::describe(resources->face_model().integrity));
    detail(global, "the job's stages on {} and {}", photo_paths[0].string(),
           photo_paths[1].string());
    pipeline::PairResult pair;
    for (auto& stage : measure_stages(*resources, pair, photo_paths, job, args.repetitions))
        stages.push_back(std::move(stage));
    std::string gl_renderer;
    const std::vector<Row> rows =
        measure_rows(*resources, pair, job, args.repetitions, stages, gl_renderer, global);
    if (args.json)
        print_json(rows, stages, args, photo_paths, job, load_average[0], gl_renderer);
    else
        print_text(rows, stages, args, photo_paths, job, load_average[0], gl_renderer);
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
