// facetween morph A B -o OUT [options]: the main job.

#include <chrono>
#include <filesystem>
#include <memory>

#include "commands.hpp"
#include "facetween/core/error.hpp"
#include "facetween/io/files.hpp"
#include "facetween/model/checksums.hpp"
#include "facetween/model/face_model.hpp"
#include "facetween/pipeline/morph_job.hpp"
#include "memory.hpp"
#include "signals.hpp"

namespace facetween::cli {
namespace {

struct MorphArgs {
    std::string a, b, out, model_dir;
    std::string identity = "shared";
    std::string easing = "linear";
    std::string views = "front,side";
    std::string shading;  ///< empty: relit, or photo with --no-light
    std::string transfer = "auto";
    std::string camera = "auto";
    std::string photo = "a";
    pipeline::MorphOptions options;
    bool no_video = false, no_gif = false, no_glb = false, no_meshes = false, no_refine = false,
         no_light = false, no_eyes = false, no_mouth = false;
};

/// --views TEXT through render::parse_views, its message naming the flag.
std::vector<render::View> parse_views(const std::string& text) {
    try {
        return render::parse_views(text);
    } catch (const Error& e) {
        fail(ErrorKind::usage, "--views {}: {}", text, e.what());
    }
}

/// -v: the job's own thread from start to end, what it waited on, and the other threads' work.
void print_critical_path(const GlobalOptions& global, double resources_ms,
                         const pipeline::Timings& t) {
    const double prepare = t.load + t.detect + t.landmarks + t.fit + t.texture;
    const double frames = t.total - prepare - t.encoder_tail - t.stills_tail;
    detail(global,
           "critical path (ms): model and predictor {:.0f} (before the job) -> load, detect, "
           "landmarks, fit, texture {:.0f} -> the scene, its parts and the frames {:.0f} (render "
           "{:.0f}, texture morph "
           "{:.0f}, {:.0f} waiting for the encoder) -> the encoder finishing {:.0f} -> the stills "
           "{:.0f} -> report.json and the file list {:.0f}; beside it the encoder and the stills "
           "worked {:.0f}",
           resources_ms, prepare, frames, t.render, t.morph, t.wait_encoder, t.encoder_tail,
           t.stills_tail, t.report, t.encode);
}

int run_morph(MorphArgs& args, const GlobalOptions& global) {
    pipeline::MorphOptions& options = args.options;
    validate_as_flags([&] { options.identity = pipeline::parse_identity_mode(args.identity); },
                      {{"identity", "--identity"}});
    validate_as_flags([&] { options.fit.camera = fit::parse_camera_choice(args.camera); },
                      {{"camera", "--camera"}});
    options.easing = animate::parse_easing(args.easing);
    options.views = parse_views(args.views);
    try {
        options.in_photo.photo = pipeline::parse_photo_choice(args.photo);
    } catch (const Error& e) {
        fail(ErrorKind::usage, "--photo {}: {}", args.photo, e.what());
    }
    options.video = !args.no_video;
    options.gif = !args.no_gif;
    options.glb = !args.no_glb;
    options.meshes = !args.no_meshes;
    options.fit.refine = !args.no_refine;
    options.light.enabled = !args.no_light;
    options.eyes = !args.no_eyes;
    options.mouth = !args.no_mouth;
    validate_as_flags([&] { options.light.transfer = texture::parse_transfer(args.transfer); },
                      {{"transfer", "--transfer"}});
    if (args.shading.empty())
        options.render.shading = pipeline::default_shading(options.light.enabled);
    else
        validate_as_flags([&] { options.render.shading = render::parse_shading(args.shading); },
                          {{"shading", "--shading"}});
    validate_as_flags([&] { options.validate(); },
                      {{"frames", "--frames"},
                       {"fps", "--fps"},
                       {"size", "--size"},
                       {"texture_size", "--texture-size"},
                       {"texture size", "--texture-size"},
                       {"views", "--views"},
                       {"shading", "--shading"},
                       {"fit: identity_prior_weight", "--identity-prior"},
                       {"fit: focal_35mm", "--focal-mm"}});

    // A bad OUT is refused before the models load (run_morph checks it again, and claims it).
    io::OutputFolderOptions folder;
    folder.overwrite = options.force;
    folder.keep = {args.a, args.b, model::find_model_dir(args.model_dir)};
    io::check_output_folder(args.out, folder);

    TerminalProgress progress(global);
    const auto resources_start = std::chrono::steady_clock::now();
    pipeline::Resources resources(args.model_dir, options.fit);
    const double resources_ms = std::chrono::duration<double, std::milli>(
                                    std::chrono::steady_clock::now() - resources_start)
                                    .count();
    detail(global, "{}", model::describe(resources.face_model().integrity));
    detail(global, "{}", describe_memory());
    const pipeline::MorphResult result = pipeline::run_morph(
        resources, args.a, args.b, args.out, options, progress, interruption_token());
    for (const std::string& warning : result.warnings)
        note(global, "warning: {}", warning);
    note(global,
         "wrote {} ({} files): NME of the model fit {:.4f} / {:.4f}, texture coverage {:.3f}, "
         "{:.2f} s",
         result.out.string(), result.files.size(), result.nme_model[0], result.nme_model[1],
         result.coverage, result.timings.total / 1000.0);
    const pipeline::Timings& t = result.timings;
    detail(global,
           "timings (ms): load {:.0f}, detect {:.0f}, landmarks {:.0f}, fit {:.1f}, texture "
           "{:.0f}, morph {:.0f}, "
           "render {:.0f}, encode {:.0f}, total {:.0f}",
           t.load, t.detect, t.landmarks, t.fit, t.texture, t.morph, t.render, t.encode, t.total);
    print_critical_path(global, resources_ms, t);
    return 0;
}

}  // namespace

std::function<int()> setup_morph(CLI::App& app, const GlobalOptions& global) {
    auto args = std::make_shared<MorphArgs>();
    app.add_option("A", args->a, "photo of the first expression")->required();
    app.add_option("B", args->b, "photo of the second expression")->required();
    app.add_option("-o,--output", args->out, "output folder (must not exist unless --force)")
        ->required();
    app.add_option(
        "--identity", args->identity,
        "shared: one person, only the expression changes (default); separate: each photo its own "
        "identity, as in the paper (also morphs one person into another)");
    app.add_option("--frames", args->options.frames, "frames of the animation (default 60)");
    app.add_option("--fps", args->options.fps, "frames per second of MP4 and GIF (default 30)");
    app.add_option("--size", args->options.size, "rendered view size in pixels (default 512)");
    app.add_option("--texture-size", args->options.texture_size,
                   "texture size in texels, 256..4096 (default 1024)");
    app.add_option("--easing", args->easing, "linear (as in the paper), smoothstep or ease-in-out");
    app.add_flag("--ping-pong", args->options.ping_pong, "animate A -> B -> A");
    app.add_option("--views", args->views,
                   "views, comma-separated: front, side (yaw 60), a yaw in degrees, or photo (the "
                   "face in the photo itself, hair and background kept)");
    app.add_option("--photo", args->photo,
                   "the photo view's photo: a (default; its frame at t = 0 is photo A) or b");
    app.add_flag("--photo-light-follows", args->options.in_photo.light_follows,
                 "the photo view's light turns towards the other photo's with t (relit)");
    app.add_flag("--no-video", args->no_video, "do not write morph.mp4");
    app.add_flag("--no-gif", args->no_gif, "do not write morph.gif");
    app.add_flag("--no-glb", args->no_glb, "do not write morph.glb");
    app.add_flag("--no-meshes", args->no_meshes, "do not write meshes/");
    app.add_flag("--no-refine", args->no_refine,
                 "meshes are pure model instances (no landmark refinement)");
    app.add_option("--shading", args->shading,
                   "relit (default: the albedo under each photo's light, turning from A's to "
                   "B's), studio (the albedo under a neutral studio light) or photo (the photos' "
                   "textures under the Phong light; the default with --no-light)");
    app.add_flag("--no-light", args->no_light,
                 "fuse the photos' colours as they are (no light estimate, no albedo)");
    app.add_flag("--no-eyes", args->no_eyes,
                 "no eyeballs: the eyes stay painted on the closed surface of the model");
    app.add_flag("--no-mouth", args->no_mouth,
                 "no mouth cavity, teeth or tongue: a flat cap closes the lips' opening");
    app.add_option("--transfer", args->transfer,
                   "the photos' values: auto (default: sRGB unless the pair's light is explained "
                   "far better by values proportional to light), srgb or linear (machine-vision "
                   "and scientific cameras)");
    add_identity_prior_option(app, args->options.fit.identity_prior_weight);
    add_camera_options(app, args->camera, args->options.fit.focal_35mm);
    app.add_option("--model", args->model_dir,
                   "folder with the Surrey Face Model files (default: the lookup in README)");
    app.add_flag("--force", args->options.force,
                 "replace OUT if it exists (only a folder facetween wrote, holding nothing else)");
    app.footer(
        "Writes OUT/report.json, sheet.png, morph.mp4, morph.gif, morph.glb, meshes/, "
        "landmarks_a/b.png, fit_a/b.png.\n"
        "Exit codes: 0 ok, 2 usage, 3 bad input file, 4 no face, 5 model missing, 6 OUT not "
        "writable, "
        "1 other (e.g. no OpenGL), 130 / 143 stopped by SIGINT / SIGTERM (OUT left as it was).");
    return [args, &global] { return run_morph(*args, global); };
}

}  // namespace facetween::cli
