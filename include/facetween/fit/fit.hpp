#pragma once
// Fitting the morphable model to the landmarks of one or more photos of one person
// [paper: Generation of 3D Face Models; there each photo is fitted on its own with eos]. Here the
// photos are fitted jointly: one identity shared by all, a scaled orthographic pose and an
// expression per photo; then a per-photo refinement moves the landmark regions (eyelids, lips)
// onto the detected landmarks, which 6 blendshapes cannot reach.

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "facetween/core/camera.hpp"
#include "facetween/core/landmarks.hpp"
#include "facetween/core/mesh.hpp"
#include "facetween/model/face_model.hpp"

namespace facetween::fit {

/// The photos' camera in a fit: as eos (scaled orthographic), a pinhole (perspective), or chosen
/// from the photos (automatic: see FitOptions::auto_perspective_distance).
enum class CameraChoice { automatic, orthographic, perspective };
/// "auto", "orthographic" or "perspective" (--camera); Error(usage) naming the word otherwise.
CameraChoice parse_camera_choice(const std::string& name);
const char* camera_choice_name(CameraChoice choice) noexcept;

/// Options of fit_photos / Fitter. Data terms are measured in model units (reprojection error
/// divided by the camera scale), so the prior weights do not depend on the photo's size.
/// A Fitter precomputes with fit_contour, refine, refine_radius and handle_spacing; the others
/// can change from one Fitter::fit call to the next (see Fitter::fit(photos, options)).
struct FitOptions {
    /// Levenberg-Marquardt steps on pose, expression and identity, at most (the contour
    /// correspondences are matched again before each step).
    int max_iterations = 30;
    /// Stop when a step lowers the total cost by less than this fraction and matching the
    /// contour again changes it by less than this fraction.
    double tolerance = 1e-3;
    /// Weight of the identity prior |alpha|^2 (alpha ~ N(0, I)), in squared model units: about
    /// the variance of the landmark noise in millimetres.
    double identity_prior_weight = 2.0;
    /// Weight of |psi|^2 on the blendshape weights.
    double expression_prior_weight = 1.0;
    /// Blendshape weights are bounded to [0, max_expression_weight].
    double max_expression_weight = 1.5;
    /// Match the 16 face-contour landmarks (ibug 1-8, 10-17) to the model contour and the
    /// occluding silhouette; when false only the fixed mapped landmarks are used.
    bool fit_contour = true;
    /// Weight of a contour landmark's offset along the outline, relative to its offset across
    /// it (1: point to point). A detector places the jaw-line points on the outline, but where
    /// along it is loose; a small weight lets them slide.
    double contour_tangent_weight = 0.1;
    /// Per-photo refinement onto the landmarks (off: the meshes are pure model instances).
    bool refine = true;
    /// Distance (model units, mm) over which a landmark's correction fades out in the
    /// refinement: larger is smoother and moves more of the face.
    double refine_radius = 10.0;
    /// 0 = the refined landmark vertices land exactly on the landmarks; larger lets them stay
    /// short of it (relative regularisation of the refinement's collocation system).
    double refine_softness = 1e-6;
    /// Silhouette / contour candidate vertices closer than this (model units) to another share
    /// one refinement handle (keeps the precomputation small on high-resolution models).
    double handle_spacing = 2.5;

    /// The photos' camera. A pinhole takes each photo's PhotoInput::focal_px when given and
    /// otherwise estimates the focal length with the fit, under a log-normal prior centred on
    /// focal_prior_35mm (35 mm equivalent over the photo's diagonal) with focal_prior_sigma.
    CameraChoice camera = CameraChoice::automatic;
    /// The lens of every photo as a 35 mm-equivalent focal length (mm), in place of
    /// PhotoInput::focal_px; 0: not given.
    double focal_35mm = 0;
    double focal_prior_35mm = 28.0;
    double focal_prior_sigma = 0.35;
    /// CameraChoice::automatic: the photos are fitted with pinholes first, and that fit is kept
    /// when it puts a photo's camera nearer than this (model units: mm) to the model's origin;
    /// otherwise they are fitted orthographically. (The landmarks of a farther face say little
    /// about its distance: the estimate is then mostly the focal prior's.)
    double auto_perspective_distance = 350.0;

