// make_report: OUT/report.json (format: README, "report.json").

#include <algorithm>

#include <nlohmann/json.hpp>

#include "camera_json.hpp"
#include "facetween/core/version.hpp"
#include "facetween/pipeline/morph_job.hpp"

namespace facetween::pipeline {
namespace {

nlohmann::json pose_json(const fit::Pose& pose) {
    return {{"yaw", pose.yaw_deg}, {"pitch", pose.pitch_deg}, {"roll", pose.roll_deg}};
}

/// fit::projected_landmarks as JSON: [x, y] or null per landmark.
nlohmann::json projected_landmarks_json(const fit::PhotoFit& fit) {
    nlohmann::json points = nlohmann::json::array();
    for (const auto& p : fit::projected_landmarks(fit))
        points.push_back(p ? nlohmann::json{p->x(), p->y()} : nlohmann::json(nullptr));
    return points;
}

std::vector<float> to_vector(const Eigen::VectorXf& v) {
    return {v.data(), v.data() + v.size()};
}

/// The photo's estimated light (texture/light.hpp): the SH coefficients per channel, where it
/// comes from, how directional it is, how well it explains the photo.
nlohmann::json light_json(const PhotoResult& p) {
    const ShLight& light = p.light.light;
    nlohmann::json sh = nlohmann::json::array();
    for (int k = 0; k < ShLight::count; ++k)
        sh.push_back(
            {light.coefficients(k, 0), light.coefficients(k, 1), light.coefficients(k, 2)});
    const Eigen::Vector3f d = light.direction();
    return {{"model", "sh2 irradiance, linear RGB, camera frame (x right, y up, z to the camera)"},
            {"sh", sh},
            {"direction", {d.x(), d.y(), d.z()}},
            {"directionality", light.directionality()},
            {"explained", p.light.explained},
            {"residual", p.light.residual},
            {"samples", p.light.samples},
            {"transfer", texture::transfer_name(p.light.transfer)},
            {"shadowed", p.light.shadowed},
            {"albedo_gain", {p.albedo_gain.x(), p.albedo_gain.y(), p.albedo_gain.z()}}};
}

nlohmann::json input_json(const PhotoResult& p, IdentityMode identity, const io::Scene& scene) {
    nlohmann::json in;
    in["path"] = p.name;
    in["width"] = p.photo.width;
    in["height"] = p.photo.height;
    in["faces_found"] = p.faces_found;
    in["face_box"] = {p.face_box.left, p.face_box.top, p.face_box.width, p.face_box.height};
    in["landmarks"] = nlohmann::json::array();
    for (const auto& q : p.landmarks.points)
        in["landmarks"].push_back({q.x(), q.y()});
    in["pose"] = pose_json(p.fit.pose);
    in["scale_px_per_unit"] = p.fit.camera.scale;
    in["camera"] = camera_json(p.fit, p.photo.width, p.photo.height);
    in["expression"] = to_vector(p.fit.expression);
    in["fit"] = {{"landmark_error_px", p.fit.landmark_error_px},
                 {"nme", p.fit.nme},
                 {"nme_model", p.fit.nme_model},
                 {"points", p.fit.correspondences.vertex.size()},
                 {"projected_landmarks", projected_landmarks_json(p.fit)}};
    if (identity == IdentityMode::separate)
        in["identity"] = to_vector(p.identity);
    if (p.light.samples > 0)
        in["light"] = light_json(p);
    const auto has = [&](const char* name) {
        return std::any_of(scene.parts.begin(), scene.parts.end(),
                           [&](const io::ScenePart& part) { return part.name == name; });
    };
    if (has("eye_right")) {
        in["eyes"] = nlohmann::json::array();
        for (std::size_t e = 0; e < 2; ++e) {
            const Eigen::Vector3f& g = p.parts.gaze[e];
            in["eyes"].push_back({{"openness", p.parts.eye_openness[e]},
                                  {"iris_found", p.parts.iris_found[e]},
                                  {"gaze", {g.x(), g.y(), g.z()}}});
        }
    }
    if (has("mouth"))
        in["mouth"] = {{"open", p.parts.mouth_open}, {"teeth", p.parts.teeth}};
    return in;
}

}  // namespace

std::string make_report(const PairResult& pair, const MorphOptions& options,
                        const model::FaceModel& model, const Timings& timings,
                        const std::string& gl_renderer) {
    nlohmann::json report;
    report["version"] = fmt::format("{} (git {})", version_string, git_revision);
    report["identity_mode"] = identity_mode_name(pair.options.identity);
    for (const PhotoResult& p : pair.photos)
        report["inputs"].push_back(input_json(p, pair.options.identity, pair.scene));
    report["parts"] = nlohmann::json::array();
    for (const io::ScenePart& part : pair.scene.parts)
        report["parts"].push_back(part.name);
    report["identity"] = to_vector(pair.photos[0].identity);
    const model::MorphableModel& m = model.model;
    report["model"] = {{"vertices", m.vertex_count()},
                       {"triangles", m.triangles.rows()},
                       {"identity_components", m.identity_count()},
                       {"expressions", m.blendshape_names},
                       {"dir", model.dir.string()}};
    const fit::FitOptions& fit_options = pair.options.fit;  // what the pair was fitted with
    report["fit"] = {{"identity_prior_weight", fit_options.identity_prior_weight},
                     {"refine", fit_options.refine}};
    const TextureFigures& t = pair.texture;
    report["texture"] = {{"size", pair.options.texture_size},
                         {"coverage", t.coverage()},
                         {"coverage_a", t.coverage_a},
                         {"coverage_b", t.coverage_b},
                         {"inpainted_a", t.inpainted_a},
                         {"inpainted_b", t.inpainted_b},
                         {"fill_streak_ratio", {t.fill[0].streak_ratio, t.fill[1].streak_ratio}},
                         {"fill_detail_ratio", {t.fill[0].detail_ratio, t.fill[1].detail_ratio}}};
    report["animation"] = {
        {"frames", options.frames},       {"fps", options.fps},
        {"size", options.size},           {"easing", animate::easing_name(options.easing)},
        {"ping_pong", options.ping_pong}, {"views", options.views.size()},
        {"renderer", gl_renderer}};
    report["warnings"] = pair.warnings;
    report["timings_ms"] = nlohmann::json::object();
    for (const auto& [name, ms] : timings.named())
        report["timings_ms"][name] = ms;
    return report.dump(2) + "\n";
}

}  // namespace facetween::pipeline
