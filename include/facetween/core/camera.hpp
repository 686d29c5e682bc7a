#pragma once
// The camera that maps model space into a photo.

#include <Eigen/Core>

namespace facetween {

/// A scaled orthographic (weak perspective) camera, the model used by the fitting stage (as in
/// eos): a model point X maps to
///   pixel_x = scale * (R X).x + translation.x
///   pixel_y = -scale * (R X).y + translation.y      (model y is up, image y is down)
///   depth   = scale * (R X).z                        (larger = closer to the camera)
/// Pixels are 0-based (the centre of the top-left pixel is (0, 0)).
struct ScaledOrthoCamera {
    Eigen::Matrix3f rotation = Eigen::Matrix3f::Identity();  ///< camera_from_model rotation
    Eigen::Vector2f translation = Eigen::Vector2f::Zero();   ///< pixels
    float scale = 1.0f;                                      ///< pixels per model unit

    /// The 3 x 4 affine matrix of rows (pixel_x, pixel_y, depth) above.
    Eigen::Matrix<float, 3, 4> image_from_model() const {
        Eigen::Matrix<float, 3, 4> m;
        m.block<1, 3>(0, 0) = scale * rotation.row(0);
        m.block<1, 3>(1, 0) = -scale * rotation.row(1);
        m.block<1, 3>(2, 0) = scale * rotation.row(2);
        m(0, 3) = translation.x();
        m(1, 3) = translation.y();
        m(2, 3) = 0.0f;
        return m;
    }

    /// (pixel_x, pixel_y, depth) of a model point.
    Eigen::Vector3f project(const Eigen::Vector3f& model_point) const {
        const Eigen::Vector3f p = rotation * model_point;
        return {scale * p.x() + translation.x(), -scale * p.y() + translation.y(), scale * p.z()};
    }
};

}  // namespace facetween
