#include "facetween/fit/fit.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

#include <Eigen/Geometry>

#include "facetween/core/error.hpp"
#include "fit_state.hpp"

// The public face of the fit; the stages are in prepare.cpp, fit_state.cpp, contour.cpp,
// solve.cpp and refine.cpp (see fit_state.hpp), the camera in projection.cpp.

namespace facetween::fit {
namespace {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;

constexpr double deg = std::numbers::pi / 180.0;

/// Error(usage) naming the option when `options` asks for what the Fitter built with
/// `prepared` did not prepare (see Fitter::fit).
void check_prepared(const FitOptions& prepared, const FitOptions& options) {
    if (options.fit_contour != prepared.fit_contour)
        fail(ErrorKind::usage,
             "fit: fit_contour must be {} as the Fitter was built with (it selects the "
             "precomputed region), got {}",
             prepared.fit_contour, options.fit_contour);
    if (options.refine && !prepared.refine)
        fail(ErrorKind::usage,
             "fit: refine needs a Fitter built with refine = true (the refinement is "
             "precomputed)");
    if (options.refine_radius != prepared.refine_radius)
        fail(ErrorKind::usage,
             "fit: refine_radius must be {} as the Fitter was built with (it is precomputed), "
             "got {}",
             prepared.refine_radius, options.refine_radius);
    if (options.handle_spacing != prepared.handle_spacing)
        fail(ErrorKind::usage,
             "fit: handle_spacing must be {} as the Fitter was built with (it is precomputed), "
             "got {}",
             prepared.handle_spacing, options.handle_spacing);
}

}  // namespace

void FitOptions::validate() const {
    const auto positive = [](double v) { return std::isfinite(v) && v > 0; };
    const auto non_negative = [](double v) { return std::isfinite(v) && v >= 0; };
    if (max_iterations < 1 || max_iterations > 10000)
        fail(ErrorKind::usage, "fit: max_iterations must be in [1, 10000], got {}", max_iterations);
    if (!non_negative(tolerance))
        fail(ErrorKind::usage, "fit: tolerance must be >= 0, got {}", tolerance);
    if (!non_negative(identity_prior_weight))
        fail(ErrorKind::usage, "fit: identity_prior_weight must be >= 0, got {}",
             identity_prior_weight);
    if (!non_negative(expression_prior_weight))
        fail(ErrorKind::usage, "fit: expression_prior_weight must be >= 0, got {}",
             expression_prior_weight);
    if (!(contour_tangent_weight >= 0 && contour_tangent_weight <= 1))
        fail(ErrorKind::usage, "fit: contour_tangent_weight must be in [0, 1], got {}",
             contour_tangent_weight);
    if (!non_negative(max_expression_weight))
        fail(ErrorKind::usage, "fit: max_expression_weight must be >= 0, got {}",
             max_expression_weight);
    if (!positive(refine_radius))
        fail(ErrorKind::usage, "fit: refine_radius must be > 0, got {}", refine_radius);
    if (!non_negative(refine_softness))
        fail(ErrorKind::usage, "fit: refine_softness must be >= 0, got {}", refine_softness);
    if (!non_negative(handle_spacing))
        fail(ErrorKind::usage, "fit: handle_spacing must be >= 0, got {}", handle_spacing);
    if (!(focal_35mm == 0 || (focal_35mm >= 5 && focal_35mm <= 2000)))
        fail(ErrorKind::usage, "fit: focal_35mm must be 0 (not given) or in [5, 2000] mm, got {}",
             focal_35mm);
    if (!(focal_prior_35mm >= 5 && focal_prior_35mm <= 2000))
        fail(ErrorKind::usage, "fit: focal_prior_35mm must be in [5, 2000] mm, got {}",
             focal_prior_35mm);
    if (!(focal_prior_sigma > 0.01 && focal_prior_sigma <= 10))
        fail(ErrorKind::usage, "fit: focal_prior_sigma must be in (0.01, 10], got {}",
             focal_prior_sigma);
    if (!positive(auto_perspective_distance))
        fail(ErrorKind::usage, "fit: auto_perspective_distance must be > 0, got {}",
             auto_perspective_distance);
}

PhotoInput make_photo_input(const std::vector<Eigen::Vector2f>& points, int image_width,
                            int image_height) {
    if (points.size() != landmark_count)
        fail(ErrorKind::input, "expected {} landmarks (ibug 68-point scheme), got {}",
             landmark_count, points.size());
    PhotoInput input;
    std::copy(points.begin(), points.end(), input.landmarks.points.begin());
    input.image_width = image_width;
    input.image_height = image_height;
    return input;
}

CameraChoice parse_camera_choice(const std::string& name) {
    if (name == "auto")
        return CameraChoice::automatic;
    if (name == "orthographic")
        return CameraChoice::orthographic;
    if (name == "perspective")
        return CameraChoice::perspective;
    fail(ErrorKind::usage, "camera {}: expected 'auto', 'orthographic' or 'perspective'", name);
}

const char* camera_choice_name(CameraChoice choice) noexcept {
    switch (choice) {
        case CameraChoice::orthographic:
            return "orthographic";
        case CameraChoice::perspective:
            return "perspective";
        case CameraChoice::automatic:
            break;
    }
    return "auto";
}

const char* focal_source_name(FocalSource source) noexcept {
    switch (source) {
        case FocalSource::option:
            return "option";
        case FocalSource::photo:
            return "exif";
        case FocalSource::estimated:
            return "estimated";
        case FocalSource::none:
            break;
    }
    return "none";
}

Pose pose_from_rotation(const Eigen::Matrix3f& r) {
    Pose pose;
    pose.yaw_deg = std::asin(std::clamp(-double(r(2, 0)), -1.0, 1.0)) / deg;
    pose.pitch_deg = std::atan2(double(r(2, 1)), double(r(2, 2))) / deg;
    pose.roll_deg = std::atan2(double(r(1, 0)), double(r(0, 0))) / deg;
    return pose;
}

Eigen::Matrix3f rotation_from_pose(const Pose& pose) {
    const Mat3 r = (Eigen::AngleAxisd(pose.roll_deg * deg, Vec3::UnitZ()) *
                    Eigen::AngleAxisd(pose.yaw_deg * deg, Vec3::UnitY()) *
                    Eigen::AngleAxisd(pose.pitch_deg * deg, Vec3::UnitX()))
                       .toRotationMatrix();
    return r.cast<float>();
}

ReprojectionError reprojection_error(const MatrixX3f& vertices, const PhotoCamera& camera,
                                     const FaceLandmarks& landmarks, const Correspondences& c) {
    if (c.landmark.empty() || c.landmark.size() != c.vertex.size())
        fail(ErrorKind::input, "reprojection error: {} landmarks for {} vertices",
             c.landmark.size(), c.vertex.size());
    const double eyes =
        (landmarks.points[ibug(37)] - landmarks.points[ibug(46)]).cast<double>().norm();
    if (!(eyes > 0))
        fail(ErrorKind::input, "reprojection error: the outer eye corners (ibug 37, 46) coincide");
    double sum = 0;
    for (std::size_t i = 0; i < c.landmark.size(); ++i) {
        const int l = c.landmark[i], v = c.vertex[i];
        if (l < 0 || l >= int(landmark_count) || v < 0 || v >= vertices.rows())
            fail(ErrorKind::input, "reprojection error: correspondence {} ({} -> {}) out of range",
                 i, l, v);
        const Eigen::Vector3f p = camera.project(vertices.row(v).transpose());
        sum += (p.head<2>() - landmarks.points[l]).cast<double>().norm();
    }
    ReprojectionError out;
    out.mean_px = sum / double(c.landmark.size());
    out.nme = out.mean_px / eyes;
    return out;
}

struct Fitter::Impl {
    FitOptions options;
    detail::Prepared prepared;
};

Fitter::Fitter(const model::FaceModel& model, const FitOptions& options)
    : impl_(std::make_unique<Impl>()) {
    options.validate();
    impl_->options = options;
    impl_->prepared = detail::prepare(model, options);
}
Fitter::~Fitter() = default;
Fitter::Fitter(Fitter&&) noexcept = default;
Fitter& Fitter::operator=(Fitter&&) noexcept = default;
const FitOptions& Fitter::options() const noexcept {
    return impl_->options;
}
const model::FaceModel& Fitter::model() const noexcept {
    return *impl_->prepared.face;
}

JointFit Fitter::fit(const std::vector<PhotoInput>& photos) const {
    return fit(photos, impl_->options);
}

JointFit Fitter::fit(const std::vector<PhotoInput>& photos, const FitOptions& options) const {
    options.validate();
    check_prepared(impl_->options, options);
    if (photos.empty())
        fail(ErrorKind::usage, "fit: no photo given");
    for (std::size_t i = 0; i < photos.size(); ++i)
        detail::check_photo(photos[i], i);
    const auto solved = [&](CameraModel camera) {
        auto state = std::make_unique<detail::FitState>(impl_->prepared, options, photos, camera);
        detail::start(*state);
        detail::solve(*state);
        return state;
    };
    if (options.camera == CameraChoice::orthographic)
        return detail::make_result(*solved(CameraModel::orthographic));
    // Automatic: the pinholes are kept when one is close; only the kept fit's meshes are made.
    const auto pinhole = solved(CameraModel::perspective);
    const bool close =
        std::any_of(pinhole->states.begin(), pinhole->states.end(), [&](const auto& s) {
            return s.params.camera.to_public().distance() < options.auto_perspective_distance;
        });
    if (options.camera == CameraChoice::perspective || close)
        return detail::make_result(*pinhole);
    return detail::make_result(*solved(CameraModel::orthographic));
}

JointFit fit_photos(const model::FaceModel& model, const std::vector<PhotoInput>& photos,
                    const FitOptions& options) {
    return Fitter(model, options).fit(photos);
}

}  // namespace facetween::fit
