// facetween fit IMG [IMG...] -o OUT [--model DIR] [--landmarks FILE.pts...] [--no-refine]
// [--identity-prior W] [--overwrite]: joint fit of the morphable model to photos of one person
// (shared identity).

#include <filesystem>
#include <memory>

#include <nlohmann/json.hpp>

#include "commands.hpp"
#include "facetween/core/error.hpp"
#include "facetween/export/overlay.hpp"
#include "facetween/fit/fit.hpp"
#include "facetween/io/files.hpp"
#include "facetween/io/image_io.hpp"
#include "facetween/io/obj.hpp"
#include "facetween/io/pts.hpp"
#include "facetween/landmarks/detector.hpp"
#include "facetween/model/face_model.hpp"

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
    bool overwrite = false;
};

int run_fit(const FitArgs& args, const GlobalOptions& global) {
    if (!args.landmarks.empty() && args.landmarks.size() != args.images.size())
        fail(ErrorKind::usage,
             "--landmarks: {} files given for {} photos (one .pts per photo, in order)",
             args.landmarks.size(), args.images.size());
    // OUT claimed first (a second run into it fails at once); a failure anywhere after it
    // leaves nothing behind.
    const fs::path model_dir = model::find_model_dir(args.model);
    io::OutputFolderOptions folder;
    folder.overwrite = args.overwrite;
    folder.keep = {args.images.begin(), args.images.end()};
    folder.keep.insert(folder.keep.end(), args.landmarks.begin(), args.landmarks.end());
    folder.keep.push_back(model_dir);
    io::StagedDirectory out(args.output, folder);
    std::vector<Image> photos;
    for (const std::string& path : args.images)
        photos.push_back(load_photo(path, global));
    const model::FaceModel face = model::load_face_model(model_dir);
    detail(global, "{}", model::describe(face.integrity));

    std::vector<fit::PhotoInput> inputs;
    std::vector<std::size_t> faces_found;
    std::unique_ptr<landmarks::LandmarkDetector> detector;
    for (std::size_t i = 0; i < photos.size(); ++i) {
        if (!args.landmarks.empty()) {
            inputs.push_back(fit::make_photo_input(io::read_pts(args.landmarks[i]), photos[i].width,
                                                   photos[i].height));
            faces_found.push_back(1);
            continue;
        }
        if (!detector)
            detector = std::make_unique<landmarks::LandmarkDetector>();
        const landmarks::LargestFace found = detector->detect_largest(photos[i], args.images[i]);
        if (found.faces_found > 1)
            note(global, "found {} faces in {}; using the largest", found.faces_found,
                 args.images[i]);
        fit::PhotoInput input;
        input.landmarks = found.landmarks;
        input.image_width = photos[i].width;
        input.image_height = photos[i].height;
        inputs.push_back(input);
        faces_found.push_back(found.faces_found);
    }

    fit::FitOptions options;
    options.refine = !args.no_refine;
    options.identity_prior_weight = args.identity_prior;
    const fit::JointFit result = fit::Fitter(face, options).fit(inputs);

    nlohmann::json doc;
    doc["model"] = {{"dir", face.dir.string()}, {"vertices", face.model.vertex_count()}};
    doc["identity"] =
        std::vector<float>(result.identity.data(), result.identity.data() + result.identity.size());
    doc["iterations"] = result.iterations;
    doc["refined"] = options.refine;
    doc["identity_prior_weight"] = options.identity_prior_weight;
    doc["inputs"] = nlohmann::json::array();
    for (std::size_t i = 0; i < result.photos.size(); ++i) {
        const fit::PhotoFit& photo = result.photos[i];
        const std::string stem = fmt::format("photo_{}", i + 1);
        io::write_obj(out.path() / (stem + ".obj"), photo.mesh);
        io::save_image(out.path() / (stem + "_fit.png"),
                       exporter::draw_fit_overlay(photos[i], photo, inputs[i].landmarks));
        nlohmann::json entry;
        entry["path"] = args.images[i];
        entry["faces_found"] = faces_found[i];
        entry["mesh"] = stem + ".obj";
        entry["overlay"] = stem + "_fit.png";
        entry["landmarks"] = nlohmann::json::array();
        for (const auto& p : inputs[i].landmarks.points)
            entry["landmarks"].push_back({p.x(), p.y()});
        entry["pose"] = {{"yaw", photo.pose.yaw_deg},
                         {"pitch", photo.pose.pitch_deg},
                         {"roll", photo.pose.roll_deg}};
        entry["camera"] = {
            {"scale", photo.camera.scale},
            {"translation", {photo.camera.translation.x(), photo.camera.translation.y()}}};
        nlohmann::json expression = nlohmann::json::object();
        entry["expression"] = std::vector<float>(photo.expression.data(),
                                                 photo.expression.data() + photo.expression.size());
        for (Eigen::Index j = 0; j < photo.expression.size(); ++j)
            if (std::size_t(j) < face.model.blendshape_names.size())
                expression[face.model.blendshape_names[std::size_t(j)]] = photo.expression(j);
        entry["expression_names"] = expression;
        entry["fit"] = {{"landmark_error_px", photo.landmark_error_px},
                        {"nme", photo.nme},
                        {"nme_model", photo.nme_model},
                        {"correspondences", photo.correspondences.landmark.size()},
                        {"projected_landmarks", nlohmann::json::array()}};
        for (const auto& p : fit::projected_landmarks(photo))
            entry["fit"]["projected_landmarks"].push_back(p ? nlohmann::json{p->x(), p->y()}
                                                            : nlohmann::json(nullptr));
        doc["inputs"].push_back(entry);
        detail(global, "{}: nme {:.4f} (model only {:.4f}), yaw {:.1f} pitch {:.1f} roll {:.1f}",
               args.images[i], photo.nme, photo.nme_model, photo.pose.yaw_deg, photo.pose.pitch_deg,
               photo.pose.roll_deg);
    }
    io::write_text_atomic(out.path() / "fit.json", doc.dump(2) + "\n");
    out.commit();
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
