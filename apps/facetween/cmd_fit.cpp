// facetween fit IMG [IMG...] -o OUT [--model DIR] [--landmarks FILE.pts...] [--no-refine]
// [--identity-prior W] [--overwrite]: joint fit of the morphable model to photos of one person
// (shared identity).

#include <filesystem>
#include <memory>

#include "commands.hpp"
#include "facetween/core/error.hpp"
#include "facetween/model/checksums.hpp"
#include "facetween/pipeline/fit_job.hpp"
#include "signals.hpp"

namespace facetween::cli {
namespace fs = std::filesystem;

namespace {

struct FitArgs {
    std::vector<std::string> images;
    std::vector<std::string> landmarks;
    std::string output;
    std::string model;
    bool no_refine = false;
    double identity_prior = fit::FitOptions{}.identity_prior_weight;
    std::string camera = "auto";
    double focal_mm = 0;
    bool overwrite = false;
};

int run_fit(const FitArgs& args, const GlobalOptions& global) {
    pipeline::FitJobOptions options;
    options.fit.refine = !args.no_refine;
    options.fit.identity_prior_weight = args.identity_prior;
    validate_as_flags([&] { options.fit.camera = fit::parse_camera_choice(args.camera); },
                      {{"camera", "--camera"}});
    options.fit.focal_35mm = args.focal_mm;
    options.landmarks = {args.landmarks.begin(), args.landmarks.end()};
    options.model_dir = args.model;
    options.force = args.overwrite;
    const std::vector<fs::path> photos(args.images.begin(), args.images.end());
    validate_as_flags([&] { options.validate(photos.size()); },
                      {{"landmarks", "--landmarks"},
                       {"fit: identity_prior_weight", "--identity-prior"},
                       {"fit: focal_35mm", "--focal-mm"}});
    const pipeline::FitJobResult result =
        pipeline::run_fit(photos, args.output, options, interruption_token());
    detail(global, "{}", model::describe(result.integrity));
    for (const std::string& warning : result.warnings)
        note(global, "warning: {}", warning);
    for (std::size_t i = 0; i < result.fit.photos.size(); ++i) {
        const fit::PhotoFit& photo = result.fit.photos[i];
        detail(global, "{}: nme {:.4f} (model only {:.4f}), yaw {:.1f} pitch {:.1f} roll {:.1f}",
               args.images[i], photo.nme, photo.nme_model, photo.pose.yaw_deg, photo.pose.pitch_deg,
               photo.pose.roll_deg);
        if (photo.camera.perspective())
            detail(global, "{}: pinhole at {:.0f} mm, focal length {:.0f} px ({})", args.images[i],
                   photo.camera.distance(), photo.camera.focal_px(),
                   fit::focal_source_name(photo.focal_source));
    }
    return 0;
}

}  // namespace

std::function<int()> setup_fit(CLI::App& app, const GlobalOptions& global) {
    auto args = std::make_shared<FitArgs>();
    app.add_option("IMG", args->images, "photos of one person (JPEG, PNG, GIF, BMP, TIFF, WebP)")
        ->required();
    app.add_option("-o,--output", args->output,
                   "output folder (photo_N.obj/.mtl, photo_N_fit.png, fit.json)")
        ->required();
    app.add_option("--model", args->model,
                   "folder of the model files (default: $FACETWEEN_DATA, the user cache, "
                   "the installed share folder)");
    app.add_option(
        "--landmarks", args->landmarks,
        "use these .pts files (one per photo, in order) instead of detecting the landmarks");
    app.add_flag("--no-refine", args->no_refine,
                 "keep the pure model meshes (no refinement onto the landmarks)");
    add_identity_prior_option(app, args->identity_prior);
    add_camera_options(app, args->camera, args->focal_mm);
    app.add_flag(
        "--force,--overwrite", args->overwrite,
        "replace OUT when it exists (only a folder facetween wrote, holding nothing else)");
    app.footer(
        "Exit codes: 0 ok, 2 usage, 3 bad input file or landmarks, 4 no face, 5 model data missing "
        "or corrupt, "
        "6 output not writable.");
    return [args, &global] { return run_fit(*args, global); };
}

}  // namespace facetween::cli
