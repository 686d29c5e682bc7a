// The perspective camera: synthetic faces seen through a phone's lens at 15 to 80 cm, fitted
// with the orthographic and the pinhole camera.

#include <cmath>
#include <cstdio>

#include <gtest/gtest.h>

#include "synthetic.hpp"
#include "test_support.hpp"

namespace facetween::fit {
namespace {
using namespace synthetic;

struct DistanceTrials {
    double vertex_error = 0, rotation_error = 0, distance_error = 0, focal_error = 0;
};

/// Mean errors of single-photo fits of `trials` synthetic photos at `distance_mm`.
DistanceTrials run_trials(const FitOptions& options, double distance_mm, bool known_focal,
                          int trials, unsigned seed) {
    const Fitter f(sfm(), options);
    std::mt19937 rng(seed);
    DistanceTrials out;
    SyntheticCamera camera;
    camera.distance_mm = distance_mm;
    for (int trial = 0; trial < trials; ++trial) {
        Synthetic s = make_synthetic(rng, random_identity(rng), 1.0, camera);
        if (known_focal)
            s.input.focal_px = s.camera.focal_px();
        const PhotoFit photo = f.fit({s.input}).photos[0];
        out.vertex_error += mean_vertex_distance(photo.model_mesh.vertices, s.truth.vertices);
        out.rotation_error += angle_between(photo.camera.rotation, s.camera.rotation);
        if (photo.camera.perspective()) {
            out.distance_error +=
                std::abs(photo.camera.distance() - s.camera.distance()) / s.camera.distance();
            out.focal_error +=
                std::abs(photo.camera.focal_px() - s.camera.focal_px()) / s.camera.focal_px();
        }
    }
    out.vertex_error /= trials;
    out.rotation_error /= trials;
    out.distance_error /= trials;
    out.focal_error /= trials;
    return out;
}

TEST(PerspectiveFit, CloseFacesNeedThePinhole) {
    FACETWEEN_REQUIRE_DATA(test::model_dir() / "sfm_shape_3448.bin");
    // The identity prior matched to 1 px of noise, as in SyntheticFit (0.16 mm^2).
    FitOptions options;
    options.identity_prior_weight = 0.16;
    for (const double distance : {150.0, 250.0, 400.0, 800.0}) {
        options.camera = CameraChoice::orthographic;
        const DistanceTrials ortho = run_trials(options, distance, false, 24, 5);
        options.camera = CameraChoice::perspective;
        const DistanceTrials known = run_trials(options, distance, true, 24, 5);
        const DistanceTrials estimated = run_trials(options, distance, false, 24, 5);
        std::printf(
            "%3.0f cm: vertex error ortho %.2f, pinhole known focal %.2f, estimated %.2f mm; "
            "rotation %.2f / %.2f / %.2f deg; distance error %.1f / %.1f %%, focal %.1f %%\n",
            distance / 10, ortho.vertex_error, known.vertex_error, estimated.vertex_error,
            ortho.rotation_error, known.rotation_error, estimated.rotation_error,
            100 * known.distance_error, 100 * estimated.distance_error,
            100 * estimated.focal_error);
        // Measured (24 trials): 15 cm 10.0 vs 3.0 / 3.1 mm, 25 cm 6.1 vs 2.5 / 2.6 mm.
        if (distance <= 250) {
            EXPECT_LE(known.vertex_error, 0.5 * ortho.vertex_error) << distance;
            EXPECT_LE(estimated.vertex_error, 0.5 * ortho.vertex_error) << distance;
        }
        // The pose and the distance at every distance (measured 1.1-1.4 degrees; 3.5-4.6 % and
        // 4.4-7.0 % with the focal length estimated).
        EXPECT_LT(known.rotation_error, 2.0) << distance;
        EXPECT_LT(estimated.rotation_error, 2.0) << distance;
        EXPECT_LT(known.distance_error, 0.15) << distance;
        EXPECT_LT(estimated.distance_error, 0.15) << distance;
        // At 80 cm the pinhole is as good as the orthographic camera on orthographic photos
        // (SyntheticFit: rotation below 2 degrees, the shape within 0.6 of the mean face's
        // error) and the orthographic fit's shape is nearly as good as the pinhole's (3.1 vs
        // 2.9 mm; its pose is 3 degrees off: a phone at 80 cm still distorts).
        if (distance >= 800) {
            EXPECT_LT(ortho.vertex_error, 1.2 * known.vertex_error);
        }
    }
}

}  // namespace
}  // namespace facetween::fit
