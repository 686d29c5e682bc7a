#pragma once
// The camera of one photo as the fit sees it: a projection of model points into the photo with
// its derivatives and its parameter update. The solver (solve.cpp), the contour matching and the
// refinement use only this class, so another camera (a perspective one) changes this file and
// projection.cpp, not them.

#include <vector>

#include <Eigen/Core>

#include "facetween/core/camera.hpp"

namespace facetween::fit::detail {

/// The scaled orthographic camera pixel = scale * P * R * X + t, P = [1 0 0; 0 -1 0] (camera y
/// up, image y down), X in model units. Its parameters for a Levenberg-Marquardt step are, in
/// this order: a small rotation omega (R <- exp([omega]x) R), the scale, the translation.
class Projection {
public:
    /// Number of camera parameters in a step (the columns of parameter_jacobian).
    static constexpr int parameter_count = 6;
    using PointJacobian = Eigen::Matrix<double, 2, 3>;
    using ParameterJacobian = Eigen::Matrix<double, 2, parameter_count>;

    /// The camera that best maps `model_points` onto `image_points` (same length n >= 1): an
    /// affine camera by linear least squares (centred), its 2 x 3 part projected onto scaled
    /// orthonormal rows (SVD), then scale and translation re-estimated for that rotation.
    static Projection estimate(const std::vector<Eigen::Vector3d>& model_points,
                               const std::vector<Eigen::Vector2d>& image_points);

    /// Pixel position of a model point.
    Eigen::Vector2d project(const Eigen::Vector3d& point) const;
    /// Pixel positions (2 x n) of model points (3 x n).
    Eigen::Matrix2Xd project(const Eigen::MatrixXd& points) const;
    /// out = targets - projection of points (2 x n, pixels), the residuals of a cost.
    void residuals(const Eigen::MatrixXd& targets, const Eigen::MatrixXd& points,
                   Eigen::MatrixXd& out) const;

    /// d pixel / d point at `point` (2 x 3).
    PointJacobian point_jacobian(const Eigen::Vector3d& point) const;
    /// True when point_jacobian is the same for every point, so that sums over points of
    /// J^T J B can use precomputed products of B (see weighted_point_gram).
    bool affine() const noexcept { return true; }
    /// weight * J^T J (3 x 3) for the shared point Jacobian J of an affine projection.
    Eigen::Matrix3d weighted_point_gram(double weight) const;
    /// d pixel / d camera parameters at `point` (2 x parameter_count).
    ParameterJacobian parameter_jacobian(const Eigen::Vector3d& point) const;
    /// The camera after a step of its parameters (parameter_count values, the order above);
    /// the scale stays above 1/1000 of the current one.
    Projection updated(const Eigen::Ref<const Eigen::VectorXd>& step) const;

    /// Weight of a squared pixel residual that puts it in squared model units (1 / scale^2),
    /// so that the priors' weights do not depend on the photo's size.
    double residual_weight() const noexcept { return 1.0 / (scale_ * scale_); }
    /// Whether the triangle (a, b, c), counter-clockwise seen from outside, faces the camera.
    bool faces_camera(const Eigen::Vector3f& a, const Eigen::Vector3f& b,
                      const Eigen::Vector3f& c) const;
    /// A pixel offset in the photo as an offset in model units along the camera's x and y.
    Eigen::Vector2d model_offset(const Eigen::Vector2d& pixels) const;
    /// Rows: the model-space directions of the camera's x and y (an offset (dx, dy) in the
    /// camera plane is (dx, dy) * camera_plane_axes() in model space).
    Eigen::Matrix<float, 2, 3> camera_plane_axes() const;
    /// The camera in the public (float) form.
    ScaledOrthoCamera to_public() const;

private:
    /// The 2 x 3 matrix scale * P * R (model to pixel offsets).
    PointJacobian linear() const;

    Eigen::Matrix3d rotation_ = Eigen::Matrix3d::Identity();
    Eigen::Vector2d translation_ = Eigen::Vector2d::Zero();
    double scale_ = 1.0;
};

}  // namespace facetween::fit::detail
