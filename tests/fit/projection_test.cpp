// The fit's camera (src/fit/projection.*): its analytic Jacobians against central differences
// of its own update and projection, for each kind, and the pinhole's limit.

#include <cmath>
#include <vector>

#include <gtest/gtest.h>
#include <Eigen/Geometry>

#include "projection.hpp"

namespace facetween::fit::detail {
namespace {

/// A camera of `kind` estimated from points of a face-sized cloud seen from the front (the
/// same 20 points every call, into `points`).
Projection camera_of(const CameraKind& kind, std::vector<Eigen::Vector3d>& points) {
    points.clear();
    std::vector<Eigen::Vector2d> pixels;
    std::srand(3);
    for (int i = 0; i < 20; ++i) {
        const Eigen::Vector3d x = Eigen::Vector3d::Random() * 60;
        points.push_back(x);
        pixels.emplace_back(500 + 3 * x.x() + 0.3 * x.z(), 600 - 3 * x.y() + 0.2 * x.z());
    }
    Projection p = Projection::estimate(points, pixels, kind);
    Eigen::VectorXd turn = Eigen::VectorXd::Zero(p.parameter_count());
    turn.head<3>() << 0.1, -0.2, 0.05;
    return p.updated(turn);
}

TEST(Projection, JacobiansMatchCentralDifferences) {
    for (int mode = 0; mode < 3; ++mode) {
        CameraKind kind;
        kind.model = mode == 0 ? CameraModel::orthographic : CameraModel::perspective;
        kind.centre = {540, 700};
        kind.focal_px = mode == 1 ? 900 : 0;  // 1: fixed focal length, 2: estimated
        kind.prior.log_focal_px = std::log(800.0);
        std::vector<Eigen::Vector3d> points;
        const Projection p = camera_of(kind, points);
        ASSERT_EQ(p.parameter_count(), mode == 2 ? 7 : 6);
        double worst_parameter = 0, worst_point = 0;
        for (const Eigen::Vector3d& x : points) {
            const Projection::ParameterJacobian j = p.parameter_jacobian(x);
            for (int c = 0; c < p.parameter_count(); ++c) {
                Eigen::VectorXd plus = Eigen::VectorXd::Zero(p.parameter_count()), minus = plus;
                plus(c) = 1e-6;
                minus(c) = -1e-6;
                const Eigen::Vector2d d =
                    (p.updated(plus).project(x) - p.updated(minus).project(x)) / 2e-6;
                worst_parameter = std::max(worst_parameter, (d - j.col(c)).norm() / (1 + d.norm()));
            }
            const Projection::PointJacobian jp = p.point_jacobian(x);
            for (int c = 0; c < 3; ++c) {
                const Eigen::Vector3d h = 1e-5 * Eigen::Vector3d::Unit(c);
                const Eigen::Vector2d d =
                    (p.project(Eigen::Vector3d(x + h)) - p.project(Eigen::Vector3d(x - h))) / 2e-5;
                worst_point = std::max(worst_point, (d - jp.col(c)).norm() / (1 + d.norm()));
            }
        }
        // Measured 2e-9 (orthographic) and 3e-8 (pinholes).
        EXPECT_LT(worst_parameter, 1e-6) << "kind " << mode;
        EXPECT_LT(worst_point, 1e-6) << "kind " << mode;
        EXPECT_EQ(p.affine(), mode == 0);
        // The public camera projects as the fit's does.
        const PhotoCamera pub = p.to_public();
        for (const Eigen::Vector3d& x : points)
            EXPECT_LT((pub.project(x.cast<float>()).head<2>().cast<double>() - p.project(x)).norm(),
                      1e-2);
    }
}

TEST(Projection, AFarPinholeIsTheOrthographicCamera) {
    std::vector<Eigen::Vector3d> points;
    CameraKind ortho;
    const Projection o = camera_of(ortho, points);
    CameraKind far = ortho;
    far.model = CameraModel::perspective;
    far.focal_px = 1e9;  // 300 km away at this scale: a perspective offset below 1e-4 px
    std::vector<Eigen::Vector3d> again;
    const Projection p = camera_of(far, again);
    for (const Eigen::Vector3d& x : points)
        EXPECT_LT((p.project(x) - o.project(x)).norm(), 1e-3);
    // Nearer, the nose (towards the camera) is magnified about the origin's projection.
    CameraKind near = far;
    near.focal_px = 900;  // 300 mm at 3 px per mm
    const Projection q = camera_of(near, again);
    const Eigen::Vector3d tip(0, 0, 100), back(0, 0, -100), side(30, 0, 0);
    const Eigen::Vector3d side_near = side + tip, side_far = side + back;
    EXPECT_GT((q.project(side_near) - q.project(tip)).norm(),
              (q.project(side_far) - q.project(back)).norm());
}

}  // namespace
}  // namespace facetween::fit::detail
