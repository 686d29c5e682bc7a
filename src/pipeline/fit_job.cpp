#include "facetween/pipeline/fit_job.hpp"

#include "camera_json.hpp"

#include <memory>

#include <nlohmann/json.hpp>

#include "facetween/core/error.hpp"
#include "facetween/export/overlay.hpp"
#include "facetween/io/files.hpp"
#include "facetween/io/image_io.hpp"
#include "facetween/io/obj.hpp"
#include "facetween/io/pts.hpp"
#include "facetween/landmarks/detector.hpp"
#include "facetween/model/face_model.hpp"

namespace facetween::pipeline {
namespace fs = std::filesystem;

namespace {

/// fit.json's entry of photo `i`.
nlohmann::json photo_json(const fs::path& path, std::size_t faces_found, const std::string& stem,
                          const fit::PhotoInput& input, const fit::PhotoFit& photo,
                          const model::MorphableModel& model) {
    nlohmann::json entry;
    entry["path"] = path.string();
    entry["faces_found"] = faces_found;
    entry["mesh"] = stem + ".obj";
    entry["overlay"] = stem + "_fit.png";
    entry["landmarks"] = nlohmann::json::array();
    for (const auto& p : input.landmarks.points)
        entry["landmarks"].push_back({p.x(), p.y()});
    entry["pose"] = {{"yaw", photo.pose.yaw_deg},
                     {"pitch", photo.pose.pitch_deg},
                     {"roll", photo.pose.roll_deg}};
    entry["camera"] = camera_json(photo, input.image_width, input.image_height);
    nlohmann::json expression = nlohmann::json::object();
    entry["expression"] = std::vector<float>(photo.expression.data(),
                                             photo.expression.data() + photo.expression.size());
    for (Eigen::Index j = 0; j < photo.expression.size(); ++j)
        if (std::size_t(j) < model.blendshape_names.size())
            expression[model.blendshape_names[std::size_t(j)]] = photo.expression(j);
    entry["expression_names"] = expression;
    entry["fit"] = {{"landmark_error_px", photo.landmark_error_px},
                    {"nme", photo.nme},
                    {"nme_model", photo.nme_model},
                    {"correspondences", photo.correspondences.landmark.size()},
                    {"projected_landmarks", nlohmann::json::array()}};
    for (const auto& p : fit::projected_landmarks(photo))
        entry["fit"]["projected_landmarks"].push_back(p ? nlohmann::json{p->x(), p->y()}
                                                        : nlohmann::json(nullptr));
    return entry;
}

}  // namespace

void FitJobOptions::validate(std::size_t photo_count) const {
    if (photo_count == 0)
        fail(ErrorKind::usage, "photos: at least one is needed");
    if (!landmarks.empty() && landmarks.size() != photo_count)
        fail(ErrorKind::usage,
             "landmarks: {} files given for {} photos (one .pts per photo, in order)",
             landmarks.size(), photo_count);
    fit.validate();
}

FitJobResult run_fit(const std::vector<fs::path>& photos, const fs::path& out,
                     const FitJobOptions& options, const CancelToken& cancel) {
    options.validate(photos.size());
    // OUT claimed first (a second run into it fails at once); a failure anywhere after it
    // leaves nothing behind.
    const fs::path model_dir = model::find_model_dir(options.model_dir);
    io::OutputFolderOptions folder;
    folder.overwrite = options.force;
    folder.keep = photos;
    folder.keep.insert(folder.keep.end(), options.landmarks.begin(), options.landmarks.end());
    folder.keep.push_back(model_dir);
    io::StagedDirectory staged(out, folder);
    FitJobResult result;
    std::vector<Image> images;
    std::vector<double> focal_px;
    for (const fs::path& path : photos) {
        cancel.check();
        io::DecodedImage decoded = io::load_image_with_warnings(path);
        focal_px.push_back(
            io::focal_length_px(decoded.lens, decoded.image.width, decoded.image.height)
                .value_or(0.0));
        images.push_back(std::move(decoded.image));
        for (std::string& warning : decoded.warnings)
            result.warnings.push_back(std::move(warning));
    }
    const model::FaceModel face = model::load_face_model(model_dir);
    result.integrity = face.integrity;

    std::vector<fit::PhotoInput> inputs;
    std::vector<std::size_t> faces_found;
    std::unique_ptr<landmarks::LandmarkDetector> detector;
    for (std::size_t i = 0; i < images.size(); ++i) {
        cancel.check();
        const int w = images[i].width, h = images[i].height;
        if (!options.landmarks.empty()) {
            inputs.push_back(fit::make_photo_input(io::read_pts(options.landmarks[i]), w, h));
            inputs.back().focal_px = focal_px[i];
            faces_found.push_back(1);
            continue;
        }
        if (!detector)
            detector = std::make_unique<landmarks::LandmarkDetector>();
        const landmarks::LargestFace found =
            detector->detect_largest(images[i], photos[i].string());
        if (found.faces_found > 1)
            result.warnings.push_back(fmt::format("found {} faces in {}; using the largest",
                                                  found.faces_found, photos[i].string()));
        inputs.push_back({found.landmarks, w, h, focal_px[i]});
        faces_found.push_back(found.faces_found);
    }

    cancel.check();
    result.fit = fit::Fitter(face, options.fit).fit(inputs);
    nlohmann::json doc;
    doc["model"] = {{"dir", face.dir.string()}, {"vertices", face.model.vertex_count()}};
    const Eigen::VectorXf& identity = result.fit.identity;
    doc["identity"] = std::vector<float>(identity.data(), identity.data() + identity.size());
    doc["iterations"] = result.fit.iterations;
    doc["refined"] = options.fit.refine;
    doc["identity_prior_weight"] = options.fit.identity_prior_weight;
    doc["inputs"] = nlohmann::json::array();
    for (std::size_t i = 0; i < result.fit.photos.size(); ++i) {
        cancel.check();
        const fit::PhotoFit& photo = result.fit.photos[i];
        const std::string stem = fmt::format("photo_{}", i + 1);
        io::write_obj(staged.path() / (stem + ".obj"), photo.mesh);
        io::save_image(staged.path() / (stem + "_fit.png"),
                       exporter::draw_fit_overlay(images[i], photo, inputs[i].landmarks));
        doc["inputs"].push_back(
            photo_json(photos[i], faces_found[i], stem, inputs[i], photo, face.model));
    }
    io::write_text_atomic(staged.path() / "fit.json", doc.dump(2) + "\n");
    cancel.check();
    staged.commit();
    result.out = staged.target();
    return result;
}

}  // namespace facetween::pipeline
