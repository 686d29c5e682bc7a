// facetween view OUT | facetween view A B: the interactive viewer (needs a display).

#ifdef FACETWEEN_HAS_VIEWER

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <optional>

#include "commands.hpp"
#include "facetween/core/error.hpp"
#include "facetween/io/scene.hpp"
#include "facetween/model/checksums.hpp"
#include "facetween/pipeline/morph_job.hpp"
#include "facetween/pipeline/prepare.hpp"
#include "facetween/viewer/viewer.hpp"
#include "signals.hpp"

namespace facetween::cli {
namespace {
namespace fs = std::filesystem;

struct ViewArgs {
    std::vector<std::string> inputs;
    std::string model_dir, easing = "linear", size;
    viewer::ViewerOptions options;
    int samples = 4;
    std::string view = "front";
    std::string shading;  ///< empty: relit where the scene has albedos, else photo
    bool no_texture = false;
};

/// "WxH" or "N" (square).
void parse_size(const std::string& text, int& width, int& height) {
    int w = 0, h = 0;
    char x = 0, rest = 0;
    const int n = std::sscanf(text.c_str(), "%d%c%d%c", &w, &x, &h, &rest);
    if (n == 1) {
        h = w;
    } else if (n != 3 || (x != 'x' && x != 'X')) {
        fail(ErrorKind::usage, "--size {}: expected WIDTHxHEIGHT or one number", text);
    }
    width = w;
    height = h;
}

int run_view(ViewArgs& args, const GlobalOptions& global) {
    viewer::ViewerOptions& options = args.options;
    options.easing = animate::parse_easing(args.easing);
    options.shading.samples = args.samples;
    options.textured = !args.no_texture;
    if (args.view == "front") {
        options.view = render::front_view;
    } else if (args.view == "side") {
        options.view = render::side_view;
    } else if (args.view == "photo") {
        options.view.photo = true;
    } else {
        char* end = nullptr;
        const double yaw = std::strtod(args.view.c_str(), &end);
        if (args.view.empty() || *end != 0 || !(yaw >= -180 && yaw <= 180))
            fail(ErrorKind::usage,
                 "--view {}: expected front, side, photo (view A B only) or a yaw in -180..180",
                 args.view);
        options.view = {yaw, 0.0};
    }
    if (!args.size.empty())
        parse_size(args.size, options.width, options.height);
    options.validate();
    if (args.inputs.size() != 1 && args.inputs.size() != 2)
        fail(ErrorKind::usage, "view: give OUT (a folder from 'facetween morph') or photos A B");
    if (options.view.photo && args.inputs.size() != 2)
        fail(ErrorKind::usage, "--view photo: needs the photos (view A B); {} holds no photo",
             args.inputs[0]);

    // The viewer needs a display: found out before reading OUT or the pipeline's work.
    const char* display = std::getenv("DISPLAY");
    if (!display || !*display)
        fail(ErrorKind::internal,
             "no display for the viewer (DISPLAY is not set); use 'facetween morph' for "
             "offscreen output");

    // The scene: read from OUT, or made in memory from photos A and B (nothing is written).
    io::Scene scene;
    std::optional<pipeline::PairResult> pair;
    if (args.inputs.size() == 2) {
        pipeline::PrepareOptions prepare;
        TerminalProgress progress(global);
        pipeline::Resources resources(args.model_dir, prepare.fit);
        detail(global, "{}", model::describe(resources.face_model().integrity));
        pair = pipeline::prepare(resources, {fs::path(args.inputs[0]), fs::path(args.inputs[1])},
                                 prepare, interruption_token(), progress);
        for (const std::string& warning : pair->warnings)
            note(global, "warning: {}", warning);
    } else {
        scene = io::read_scene(fs::path(args.inputs[0]) / "viewer");
    }
    const bool has_albedo = pair ? pair->scene.has_albedo() : scene.has_albedo();
    if (args.shading.empty())
        options.shading.shading = pipeline::default_shading(has_albedo);
    else
        validate_as_flags([&] { options.shading.shading = render::parse_shading(args.shading); },
                          {{"shading", "--shading"}});
    const viewer::ViewerStats stats =
        pair ? viewer::run_viewer(*pair, options) : viewer::run_viewer(std::move(scene), options);
    if (options.benchmark_seconds > 0) {
        fmt::print(
            "{} frames in {:.1f} s at {} x {}: {:.1f} frames per second, interpolation "
            "{:.2f} ms per frame\n",
            stats.frames, options.benchmark_seconds, options.width, options.height, stats.fps,
            stats.interpolation_ms);
    }
    if (!options.screenshot.empty())
        note(global, "wrote {}", options.screenshot.string());
    return 0;
}

}  // namespace

std::function<int()> setup_view(CLI::App& app, const GlobalOptions& global) {
    auto args = std::make_shared<ViewArgs>();
    app.add_option("INPUT", args->inputs,
                   "OUT (a folder written by 'facetween morph') or two photos A B (the pipeline "
                   "runs first, in memory: nothing is written)")
        ->required()
        ->expected(1, 2);
    app.add_option("--t", args->options.t, "start at this t in [0, 1] (default 0)");
    app.add_option("--screenshot", args->options.screenshot,
                   "render one frame at --t without the controls, save it as this PNG and exit");
    app.add_option("--size", args->size, "window size WIDTHxHEIGHT (default 1280x720)");
    app.add_option("--samples", args->samples,
                   "multisampling of still frames, 1..16 (default 4, as 'morph')");
    app.add_option("--easing", args->easing, "linear (default), smoothstep or ease-in-out");
    app.add_option("--seconds", args->options.seconds_per_way,
                   "seconds from A to B at speed 1 (default 2)");
    app.add_flag("--play", args->options.play, "start playing");
    app.add_option("--view", args->view,
                   "start view: front (default), side, a yaw in degrees, or photo (view A B: the "
                   "face in photo A)");
    app.add_flag("--wireframe", args->options.wireframe, "start with the wireframe");
    app.add_flag("--landmarks", args->options.landmarks, "start with the landmarks shown");
    app.add_flag("--no-texture", args->no_texture, "start untextured");
    app.add_option("--shading", args->shading,
                   "relit, studio or photo, as morph's --shading (default: relit where the "
                   "scene has albedos, else photo)");
    app.add_option("--playback-samples", args->options.playback_samples,
                   "multisampling while playing, 1..16 (default 1)");
    app.add_option("--playback-texture-size", args->options.playback_texture_size,
                   "texture morph size while playing, 0 = full (default 512; paused frames and "
                   "screenshots use the full texture)");
    app.add_option("--benchmark-seconds", args->options.benchmark_seconds,
                   "play this long, print the frame rate and exit");
    app.add_option("--model", args->model_dir, "model folder (for 'view A B')");
    app.footer(
        "Mouse: drag to orbit, right drag to pan, wheel to zoom. Keys: S screenshot, space "
        "play / pause, Esc quit.\n"
        "Exit codes: 0 ok, 2 usage, 3 bad OUT or photo, 4 no face, 5 model missing, 6 "
        "screenshot not writable, 1 other (e.g. no display).");
    return [args, &global] { return run_view(*args, global); };
}

}  // namespace facetween::cli

#endif  // FACETWEEN_HAS_VIEWER