    /// Throws Error(usage) naming the option when a value is out of range.
    void validate() const;
};

/// The landmarks of one photo and the photo's size in pixels (both sizes must be positive).
struct PhotoInput {
    FaceLandmarks landmarks;
    int image_width = 0;
    int image_height = 0;
    /// The lens's focal length in pixels when known (EXIF, an option); 0: not known (a
    /// perspective fit estimates it).
    double focal_px = 0;
};

/// A PhotoInput from a list of points (e.g. read from a .pts file): Error(input) unless there are
/// exactly 68.
PhotoInput make_photo_input(const std::vector<Eigen::Vector2f>& points, int image_width,
                            int image_height);

/// Head pose in degrees, from camera.rotation = Rz(roll) * Ry(yaw) * Rx(pitch) (right-handed,
/// camera x right, y up, z towards the viewer): yaw > 0 turns the face towards the image's right,
/// pitch > 0 tilts it downwards, roll > 0 turns it counter-clockwise as seen in the camera frame
/// (clockwise in the photo, whose y points down).
struct Pose {
    double yaw_deg = 0, pitch_deg = 0, roll_deg = 0;
};
/// Pose angles of a rotation, and the rotation of pose angles (same convention as Pose).
Pose pose_from_rotation(const Eigen::Matrix3f& rotation);
Eigen::Matrix3f rotation_from_pose(const Pose& pose);

/// Where a pinhole's focal length came from.
enum class FocalSource {
    none,       ///< an orthographic camera
    option,     ///< FitOptions::focal_35mm
    photo,      ///< PhotoInput::focal_px (the photo's EXIF)
    estimated,  ///< fitted under the focal prior
};
/// "none", "option", "exif", "estimated" (report.json's and fit.json's words).
const char* focal_source_name(FocalSource source) noexcept;

/// Which landmark is matched to which vertex in a fit: parallel arrays of 0-based ibug indices
/// and model vertex indices (the mapped points, then the contour points).
struct Correspondences {
    std::vector<int> landmark;
    std::vector<int> vertex;
};

/// Result for one photo.
struct PhotoFit {
    PhotoCamera camera;  ///< model space -> the photo (orthographic or a pinhole)
    FocalSource focal_source = FocalSource::none;  ///< where a pinhole's focal length came from
    Pose pose;                                     ///< camera.rotation as angles
    Eigen::VectorXf expression;                    ///< E blendshape weights
    Mesh mesh;                        ///< fitted + refined: model space, triangles, uvs, normals
    Mesh model_mesh;                  ///< before refinement (a pure model instance)
    Correspondences correspondences;  ///< final landmark -> vertex matches (66 for the SFM)
    double landmark_error_px = 0;     ///< mean reprojection error of mesh over correspondences
    double nme = 0;                   ///< landmark_error_px / distance of ibug 37 and 46
    double nme_model = 0;             ///< the same for model_mesh
};

/// Result of a joint fit.
struct JointFit {
    Eigen::VectorXf identity;      ///< K shape coefficients (in standard deviations), shared
    std::vector<PhotoFit> photos;  ///< one per input photo, same order
    int iterations = 0;            ///< alternations run
    /// The cameras fitted (CameraChoice::automatic: the one chosen).
    CameraModel camera = CameraModel::orthographic;
};

/// The per-model precomputation of the fit (landmark rows of the basis, silhouette candidates,
/// the refinement's factorised smoothness system), built once and reused for every fit. The
/// FaceModel must outlive the Fitter. fit() is safe to call from several threads at once.
class Fitter {
public:
    /// Throws Error(usage) on bad options and Error(model) when the model's mapping, contour or
    /// topology do not fit its mesh.
    explicit Fitter(const model::FaceModel& model, const FitOptions& options = {});
    ~Fitter();
    Fitter(Fitter&&) noexcept;
    Fitter& operator=(Fitter&&) noexcept;

    /// Joint fit of N >= 1 photos of one person: one identity shared by all photos, pose and
    /// expression per photo, alternated until the cost changes by less than options.tolerance;
    /// then the full meshes are built and (options.refine) refined per photo. Refined meshes keep
    /// the model's vertex count, triangles and uvs. Throws Error(usage) for no photo and
    /// Error(input) naming the photo (1-based) and point for non-finite landmarks, landmarks on
    /// one line or one point, landmarks far outside the photo or a non-positive photo size.
    JointFit fit(const std::vector<PhotoInput>& photos) const;
    /// The same with per-fit `options` in place of the constructor's. The options the Fitter
    /// precomputes with must agree with the constructor's: fit_contour, refine_radius and
    /// handle_spacing equal, refine only if the Fitter was built with refine (a fit without the
    /// refinement is always possible); otherwise Error(usage) naming the option. Throws
    /// Error(usage) on bad options too, and as fit(photos) on bad photos.
    JointFit fit(const std::vector<PhotoInput>& photos, const FitOptions& options) const;

    /// The options the Fitter was built with (those fit(photos) uses).
    const FitOptions& options() const noexcept;
    /// The model the Fitter fits (the one given to the constructor).
    const model::FaceModel& model() const noexcept;

private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

/// Fitter(model, options).fit(photos): for one-off calls; reuse a Fitter for several fits.
JointFit fit_photos(const model::FaceModel& model, const std::vector<PhotoInput>& photos,
                    const FitOptions& options = {});

/// Mean reprojection error and normalised mean error.
struct ReprojectionError {
    double mean_px = 0;  ///< mean distance in pixels between landmark and projected vertex
    double nme = 0;      ///< mean_px / distance of the outer eye corners (ibug 37, 46)
};

/// Reprojection error of `vertices` (#V x 3, model space) through `camera` over
/// `correspondences`, against `landmarks` (the NME of report.json). Throws Error(input) when
/// the correspondences are empty or out of range or the eye corners coincide.
ReprojectionError reprojection_error(const MatrixX3f& vertices, const PhotoCamera& camera,
                                     const FaceLandmarks& landmarks,
                                     const Correspondences& correspondences);

/// Where the fitted model (fit.model_mesh, before the refinement, which pins the landmarks)
/// puts each of the `landmark_count` ibug landmarks in the photo: 0-based pixels through
/// fit.camera, nullopt for a landmark without a vertex in fit.correspondences (the SFM has
/// none for ibug 61 and 65). The figures to score a fit against one's own annotations.
std::vector<std::optional<Eigen::Vector2f>> projected_landmarks(const PhotoFit& fit,
                                                                int landmark_count = 68);

}  // namespace facetween::fit
