#include "projection.hpp"

#include <algorithm>
#include <cmath>

#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <Eigen/SVD>

namespace facetween::fit::detail {

using Vec2 = Eigen::Vector2d;
using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;

// [eos: estimate_orthographic_projection_linear]
Projection Projection::estimate(const std::vector<Vec3>& model_points,
                                const std::vector<Vec2>& image_points, const CameraKind& kind) {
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
    if (kind.model == CameraModel::perspective) {
        cam.kind_perspective_ = true;
        cam.centre_ = kind.centre;
        cam.focal_px_ = kind.focal_px;
        cam.prior_ = kind.prior;
        const double focal = kind.focal_px > 0 ? kind.focal_px : std::exp(kind.prior.log_focal_px);
        cam.kappa_ = cam.scale_ / focal;
        cam.eye_ = cam.to_public().centre();
    }
    return cam;
}

Projection::PointJacobian Projection::linear() const {
    PointJacobian m;
    m.row(0) = scale_ * rotation_.row(0);
    m.row(1) = -scale_ * rotation_.row(1);
    return m;
}

Vec2 Projection::project_camera(const Vec3& y) const {
    const double w = w_of(y);
    return centre_ + (translation_ - centre_ + scale_ * Vec2(y.x(), -y.y())) / w;
}

Vec2 Projection::project(const Vec3& point) const {
    if (kappa_ == 0)
        return linear() * point + translation_;
    return project_camera(rotation_ * point);
}

Eigen::Matrix2Xd Projection::project(const Eigen::MatrixXd& points) const {
    if (kappa_ == 0)
        return (linear() * points).colwise() + translation_;
    Eigen::Matrix2Xd out(2, points.cols());
    for (Eigen::Index i = 0; i < points.cols(); ++i)
        out.col(i) = project_camera(rotation_ * Vec3(points.col(i)));
    return out;
}

void Projection::residuals(const Eigen::MatrixXd& targets, const Eigen::MatrixXd& points,
                           Eigen::MatrixXd& out) const {
    if (kappa_ != 0) {
        out.noalias() = targets - project(points);
        return;
    }
    // Subtracting the translation last (not projecting first) keeps the cost's figures as they
    // were before the camera had its own class: fits stay bit-identical.
    out.noalias() = targets - linear() * points;
    out.colwise() -= translation_;
}

Projection::PointJacobian Projection::point_jacobian(const Vec3& point) const {
    if (kappa_ == 0)
        return linear();
    // d pixel / d y for y = R X: (s / w) P + (offset / w^2) kappa e_z^T, offset = t - c + s P y.
    const Vec3 y = rotation_ * point;
    const double w = w_of(y);
    return camera_jacobian(w, translation_ - centre_ + scale_ * Vec2(y.x(), -y.y())) * rotation_;
}

Projection::PointJacobian Projection::camera_jacobian(double w, const Vec2& offset) const {
    PointJacobian d;
    d << scale_ / w, 0, offset.x() * kappa_ / (w * w), 0, -scale_ / w,
        offset.y() * kappa_ / (w * w);
    return d;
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
    ParameterJacobian j = ParameterJacobian::Zero();
    if (kappa_ == 0) {
        j.leftCols<3>() = -scale_ * p_rows * cross;
        j.col(3) = p_rows * y;
        j.block<2, 2>(0, 4).setIdentity();
        return j;
    }
    const double w = w_of(y);
    const Vec2 offset = translation_ - centre_ + scale_ * Vec2(y.x(), -y.y());
    // d pixel / d kappa = offset * y.z / w^2.
    const Vec2 d_kappa = offset * (y.z() / (w * w));
    j.leftCols<3>() = camera_jacobian(w, offset) * (-cross);
    j.col(3) = p_rows * y / w;
    if (!free_focal())
        j.col(3) += d_kappa / focal_px_;  // kappa = s / f moves with the scale
    j.block<2, 2>(0, 4) = Eigen::Matrix2d::Identity() / w;
    if (free_focal())
        j.col(6) = d_kappa * kappa_;  // the parameter is log kappa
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
    if (free_focal())
        q.kappa_ = kappa_ * std::exp(std::clamp(step(6), -2.0, 2.0));
    else if (kind_perspective_)
        q.kappa_ = q.scale_ / focal_px_;
    if (q.kappa_ != 0)
        q.eye_ = q.to_public().centre();
    return q;
}

double Projection::prior_cost() const {
    if (!free_focal())
        return 0;
    const double r = (std::log(scale_ / kappa_) - prior_.log_focal_px) / prior_.sigma;
    return prior_.weight * r * r;
}

void Projection::add_prior(Eigen::Ref<Eigen::MatrixXd> normal,
                           Eigen::Ref<Eigen::VectorXd> gradient) const {
    if (!free_focal())
        return;
    // r = (log s - log kappa - log f0) / sigma over the parameters s (column 3), log kappa (6).
    const double r = (std::log(scale_ / kappa_) - prior_.log_focal_px) / prior_.sigma;
    Eigen::Matrix<double, 1, 7> j = Eigen::Matrix<double, 1, 7>::Zero();
    j(3) = 1.0 / (scale_ * prior_.sigma);
    j(6) = -1.0 / prior_.sigma;
    normal.topLeftCorner<7, 7>().noalias() += prior_.weight * j.transpose() * j;
    gradient.head<7>() -= prior_.weight * r * j.transpose();
}

bool Projection::faces_camera(const Eigen::Vector3f& a, const Eigen::Vector3f& b,
                              const Eigen::Vector3f& c) const {
    const Eigen::Vector3f normal = (b - a).cross(c - a);
    if (kappa_ == 0)
        return normal.dot(rotation_.row(2).transpose().cast<float>()) > 0;
    return normal.dot(eye_ - a) > 0;
}

Vec2 Projection::model_offset(const Vec2& pixels, const Vec3& point) const {
    const double w = kappa_ == 0 ? 1.0 : w_of(rotation_ * point);
    return Vec2(pixels.x() * w / scale_, -pixels.y() * w / scale_);
}

Eigen::Matrix<float, 2, 3> Projection::camera_plane_axes() const {
    return rotation_.topRows<2>().cast<float>();
}

PhotoCamera Projection::to_public() const {
    PhotoCamera out;
    out.rotation = rotation_.cast<float>();
    out.translation = translation_.cast<float>();
    out.scale = static_cast<float>(scale_);
    out.inverse_distance = static_cast<float>(kappa_);
    out.principal_point = centre_.cast<float>();
    return out;
}

}  // namespace facetween::fit::detail
