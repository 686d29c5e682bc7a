#include "synthetic.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/Geometry>

#include "test_support.hpp"

namespace facetween::fit::synthetic {

const model::FaceModel& sfm() {
    static const model::FaceModel model = model::load_face_model(test::model_dir());
    return model;
}
const Fitter& fitter() {
    // Orthographic, as the synthetic photos of most tests are (a default, automatic fit would
    // try a pinhole first); the tests of real photos say which camera they use.
    static const Fitter f(sfm(), [] {
        FitOptions options;
        options.camera = CameraChoice::orthographic;
        return options;
    }());
    return f;
}

Synthetic make_synthetic(std::mt19937& rng, const Eigen::VectorXf& alpha, double noise_px,
                         const SyntheticCamera& camera) {
    const model::FaceModel& face = sfm();
    std::uniform_real_distribution<double> unit(-1.0, 1.0);
    Synthetic s;
    s.alpha = alpha;
    s.psi = Eigen::VectorXf::Zero(face.model.expression_count());
    for (Eigen::Index j = 0; j < s.psi.size(); ++j)
        s.psi(j) = float(std::max(0.0, unit(rng)));
    s.pose = {40.0 * unit(rng), 20.0 * unit(rng), 15.0 * unit(rng)};
    s.camera.rotation = rotation_from_pose(s.pose);
    if (camera.distance_mm > 0) {
        s.input.image_width = camera.width;
        s.input.image_height = camera.height;
        const double focal = focal_px_from_35mm(camera.focal_35mm, camera.width, camera.height);
        s.camera.principal_point =
            Eigen::Vector2f(0.5f * float(camera.width - 1), 0.5f * float(camera.height - 1));
        s.camera.inverse_distance = float(1.0 / camera.distance_mm);
        s.camera.scale = float(focal / camera.distance_mm);
        s.camera.translation =
            s.camera.principal_point +
            0.06f * float(camera.width) * Eigen::Vector2f(float(unit(rng)), float(unit(rng)));
    } else {
        s.input.image_width = 800;
        s.input.image_height = 840;
        s.camera.scale = float(2.5 + unit(rng));
        s.camera.translation =
            Eigen::Vector2f(400.0f + float(30 * unit(rng)), 420.0f + float(30 * unit(rng)));
    }
    s.truth = face.model.instance(s.alpha, s.psi);
    std::normal_distribution<double> gauss(0.0, noise_px);
    const auto put = [&](int landmark, int vertex) {
        const Eigen::Vector3f p = s.camera.project(s.truth.vertices.row(vertex).transpose());
        s.input.landmarks.points[std::size_t(landmark)] =
            Eigen::Vector2f(p.x() + float(gauss(rng)), p.y() + float(gauss(rng)));
    };
    for (auto& p : s.input.landmarks.points)
        p = s.camera.translation;
    for (std::size_t i = 0; i < face.landmarks.landmark.size(); ++i)
        put(face.landmarks.landmark[i], face.landmarks.vertex[i]);
    // Contour points on every other model contour vertex, top to chin, as far as that vertex
    // faces the camera. Where it is turned away, a detector marks the face's outline at that
    // height instead: the outermost vertex (in the photo) of the true mesh's occluding
    // silhouette within a few pixels of the vertex's row. (The nearest silhouette vertex would
    // often be on the nose or the lips, which no detector takes for the jaw line.)
    const auto towards = [&](int v) {
        return s.camera.towards_camera(s.truth.vertices.row(v).transpose()).normalized();
    };
    const auto project = [&](int v) -> Eigen::Vector2f {
        return s.camera.project(s.truth.vertices.row(v).transpose()).head<2>();
    };
    std::vector<int> silhouette;
    for (std::size_t e = 0; e < face.edges.adjacent_faces.size(); ++e) {
        const auto& f = face.edges.adjacent_faces[e];
        if (f[0] < 0 || f[1] < 0)
            continue;
        const auto facing = [&](int t) {
            const Eigen::Vector3f a = s.truth.vertices.row(s.truth.triangles(t, 0)),
                                  b = s.truth.vertices.row(s.truth.triangles(t, 1)),
                                  c = s.truth.vertices.row(s.truth.triangles(t, 2));
            return (b - a).cross(c - a).dot(towards(s.truth.triangles(t, 0))) > 0;
        };
        if (facing(f[0]) != facing(f[1]))
            for (int v : face.edges.adjacent_vertices[e])
                silhouette.push_back(v);
    }
    Eigen::Vector2f centre = Eigen::Vector2f::Zero();
    for (int v : face.landmarks.vertex)
        centre += project(v);
    centre /= float(face.landmarks.vertex.size());
    for (int side = 0; side < 2; ++side)
        for (std::size_t j = 0; j < face.landmarks.contour_right.size(); ++j) {
            const int c = side == 0 ? face.contour.right[2 * j] : face.contour.left[2 * j];
            int use = c;
            if (s.truth.normals.row(c).dot(towards(c)) < 0.05f) {
                const Eigen::Vector2f pc = project(c);
                const float outward = pc.x() > centre.x() ? 1.0f : -1.0f;
                float best = -std::numeric_limits<float>::infinity();
                for (int v : silhouette) {
                    const Eigen::Vector2f pv = project(v);
                    if (std::abs(pv.y() - pc.y()) <= 10.0f && outward * pv.x() > best &&
                        s.truth.vertices(v, 0) * s.truth.vertices(c, 0) >=
                            0.25f * s.truth.vertices(c, 0) * s.truth.vertices(c, 0))
                        best = outward * pv.x(), use = v;
                }
            }
            put(side == 0 ? face.landmarks.contour_right[j] : face.landmarks.contour_left[j], use);
        }
    return s;
}

Eigen::VectorXf random_identity(std::mt19937& rng) {
    std::normal_distribution<float> gauss(0.0f, 1.0f);
    Eigen::VectorXf alpha(sfm().model.identity_count());
    for (Eigen::Index k = 0; k < alpha.size(); ++k)
        alpha(k) = std::clamp(gauss(rng), -2.0f, 2.0f);
    return alpha;
}

double mean_vertex_distance(const MatrixX3f& a, const MatrixX3f& b) {
    return (a - b).rowwise().norm().mean();
}

double angle_between(const Eigen::Matrix3f& a, const Eigen::Matrix3f& b) {
    const Eigen::AngleAxisf d(a * b.transpose());
    return std::abs(d.angle()) * 180.0 / 3.14159265358979;
}

}  // namespace facetween::fit::synthetic
