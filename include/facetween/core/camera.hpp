#pragma once
// The camera that maps model space into a photo.

#include <cmath>

#include <Eigen/Core>

namespace facetween {

/// The diagonal of the 35 mm film frame (36 x 24 mm). A 35 mm-equivalent focal length F (EXIF's
/// FocalLengthIn35mmFilm, defined by the angle of view over the diagonal) is F * diagonal_px /
/// film_diagonal_mm pixels in a photo.
constexpr double film_diagonal_mm = 43.2666;

/// A 35 mm-equivalent focal length in pixels of a `width` x `height` photo, and back.
inline double focal_px_from_35mm(double focal_35mm, int width, int height) {
    return focal_35mm * std::hypot(double(width), double(height)) / film_diagonal_mm;
}
inline double focal_35mm_from_px(double focal_px, int width, int height) {
    return focal_px * film_diagonal_mm / std::hypot(double(width), double(height));
}

/// How a photo's camera projects: scaled orthographic (weak perspective, as in eos: right for
/// portraits taken from a metre or more) or a pinhole (a real lens at a real distance: selfies,
/// webcams).
enum class CameraModel { orthographic, perspective };

/// The camera of a photo as the fit finds it. With Y = R X (camera frame: x right, y up, z
/// towards the viewer; X in model units) and w = 1 - inverse_distance * Y.z, a model point maps
/// to
///   pixel = principal_point + (translation - principal_point + scale * (Y.x, -Y.y)) / w
///   depth = scale * Y.z / w                                  (larger = closer to the camera)
/// (model y is up, image y is down; pixels are 0-based, the centre of the top-left pixel is
/// (0, 0)). With inverse_distance = 0 this is the scaled orthographic camera pixel = scale *
/// (Y.x, -Y.y) + translation. With inverse_distance > 0 it is a pinhole camera whose centre is
/// 1 / inverse_distance model units from the model's origin along the camera's z, with the
/// focal length scale / inverse_distance pixels and its optical axis through principal_point
/// (the photo's centre); translation is where the model's origin appears, scale the pixels per
/// model unit there.
struct PhotoCamera {
    Eigen::Matrix3f rotation = Eigen::Matrix3f::Identity();  ///< camera_from_model rotation
    Eigen::Vector2f translation = Eigen::Vector2f::Zero();   ///< pixels
    float scale = 1.0f;                                      ///< pixels per model unit
    float inverse_distance = 0.0f;                           ///< 1 / model units; 0: orthographic
    Eigen::Vector2f principal_point = Eigen::Vector2f::Zero();  ///< pixels (a pinhole's)

    bool perspective() const noexcept { return inverse_distance > 0.0f; }
    /// A pinhole's focal length in pixels and its distance to the model's origin in model units
    /// (0 for an orthographic camera).
    float focal_px() const noexcept { return perspective() ? scale / inverse_distance : 0.0f; }
    float distance() const noexcept { return perspective() ? 1.0f / inverse_distance : 0.0f; }

    /// (pixel_x, pixel_y, depth) of a model point (the formula above).
    Eigen::Vector3f project(const Eigen::Vector3f& model_point) const {
        const Eigen::Vector3f p = rotation * model_point;
        const float w = 1.0f - inverse_distance * p.z();
        const Eigen::Vector2f offset = translation - principal_point;
        return {principal_point.x() + (offset.x() + scale * p.x()) / w,
                principal_point.y() + (offset.y() - scale * p.y()) / w, scale * p.z() / w};
    }

    /// The direction from a model point towards the camera, in model space: the camera's z for
    /// an orthographic camera (the same everywhere, unit length), towards the pinhole's centre
    /// (not normalised) for a perspective one.
    Eigen::Vector3f towards_camera(const Eigen::Vector3f& model_point) const {
        if (!perspective())
            return rotation.row(2).transpose();
        return centre() - model_point;
    }

    /// The pinhole's centre in model space (perspective cameras only).
    Eigen::Vector3f centre() const {
        const Eigen::Vector2f offset = (translation - principal_point) / scale;
        const Eigen::Vector3f in_camera(-offset.x(), offset.y(), 1.0f / inverse_distance);
        return rotation.transpose() * in_camera;
    }

    /// The same camera for the photo resized by `factor` (pixel centres kept: a pixel p becomes
    /// (p + 0.5) * factor - 0.5), e.g. to render into a smaller copy of the photo.
    PhotoCamera resized(float factor) const {
        PhotoCamera c = *this;
        const Eigen::Vector2f half(0.5f, 0.5f);
        c.translation = (translation + half) * factor - half;
        c.principal_point = (principal_point + half) * factor - half;
        c.scale = scale * factor;
        return c;
    }

    /// The model-space ray of a pixel: a point on it at the model origin's depth and its
    /// direction away from the camera (unit length).
    void pixel_ray(const Eigen::Vector2f& pixel, Eigen::Vector3f& origin,
                   Eigen::Vector3f& direction) const {
        const Eigen::Vector2f offset = (pixel - translation) / scale;
        origin = rotation.transpose() * Eigen::Vector3f(offset.x(), -offset.y(), 0.0f);
        direction = perspective() ? Eigen::Vector3f((origin - centre()).normalized())
                                  : Eigen::Vector3f(-rotation.row(2).transpose());
    }
};

}  // namespace facetween
