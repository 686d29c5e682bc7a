#pragma once
// Synthetic photos for the fit's tests: the landmarks of a known face (identity, expression,
// pose) projected through a known camera, orthographic or a pinhole at a given distance, with
// Gaussian noise.

#include <random>

#include <Eigen/Core>

#include "facetween/core/camera.hpp"
#include "facetween/core/mesh.hpp"
#include "facetween/fit/fit.hpp"
#include "facetween/model/face_model.hpp"

namespace facetween::fit::synthetic {

/// The Surrey model of the test data, and a Fitter over it with the default options but an
/// orthographic camera.
const model::FaceModel& sfm();
const Fitter& fitter();

/// The camera of a synthetic photo. distance_mm = 0: scaled orthographic, 1.5-3.5 px per mm in
/// an 800 x 840 photo (the fit tests' photos since the start); otherwise a pinhole at that
/// distance from the face with a focal_35mm lens (35 mm equivalent) in a width x height photo
/// (a 12-megapixel phone's by default), the face a little off the photo's centre.
struct SyntheticCamera {
    double distance_mm = 0;
    double focal_35mm = 26;
    int width = 3024, height = 4032;
};

/// A synthetic photo: landmarks of a known face projected through a known camera.
struct Synthetic {
    Eigen::VectorXf alpha, psi;
    Pose pose;
    PhotoCamera camera;
    Mesh truth;
    PhotoInput input;
};

/// Random expression and pose (yaw within 40, pitch 20, roll 15 degrees), the identity given;
/// the jaw-line points where a detector puts them (the model contour where it faces the
/// camera, the occluding outline where it turns away).
Synthetic make_synthetic(std::mt19937& rng, const Eigen::VectorXf& alpha, double noise_px,
                         const SyntheticCamera& camera = {});

/// An identity with standard normal coefficients clamped to [-2, 2].
Eigen::VectorXf random_identity(std::mt19937& rng);

/// Mean distance between corresponding vertices of two meshes (model units).
double mean_vertex_distance(const MatrixX3f& a, const MatrixX3f& b);

/// The angle (degrees) of the rotation between two rotations.
double angle_between(const Eigen::Matrix3f& a, const Eigen::Matrix3f& b);

}  // namespace facetween::fit::synthetic
