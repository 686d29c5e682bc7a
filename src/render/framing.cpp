#include "facetween/render/framing.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <sstream>
#include <stdexcept>

#include <Eigen/Geometry>

#include "facetween/core/error.hpp"

namespace facetween::render {

Framing frame_meshes(const std::vector<const MatrixX3f*>& vertex_sets) {
    Eigen::Vector3f low = Eigen::Vector3f::Constant(std::numeric_limits<float>::infinity());
    Eigen::Vector3f high = -low;
    Eigen::Index count = 0;
    for (const MatrixX3f* set : vertex_sets) {
        if (!set)
            continue;
        if (!set->allFinite())
            fail(ErrorKind::internal, "frame_meshes: a vertex is not finite");
        if (set->rows() == 0)
            continue;
        low = low.cwiseMin(set->colwise().minCoeff().transpose());
        high = high.cwiseMax(set->colwise().maxCoeff().transpose());
        count += set->rows();
    }
    if (count == 0)
        fail(ErrorKind::internal, "frame_meshes: no vertices to frame");
    Framing framing;
    framing.center = 0.5f * (low + high);
    float radius2 = 0.0f;
    for (const MatrixX3f* set : vertex_sets) {
        if (!set || set->rows() == 0)
            continue;
        radius2 = std::max(
            radius2,
            (set->rowwise() - framing.center.transpose()).rowwise().squaredNorm().maxCoeff());
    }
    const float radius = std::sqrt(radius2);
    framing.radius = radius > 0.0f ? 1.05f * radius : 1.0f;
    return framing;
}

Eigen::Matrix4f view_from_model(const View& view, const Framing& framing) {
    const double to_radians = std::numbers::pi / 180.0;
    // Camera at yaw / pitch around the center: undo its rotation, yaw about y first.
    const Eigen::Matrix3f rotation =
        (Eigen::AngleAxisd(view.pitch_deg * to_radians, Eigen::Vector3d::UnitX()) *
         Eigen::AngleAxisd(-view.yaw_deg * to_radians, Eigen::Vector3d::UnitY()))
            .toRotationMatrix()
            .cast<float>();
    Eigen::Matrix4f m = Eigen::Matrix4f::Identity();
    m.topLeftCorner<3, 3>() = rotation;
    m.topRightCorner<3, 1>() = -rotation * framing.center;
    return m;
}

Eigen::Matrix4f clip_from_view(const Framing& framing, int width, int height, bool flip_y) {
    if (width <= 0 || height <= 0 || !(framing.radius > 0.0f)) {
        fail(ErrorKind::internal, "clip_from_view: size {} x {}, radius {}", width, height,
             framing.radius);
    }
    const float r = framing.radius;
    const float aspect = static_cast<float>(width) / static_cast<float>(height);
    const float half_width = aspect >= 1.0f ? r * aspect : r;
    const float half_height = aspect >= 1.0f ? r : r / aspect;
    Eigen::Matrix4f m = Eigen::Matrix4f::Zero();
    m(0, 0) = 1.0f / half_width;
    m(1, 1) = (flip_y ? -1.0f : 1.0f) / half_height;
    m(2, 2) = -1.0f / r;  // z = +r (closest) -> depth -1, z = -r -> +1
    m(3, 3) = 1.0f;
    return m;
}

std::vector<View> parse_views(const std::string& text) {
    std::vector<View> views;
    std::stringstream in(text);
    std::string item;
    while (std::getline(in, item, ',')) {
        if (item == "front") {
            views.push_back(front_view);
        } else if (item == "side") {
            views.push_back(side_view);
        } else if (item == "photo") {
            if (std::any_of(views.begin(), views.end(), [](const View& v) { return v.photo; }))
                fail(ErrorKind::usage, "the view 'photo' is given twice");
            View view;
            view.photo = true;
            views.push_back(view);
        } else {
            double yaw = 0;
            try {
                std::size_t used = 0;
                yaw = std::stod(item, &used);
                if (used != item.size())
                    throw std::invalid_argument(item);
            } catch (const std::exception&) {
                yaw = std::numeric_limits<double>::quiet_NaN();
            }
            if (!std::isfinite(yaw) || std::abs(yaw) > 180)
                fail(ErrorKind::usage, "'{}' is not front, side, photo or a yaw in degrees (-180..180)",
                     item);
            views.push_back({yaw, 0.0});
        }
    }
    if (views.empty() || views.size() > 4)
        fail(ErrorKind::usage, "give 1 to 4 views");
    return views;
}

}  // namespace facetween::render
