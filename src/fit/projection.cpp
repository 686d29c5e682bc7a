#include "projection.hpp"

#include <algorithm>

#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <Eigen/SVD>

namespace facetween::fit::detail {

using Vec2 = Eigen::Vector2d;
using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;

// [eos: estimate_orthographic_projection_linear]
Projection Projection::estimate(const std::vector<Vec3>& model_points,
                                const std::vector<Vec2>& image_points) {
    const std::size_t n = model_points.size();
    Vec3 mc = Vec3::Zero();
    Vec2 ic = Vec2::Zero();
    for (std::size_t i = 0; i < n; ++i) {
        mc += model_points[i];
        ic += image_points[i];
    }
    mc /= double(n);
    ic /= double(n);
    Mat3 xtx = Mat3::Zero();
    Eigen::Matrix<double, 3, 2> xty = Eigen::Matrix<double, 3, 2>::Zero();
    for (std::size_t i = 0; i < n; ++i) {
        const Vec3 x = model_points[i] - mc;
        const Vec2 y = image_points[i] - ic;
        xtx += x * x.transpose();
        xty += x * y.transpose();
    }
    const Eigen::Matrix<double, 3, 2> a = xtx.ldlt().solve(xty);  // pixel offset = a^T x
    Eigen::Matrix<double, 2, 3> m = a.transpose();
    m.row(1) = -m.row(1);  // image y down -> camera y up
    Eigen::JacobiSVD<Eigen::Matrix<double, 2, 3>> svd(m, Eigen::ComputeFullU | Eigen::ComputeFullV);
    const Eigen::Matrix<double, 2, 3> rows =
        svd.matrixU() * Eigen::Matrix<double, 2, 3>::Identity() * svd.matrixV().transpose();
    Projection cam;
    cam.rotation_.row(0) = rows.row(0);
    cam.rotation_.row(1) = rows.row(1);
    cam.rotation_.row(2) = rows.row(0).cross(rows.row(1));
    // Scale and translation for this rotation.
    double num = 0, den = 0;
    for (std::size_t i = 0; i < n; ++i) {
        const Vec3 r = cam.rotation_ * (model_points[i] - mc);
        const Vec2 p(r.x(), -r.y());
        num += p.dot(image_points[i] - ic);
        den += p.squaredNorm();
    }
    cam.scale_ = den > 0 ? std::max(num / den, 1e-9) : 1.0;
    const Vec3 r = cam.rotation_ * mc;
    cam.translation_ = ic - cam.scale_ * Vec2(r.x(), -r.y());
    return cam;
}

Projection::PointJacobian Projection::linear() const {
    PointJacobian m;
    m.row(0) = scale_ * rotation_.row(0);
    m.row(1) = -scale_ * rotation_.row(1);
    return m;
}

Vec2 Projection::project(const Vec3& point) const {
    return linear() * point + translation_;
}

Eigen::Matrix2Xd Projection::project(const Eigen::MatrixXd& points) const {
    return (linear() * points).colwise() + translation_;
}

void Projection::residuals(const Eigen::MatrixXd& targets, const Eigen::MatrixXd& points,
                           Eigen::MatrixXd& out) const {
    // Subtracting the translation last (not projecting first) keeps the cost's figures as they
    // were before the camera had its own class: fits stay bit-identical.
    out.noalias() = targets - linear() * points;
    out.colwise() -= translation_;
}

Projection::PointJacobian Projection::point_jacobian(const Vec3&) const {
    return linear();
}

Mat3 Projection::weighted_point_gram(double weight) const {
    // (sPR)^T (sPR) = s^2 (I - v v^T), v the viewing direction (R's third row): written out
    // rather than multiplied, as the fits have always computed it.
    const Vec3 v = rotation_.row(2).transpose();
    const double s2w = scale_ * scale_ * weight;
    Mat3 g;
    for (int a = 0; a < 3; ++a)
        for (int b = 0; b < 3; ++b)
            g(a, b) = a == b ? s2w * (1 - v(a) * v(a)) : -(s2w * v(a) * v(b));
    return g;
}

Projection::ParameterJacobian Projection::parameter_jacobian(const Vec3& point) const {
    const Eigen::Matrix<double, 2, 3> p_rows{{1, 0, 0}, {0, -1, 0}};
    const Vec3 y = rotation_ * point;
    Mat3 cross;
    cross << 0, -y.z(), y.y(), y.z(), 0, -y.x(), -y.y(), y.x(), 0;  // [y]x
    ParameterJacobian j;
    j.leftCols<3>() = -scale_ * p_rows * cross;
    j.col(3) = p_rows * y;
    j.rightCols<2>().setIdentity();
    return j;
}

Projection Projection::updated(const Eigen::Ref<const Eigen::VectorXd>& step) const {
    Projection q = *this;
    const Vec3 omega = step.head<3>();
    if (omega.norm() > 0)
        q.rotation_ =
            Eigen::AngleAxisd(omega.norm(), omega.normalized()).toRotationMatrix() * rotation_;
    q.scale_ = std::max(scale_ + step(3), 1e-3 * scale_);
    q.translation_ += step.segment<2>(4);
    return q;
}

bool Projection::faces_camera(const Eigen::Vector3f& a, const Eigen::Vector3f& b,
                              const Eigen::Vector3f& c) const {
    const Eigen::Vector3f view = rotation_.row(2).transpose().cast<float>();
    return (b - a).cross(c - a).dot(view) > 0;
}

Vec2 Projection::model_offset(const Vec2& pixels) const {
    return Vec2(pixels.x() / scale_, -pixels.y() / scale_);
}

Eigen::Matrix<float, 2, 3> Projection::camera_plane_axes() const {
    return rotation_.topRows<2>().cast<float>();
}

ScaledOrthoCamera Projection::to_public() const {
    ScaledOrthoCamera out;
    out.rotation = rotation_.cast<float>();
    out.translation = translation_.cast<float>();
    out.scale = static_cast<float>(scale_);
    return out;
}

}  // namespace facetween::fit::detail
