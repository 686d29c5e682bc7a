#pragma once
// The camera of one photo as the fit sees it: a projection of model points into the photo with
// its derivatives, its parameter update and its prior. The solver (solve.cpp), the contour
// matching and the refinement use only this class; the orthographic and the perspective camera
// are its two kinds (core's PhotoCamera is the same map in the public, float form).

#include <vector>

#include <Eigen/Core>

#include "facetween/core/camera.hpp"
#include "facetween/fit/fit.hpp"

namespace facetween::fit::detail {

/// How the pinhole's focal length is found: fixed (given by the caller: EXIF or an option) or
/// estimated with the fit under a prior over typical fields of view.
struct FocalPrior {
    double log_focal_px = 0;  ///< the prior's centre, log pixels
    double sigma = 0.35;      ///< its spread (log units)
    double weight = 1.0;      ///< squared model units per sigma^2
};

/// The kind of camera a fit uses for a photo, and its fixed figures.
struct CameraKind {
    CameraModel model = CameraModel::orthographic;
    Eigen::Vector2d centre = Eigen::Vector2d::Zero();  ///< principal point (pixels)
    double focal_px = 0;  ///< > 0: fixed; 0: estimated under `prior` (perspective only)
    FocalSource source =
        FocalSource::none;  ///< where focal_px comes from (or that it is estimated)
    FocalPrior prior;
};

/// pixel = c + (t - c + s * P * R * X) / (1 - kappa * (R X).z), P = [1 0 0; 0 -1 0] (camera y
/// up, image y down), X in model units, c the photo's centre (see core's PhotoCamera). Kinds:
/// orthographic (kappa = 0), a pinhole of fixed focal length f (kappa = s / f) and a pinhole
/// whose focal length is estimated (kappa a parameter of its own, under a FocalPrior). The
/// parameters of a Levenberg-Marquardt step are, in this order: a small rotation omega (R <-
/// exp([omega]x) R), the scale s, the translation t and, for an estimated focal length only, log
/// kappa.
class Projection {
public:
    /// The most camera parameters in a step (the columns of parameter_jacobian).
    static constexpr int max_parameter_count = 7;
    using PointJacobian = Eigen::Matrix<double, 2, 3>;
    using ParameterJacobian = Eigen::Matrix<double, 2, max_parameter_count>;

    /// The camera of `kind` that best maps `model_points` onto `image_points` (same length n >=
    /// 1): an affine camera by linear least squares (centred), its 2 x 3 part projected onto
    /// scaled orthonormal rows (SVD), then scale and translation re-estimated for that rotation;
    /// a pinhole starts from it at the distance its focal length (fixed, or the prior's centre)
    /// gives.
    static Projection estimate(const std::vector<Eigen::Vector3d>& model_points,
                               const std::vector<Eigen::Vector2d>& image_points,
                               const CameraKind& kind = {});

    /// Number of camera parameters in a step: 6, or 7 with an estimated focal length.
    int parameter_count() const noexcept { return free_focal() ? 7 : 6; }

    /// Pixel position of a model point.
    Eigen::Vector2d project(const Eigen::Vector3d& point) const;
    /// Pixel positions (2 x n) of model points (3 x n).
    Eigen::Matrix2Xd project(const Eigen::MatrixXd& points) const;
    /// out = targets - projection of points (2 x n, pixels), the residuals of a cost.
    void residuals(const Eigen::MatrixXd& targets, const Eigen::MatrixXd& points,
                   Eigen::MatrixXd& out) const;

    /// d pixel / d point at `point` (2 x 3).
    PointJacobian point_jacobian(const Eigen::Vector3d& point) const;
    /// True when point_jacobian is the same for every point (orthographic), so that sums over
    /// points of J^T J B can use precomputed products of B (see weighted_point_gram).
    bool affine() const noexcept { return kappa_ == 0 && !free_focal(); }
    /// weight * J^T J (3 x 3) for the shared point Jacobian J of an affine projection.
    Eigen::Matrix3d weighted_point_gram(double weight) const;
    /// d pixel / d camera parameters at `point` (2 x max_parameter_count; the columns past
    /// parameter_count() are zero).
    ParameterJacobian parameter_jacobian(const Eigen::Vector3d& point) const;
    /// The camera after a step of its parameters (parameter_count() values, the order above);
    /// the scale stays above 1/1000 of the current one.
    Projection updated(const Eigen::Ref<const Eigen::VectorXd>& step) const;

    /// The prior's cost (0 without an estimated focal length), and its part of the normal
    /// equations: normal += J^T W J and gradient -= J^T W r over the camera's parameters.
    double prior_cost() const;
    void add_prior(Eigen::Ref<Eigen::MatrixXd> normal, Eigen::Ref<Eigen::VectorXd> gradient) const;

    /// Weight of a squared pixel residual that puts it in squared model units (1 / scale^2),
    /// so that the priors' weights do not depend on the photo's size.
    double residual_weight() const noexcept { return 1.0 / (scale_ * scale_); }
    /// Whether the triangle (a, b, c), counter-clockwise seen from outside, faces the camera.
    bool faces_camera(const Eigen::Vector3f& a, const Eigen::Vector3f& b,
                      const Eigen::Vector3f& c) const;
    /// A pixel offset in the photo at model point `point` as an offset in model units along the
    /// camera's x and y (moving the point parallel to the image plane).
    Eigen::Vector2d model_offset(const Eigen::Vector2d& pixels, const Eigen::Vector3d& point) const;
    /// Rows: the model-space directions of the camera's x and y (an offset (dx, dy) in the
    /// camera plane is (dx, dy) * camera_plane_axes() in model space).
    Eigen::Matrix<float, 2, 3> camera_plane_axes() const;
    /// The camera in the public (float) form.
    PhotoCamera to_public() const;

private:
    bool free_focal() const noexcept { return focal_px_ == 0 && kind_perspective_; }
    /// The 2 x 3 matrix scale * P * R (model to pixel offsets at the origin's depth).
    PointJacobian linear() const;
    /// 1 - kappa * (R X).z for a camera-frame point y = R X.
    double w_of(const Eigen::Vector3d& y) const { return 1.0 - kappa_ * y.z(); }
    /// d pixel / d y at a camera-frame point with w = w_of(y) and offset = t - c + s P y.
    PointJacobian camera_jacobian(double w, const Eigen::Vector2d& offset) const;
    /// The pixel of camera-frame point y.
    Eigen::Vector2d project_camera(const Eigen::Vector3d& y) const;

    Eigen::Matrix3d rotation_ = Eigen::Matrix3d::Identity();
    Eigen::Vector2d translation_ = Eigen::Vector2d::Zero();
    double scale_ = 1.0;
    double kappa_ = 0;  // 1 / distance (model units); 0 orthographic
    bool kind_perspective_ = false;
    Eigen::Vector2d centre_ = Eigen::Vector2d::Zero();
    double focal_px_ = 0;  // fixed focal length (pixels), 0 when estimated or orthographic
    FocalPrior prior_;
    Eigen::Vector3f eye_ = Eigen::Vector3f::Zero();  // a pinhole's centre: to_public().centre()
};

}  // namespace facetween::fit::detail
