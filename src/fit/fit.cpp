#include "facetween/fit/fit.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <Eigen/LU>
#include <Eigen/SVD>
#include <Eigen/Sparse>
#include <Eigen/SparseCholesky>

#include "facetween/core/error.hpp"

namespace facetween::fit {
namespace {

using Vec2 = Eigen::Vector2d;
using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;
using MatrixXd = Eigen::MatrixXd;
using VectorXd = Eigen::VectorXd;

constexpr double deg = std::numbers::pi / 180.0;

/// Camera state during the fit: pixel = scale * P * R * X + t, P = [1 0 0; 0 -1 0].
struct Camera {
    Mat3 rotation = Mat3::Identity();
    Vec2 translation = Vec2::Zero();
    double scale = 1.0;
    /// The 2 x 3 matrix scale * P * R (model to pixel offsets).
    Eigen::Matrix<double, 2, 3> projection() const {
        Eigen::Matrix<double, 2, 3> m;
        m.row(0) = scale * rotation.row(0);
        m.row(1) = -scale * rotation.row(1);
        return m;
    }
};

ScaledOrthoCamera to_public(const Camera& c) {
    ScaledOrthoCamera out;
    out.rotation = c.rotation.cast<float>();
    out.translation = c.translation.cast<float>();
    out.scale = static_cast<float>(c.scale);
    return out;
}

/// Scaled orthographic camera from 2D-3D correspondences: an affine camera by linear least
/// squares (centred), its 2 x 3 part projected onto scaled orthonormal rows (SVD), then scale
/// and translation re-estimated for that rotation [eos: estimate_orthographic_projection_linear].
Camera estimate_camera(const std::vector<Vec3>& model_points,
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
    Camera cam;
    cam.rotation.row(0) = rows.row(0);
    cam.rotation.row(1) = rows.row(1);
    cam.rotation.row(2) = rows.row(0).cross(rows.row(1));
    // Scale and translation for this rotation.
    double num = 0, den = 0;
    for (std::size_t i = 0; i < n; ++i) {
        const Vec3 r = cam.rotation * (model_points[i] - mc);
        const Vec2 p(r.x(), -r.y());
        num += p.dot(image_points[i] - ic);
        den += p.squaredNorm();
    }
    cam.scale = den > 0 ? std::max(num / den, 1e-9) : 1.0;
    const Vec3 r = cam.rotation * mc;
    cam.translation = ic - cam.scale * Vec2(r.x(), -r.y());
    return cam;
}

}  // namespace

void FitOptions::validate() const {
    const auto positive = [](double v) { return std::isfinite(v) && v > 0; };
    const auto non_negative = [](double v) { return std::isfinite(v) && v >= 0; };
    if (max_iterations < 1 || max_iterations > 10000)
        fail(ErrorKind::usage, "fit: max_iterations must be in [1, 10000], got {}", max_iterations);
    if (!non_negative(tolerance))
        fail(ErrorKind::usage, "fit: tolerance must be >= 0, got {}", tolerance);
    if (!non_negative(identity_prior_weight))
        fail(ErrorKind::usage, "fit: identity_prior_weight must be >= 0, got {}",
             identity_prior_weight);
    if (!non_negative(expression_prior_weight))
        fail(ErrorKind::usage, "fit: expression_prior_weight must be >= 0, got {}",
             expression_prior_weight);
    if (!non_negative(max_expression_weight))
        fail(ErrorKind::usage, "fit: max_expression_weight must be >= 0, got {}",
             max_expression_weight);
    if (!positive(refine_radius))
        fail(ErrorKind::usage, "fit: refine_radius must be > 0, got {}", refine_radius);
    if (!non_negative(refine_softness))
        fail(ErrorKind::usage, "fit: refine_softness must be >= 0, got {}", refine_softness);
    if (!non_negative(handle_spacing))
        fail(ErrorKind::usage, "fit: handle_spacing must be >= 0, got {}", handle_spacing);
}

PhotoInput make_photo_input(const std::vector<Eigen::Vector2f>& points, int image_width,
                            int image_height) {
    if (points.size() != landmark_count)
        fail(ErrorKind::input, "expected {} landmarks (ibug 68-point scheme), got {}",
             landmark_count, points.size());
    PhotoInput input;
    std::copy(points.begin(), points.end(), input.landmarks.points.begin());
    input.image_width = image_width;
    input.image_height = image_height;
    return input;
}

Pose pose_from_rotation(const Eigen::Matrix3f& r) {
    Pose pose;
    pose.yaw_deg = std::asin(std::clamp(-double(r(2, 0)), -1.0, 1.0)) / deg;
    pose.pitch_deg = std::atan2(double(r(2, 1)), double(r(2, 2))) / deg;
    pose.roll_deg = std::atan2(double(r(1, 0)), double(r(0, 0))) / deg;
    return pose;
}

Eigen::Matrix3f rotation_from_pose(const Pose& pose) {
    const Mat3 r = (Eigen::AngleAxisd(pose.roll_deg * deg, Vec3::UnitZ()) *
                    Eigen::AngleAxisd(pose.yaw_deg * deg, Vec3::UnitY()) *
                    Eigen::AngleAxisd(pose.pitch_deg * deg, Vec3::UnitX()))
                       .toRotationMatrix();
    return r.cast<float>();
}

ReprojectionError reprojection_error(const MatrixX3f& vertices, const ScaledOrthoCamera& camera,
                                     const FaceLandmarks& landmarks, const Correspondences& c) {
    if (c.landmark.empty() || c.landmark.size() != c.vertex.size())
        fail(ErrorKind::input, "reprojection error: {} landmarks for {} vertices",
             c.landmark.size(), c.vertex.size());
    const double eyes =
        (landmarks.points[ibug(37)] - landmarks.points[ibug(46)]).cast<double>().norm();
    if (!(eyes > 0))
        fail(ErrorKind::input, "reprojection error: the outer eye corners (ibug 37, 46) coincide");
    double sum = 0;
    for (std::size_t i = 0; i < c.landmark.size(); ++i) {
        const int l = c.landmark[i], v = c.vertex[i];
        if (l < 0 || l >= int(landmark_count) || v < 0 || v >= vertices.rows())
            fail(ErrorKind::input, "reprojection error: correspondence {} ({} -> {}) out of range",
                 i, l, v);
        const Eigen::Vector3f p = camera.project(vertices.row(v).transpose());
        sum += (p.head<2>() - landmarks.points[l]).cast<double>().norm();
    }
    ReprojectionError out;
    out.mean_px = sum / double(c.landmark.size());
    out.nme = out.mean_px / eyes;
    return out;
}

// ---------------------------------------------------------------------------------------------

struct Fitter::Impl {
    const model::FaceModel* face = nullptr;
    FitOptions options;
    Eigen::Index vertex_count = 0;
    int identity_count = 0, expression_count = 0;

    // Region: the vertices the iterations look at (mapped, contour, silhouette candidates and
    // the faces around the candidate edges). Row r of the tables is region_vertex[r].
    std::vector<int> region_vertex;
    std::vector<int> region_row;  // #V, -1 outside the region
    MatrixXd region_mean;         // 3 x |R|
    MatrixXd region_basis;        // 3|R| x K, scaled by sqrt(eigenvalues)
    MatrixXd region_blend;        // 3|R| x E

    std::vector<int> mapped_landmark, mapped_row;
    std::array<std::vector<int>, 2> contour_landmark;  // right, left: ibug indices
    std::array<std::vector<int>, 2> contour_rows;      // model contour vertices (region rows)
    struct CandidateEdge {
        std::array<std::array<int, 3>, 2> faces;  // region rows of the two faces' corners
        std::array<int, 2> rows;  // candidate end vertices (region rows, -1 = not one)
        int side;                 // 0 right (x < 0), 1 left
    };
    std::vector<CandidateEdge> candidate_edges;

    // Refinement: green.col(h) = Q^-1 e_(handle h), Q = L^T L + I / radius^4.
    Eigen::MatrixXf green;       // #V x |H|
    std::vector<int> handle_of;  // #V: column of the handle standing in for the vertex, -1 none

    void build_region(const std::vector<char>& wanted) {
        region_row.assign(std::size_t(vertex_count), -1);
        region_vertex.clear();
        for (Eigen::Index v = 0; v < vertex_count; ++v)
            if (wanted[std::size_t(v)]) {
                region_row[std::size_t(v)] = int(region_vertex.size());
                region_vertex.push_back(int(v));
            }
        const model::MorphableModel& m = face->model;
        const Eigen::Index n = Eigen::Index(region_vertex.size());
        region_mean.resize(3, n);
        region_basis.resize(3 * n, identity_count);
        region_blend.resize(3 * n, expression_count);
        const Eigen::VectorXd sd = m.eigenvalues.cast<double>().array().sqrt();
        for (Eigen::Index r = 0; r < n; ++r) {
            const Eigen::Index v = region_vertex[std::size_t(r)];
            for (int c = 0; c < 3; ++c) {
                region_mean(c, r) = m.mean(3 * v + c);
                region_basis.row(3 * r + c) =
                    m.basis.row(3 * v + c).cast<double>().cwiseProduct(sd.transpose());
                if (expression_count > 0)
                    region_blend.row(3 * r + c) = m.blendshapes.row(3 * v + c).cast<double>();
            }
        }
    }

    void prepare();
    void prepare_refinement(const std::vector<int>& handle_vertices,
                            const std::vector<int>& candidates);
};

namespace {
Eigen::Vector3d mean_vertex(const model::MorphableModel& m, Eigen::Index v) {
    return m.mean.segment<3>(3 * v).cast<double>();
}
}  // namespace

void Fitter::Impl::prepare() {
    const model::FaceModel& fm = *face;
    const model::MorphableModel& m = fm.model;
    vertex_count = m.vertex_count();
    identity_count = m.identity_count();
    expression_count = m.expression_count();
    const Eigen::Index faces = m.triangles.rows();
    if (m.basis.rows() != m.mean.size() || m.eigenvalues.size() != m.basis.cols() ||
        m.blendshapes.rows() != m.mean.size() || m.uvs.rows() != vertex_count || faces == 0)
        fail(ErrorKind::model, "{}: inconsistent morphable model sizes", fm.dir.string());
    const auto check_vertex = [&](int v, const char* what) {
        if (v < 0 || v >= vertex_count)
            fail(ErrorKind::model, "{}: {} vertex {} outside [0, {})", fm.dir.string(), what, v,
                 vertex_count);
    };
    if (fm.landmarks.landmark.size() != fm.landmarks.vertex.size() ||
        fm.landmarks.landmark.size() < 6)
        fail(ErrorKind::model, "{}: the landmark mapping needs at least 6 points", fm.dir.string());
    std::vector<char> wanted(std::size_t(vertex_count), 0);
    for (std::size_t i = 0; i < fm.landmarks.vertex.size(); ++i) {
        check_vertex(fm.landmarks.vertex[i], "landmark");
        if (fm.landmarks.landmark[i] < 0 || fm.landmarks.landmark[i] >= int(landmark_count))
            fail(ErrorKind::model, "{}: landmark index {} outside the 68 points", fm.dir.string(),
                 fm.landmarks.landmark[i]);
        wanted[std::size_t(fm.landmarks.vertex[i])] = 1;
    }
    for (const auto* list : {&fm.contour.right, &fm.contour.left})
        for (int v : *list) {
            check_vertex(v, "contour");
            wanted[std::size_t(v)] = 1;
        }
    for (int l : fm.landmarks.contour_right)
        if (l < 0 || l >= int(landmark_count))
            fail(ErrorKind::model, "{}: bad contour landmark", fm.dir.string());
    for (int l : fm.landmarks.contour_left)
        if (l < 0 || l >= int(landmark_count))
            fail(ErrorKind::model, "{}: bad contour landmark", fm.dir.string());
    for (const auto& e : fm.edges.adjacent_faces)
        for (int f : e)
            if (f >= faces)
                fail(ErrorKind::model, "{}: edge topology face {} outside [0, {})", fm.dir.string(),
                     f, faces);
    for (const auto& e : fm.edges.adjacent_vertices)
        for (int v : e)
            check_vertex(v, "edge topology");
    if (fm.edges.adjacent_faces.size() != fm.edges.adjacent_vertices.size())
        fail(ErrorKind::model, "{}: edge topology arrays differ in length", fm.dir.string());

    // The lateral lower face, where the jaw-line landmarks can sit on the occluding silhouette:
    // below the eyes and outside the mouth and nose (whose silhouettes are not the face outline).
    const auto landmark_vertex = [&](int ibug_number) -> int {
        for (std::size_t i = 0; i < fm.landmarks.landmark.size(); ++i)
            if (fm.landmarks.landmark[i] == ibug_number - 1)
                return fm.landmarks.vertex[i];
        return -1;
    };
    const int eye_r = landmark_vertex(37), eye_l = landmark_vertex(46), chin = landmark_vertex(9);
    const int mouth_r = landmark_vertex(49), mouth_l = landmark_vertex(55),
              lip = landmark_vertex(58);
    std::vector<char> plausible(std::size_t(vertex_count), 0);
    if (eye_r >= 0 && eye_l >= 0 && chin >= 0 && mouth_r >= 0 && mouth_l >= 0 && lip >= 0 &&
        options.fit_contour) {
        const double x_centre = 0.5 * (mean_vertex(m, eye_r).x() + mean_vertex(m, eye_l).x());
        const double y_eye = 0.5 * (mean_vertex(m, eye_r).y() + mean_vertex(m, eye_l).y());
        const double y_chin = mean_vertex(m, chin).y();
        const double x_mouth =
            0.5 * std::abs(mean_vertex(m, mouth_l).x() - mean_vertex(m, mouth_r).x());
        const double y_lip = mean_vertex(m, lip).y();
        std::vector<char> in_zone(std::size_t(vertex_count), 0);
        for (Eigen::Index v = 0; v < vertex_count; ++v) {
            const Vec3 p = mean_vertex(m, v);
            const double dx = std::abs(p.x() - x_centre);
            in_zone[std::size_t(v)] =
                p.y() < y_eye + 0.1 * (y_eye - y_chin) &&
                (dx > 1.1 * x_mouth || p.y() < y_lip - 0.3 * (y_lip - y_chin));
        }
        // Keep the vertices that are on the silhouette of the mean face for some pose a photo
        // may show (yaw +-60, pitch +-30 degrees).
        std::vector<Vec3> normals(static_cast<std::size_t>(faces));
        for (Eigen::Index f = 0; f < faces; ++f) {
            const Vec3 a = mean_vertex(m, m.triangles(f, 0)), b = mean_vertex(m, m.triangles(f, 1)),
                       c = mean_vertex(m, m.triangles(f, 2));
            normals[std::size_t(f)] = (b - a).cross(c - a);
        }
        for (double yaw = -60; yaw <= 60; yaw += 5)
            for (double pitch = -30; pitch <= 30; pitch += 10) {
                const Eigen::Matrix3f r = rotation_from_pose({yaw, pitch, 0});
                const Vec3 view = r.row(2).cast<double>().transpose();
                for (std::size_t e = 0; e < fm.edges.adjacent_faces.size(); ++e) {
                    const auto& f = fm.edges.adjacent_faces[e];
                    if (f[0] < 0 || f[1] < 0)
                        continue;
                    if ((normals[std::size_t(f[0])].dot(view) > 0) ==
                        (normals[std::size_t(f[1])].dot(view) > 0))
                        continue;
                    for (int v : fm.edges.adjacent_vertices[e])
                        if (in_zone[std::size_t(v)])
                            plausible[std::size_t(v)] = 1;
                }
            }
    }
    // Candidate edges: inner edges with a plausible end; their faces' corners join the region.
    std::vector<int> candidate_list;
    for (Eigen::Index v = 0; v < vertex_count; ++v)
        if (plausible[std::size_t(v)]) {
            candidate_list.push_back(int(v));
            wanted[std::size_t(v)] = 1;
        }
    std::vector<std::size_t> edges;
    for (std::size_t e = 0; e < fm.edges.adjacent_faces.size(); ++e) {
        const auto& f = fm.edges.adjacent_faces[e];
        const auto& v = fm.edges.adjacent_vertices[e];
        if (f[0] < 0 || f[1] < 0 || !(plausible[std::size_t(v[0])] || plausible[std::size_t(v[1])]))
            continue;
        edges.push_back(e);
        for (int face_index : f)
            for (int c = 0; c < 3; ++c)
                wanted[std::size_t(m.triangles(face_index, c))] = 1;
    }
    build_region(wanted);
    for (std::size_t e : edges) {
        CandidateEdge ce;
        for (int k = 0; k < 2; ++k) {
            const int f = fm.edges.adjacent_faces[e][std::size_t(k)];
            for (int c = 0; c < 3; ++c)
                ce.faces[std::size_t(k)][std::size_t(c)] =
                    region_row[std::size_t(m.triangles(f, c))];
            const int v = fm.edges.adjacent_vertices[e][std::size_t(k)];
            ce.rows[std::size_t(k)] = plausible[std::size_t(v)] ? region_row[std::size_t(v)] : -1;
        }
        const int v0 = fm.edges.adjacent_vertices[e][0];
        ce.side =
            mean_vertex(m, v0).x() < 0.5 * (mean_vertex(m, eye_r).x() + mean_vertex(m, eye_l).x())
                ? 0
                : 1;
        candidate_edges.push_back(ce);
    }

    for (std::size_t i = 0; i < fm.landmarks.vertex.size(); ++i) {
        mapped_landmark.push_back(fm.landmarks.landmark[i]);
        mapped_row.push_back(region_row[std::size_t(fm.landmarks.vertex[i])]);
    }
    if (options.fit_contour) {
        contour_landmark[0] = fm.landmarks.contour_right;
        contour_landmark[1] = fm.landmarks.contour_left;
        for (int v : fm.contour.right)
            contour_rows[0].push_back(region_row[std::size_t(v)]);
        for (int v : fm.contour.left)
            contour_rows[1].push_back(region_row[std::size_t(v)]);
    }

    std::vector<int> handles = fm.landmarks.vertex;
    for (int v : fm.contour.right)
        handles.push_back(v);
    for (int v : fm.contour.left)
        handles.push_back(v);
    if (options.refine)
        prepare_refinement(handles, candidate_list);
}

void Fitter::Impl::prepare_refinement(const std::vector<int>& fixed_handles,
                                      const std::vector<int>& candidates) {
    const model::MorphableModel& m = face->model;
    const Eigen::Index n = vertex_count;
    // Handles: the mapped and contour vertices, and the silhouette candidates thinned to
    // options.handle_spacing; every candidate is represented by its nearest handle.
    handle_of.assign(std::size_t(n), -1);
    std::vector<int> handles;
    const auto add_handle = [&](int v) {
        if (handle_of[std::size_t(v)] >= 0 && handles[std::size_t(handle_of[std::size_t(v)])] == v)
            return;
        handle_of[std::size_t(v)] = int(handles.size());
        handles.push_back(v);
    };
    for (int v : fixed_handles)
        add_handle(v);
    const double spacing2 = options.handle_spacing * options.handle_spacing;
    for (int v : candidates) {
        const Vec3 p = mean_vertex(m, v);
        int best = -1;
        double best_d = std::numeric_limits<double>::infinity();
        for (std::size_t h = 0; h < handles.size(); ++h) {
            const double d = (mean_vertex(m, handles[h]) - p).squaredNorm();
            if (d < best_d)
                best_d = d, best = int(h);
        }
        if (best >= 0 && best_d < spacing2)
            handle_of[std::size_t(v)] = best;
        else
            add_handle(v);
    }

    // Smoothness: uniform Laplacian scaled to model units (4 / h^2 (I - D^-1 A) ~ -Laplace),
    // Q = L^T L + I / radius^4: offsets fade out over about `radius`.
    std::vector<std::vector<int>> neighbours(static_cast<std::size_t>(n));
    double edge_sum = 0;
    long edge_count = 0;
    for (Eigen::Index f = 0; f < m.triangles.rows(); ++f)
        for (int c = 0; c < 3; ++c) {
            const int a = m.triangles(f, c), b = m.triangles(f, (c + 1) % 3);
            neighbours[std::size_t(a)].push_back(b);
            neighbours[std::size_t(b)].push_back(a);
            edge_sum += (mean_vertex(m, a) - mean_vertex(m, b)).norm();
            ++edge_count;
        }
    const double h = edge_sum / double(std::max(edge_count, 1L));
    std::vector<Eigen::Triplet<double>> triplets;
    for (Eigen::Index v = 0; v < n; ++v) {
        auto& nb = neighbours[std::size_t(v)];
        std::sort(nb.begin(), nb.end());
        nb.erase(std::unique(nb.begin(), nb.end()), nb.end());
        const double k = 4.0 / (h * h);
        triplets.emplace_back(int(v), int(v), nb.empty() ? 0.0 : k);
        for (int u : nb)
            triplets.emplace_back(int(v), u, -k / double(nb.size()));
    }
    Eigen::SparseMatrix<double> lap(n, n);
    lap.setFromTriplets(triplets.begin(), triplets.end());
    Eigen::SparseMatrix<double> q = lap.transpose() * lap;
    const double r2 = options.refine_radius * options.refine_radius;
    for (Eigen::Index v = 0; v < n; ++v)
        q.coeffRef(v, v) += 1.0 / (r2 * r2);
    Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> solver(q);
    if (solver.info() != Eigen::Success)
        fail(ErrorKind::model, "{}: refinement system is singular", face->dir.string());
    MatrixXd rhs = MatrixXd::Zero(n, Eigen::Index(handles.size()));
    for (std::size_t j = 0; j < handles.size(); ++j)
        rhs(handles[j], Eigen::Index(j)) = 1.0;
    green = solver.solve(rhs).cast<float>();
}

Fitter::Fitter(const model::FaceModel& model, const FitOptions& options)
    : impl_(std::make_unique<Impl>()) {
    options.validate();
    impl_->face = &model;
    impl_->options = options;
    impl_->prepare();
}
Fitter::~Fitter() = default;
Fitter::Fitter(Fitter&&) noexcept = default;
Fitter& Fitter::operator=(Fitter&&) noexcept = default;
const FitOptions& Fitter::options() const noexcept {
    return impl_->options;
}
const model::FaceModel& Fitter::model() const noexcept {
    return *impl_->face;
}

namespace {

void check_photo(const PhotoInput& photo, std::size_t index) {
    const std::size_t number = index + 1;
    if (photo.image_width <= 0 || photo.image_height <= 0)
        fail(ErrorKind::input, "photo {}: image size {} x {} is not positive", number,
             photo.image_width, photo.image_height);
    const double w = photo.image_width, h = photo.image_height;
    Vec2 centre = Vec2::Zero();
    for (std::size_t i = 0; i < landmark_count; ++i) {
        const Eigen::Vector2f& p = photo.landmarks.points[i];
        if (!p.allFinite())
            fail(ErrorKind::input, "photo {}: landmark {} is not a finite number", number, i + 1);
        // dlib places points of a face cut by the border slightly outside the photo; far
        // outside means the points do not belong to this photo.
        if (p.x() < -0.25 * w || p.x() > 1.25 * w || p.y() < -0.25 * h || p.y() > 1.25 * h)
            fail(ErrorKind::input,
                 "photo {}: landmark {} at ({:.1f}, {:.1f}) lies outside the {} x {} photo", number,
                 i + 1, p.x(), p.y(), photo.image_width, photo.image_height);
        centre += p.cast<double>();
    }
    centre /= double(landmark_count);
    Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();
    for (const auto& p : photo.landmarks.points) {
        const Vec2 d = p.cast<double>() - centre;
        cov += d * d.transpose();
    }
    cov /= double(landmark_count);
    const Eigen::Vector2d ev = Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d>(cov).eigenvalues();
    // A face's landmarks spread in both directions (the eyes are a third of the face apart from
    // the chin); a tiny minor spread means one line or one point.
    if (!(ev(1) > 1e-6) || ev(0) < 1e-3 * ev(1))
        fail(ErrorKind::input,
             "photo {}: the 68 landmarks lie on one line or one point (not a face)", number);
    if ((photo.landmarks.points[ibug(37)] - photo.landmarks.points[ibug(46)]).norm() <= 0)
        fail(ErrorKind::input, "photo {}: the outer eye corners (ibug 37, 46) coincide", number);
}

/// Per-photo state of the iterations.
struct PhotoState {
    Camera camera;
    VectorXd psi;
    MatrixXd shape;  // 3 x |R| current region positions
    std::vector<int> corr_landmark, corr_row;
};

}  // namespace

JointFit Fitter::fit(const std::vector<PhotoInput>& photos) const {
    const Impl& im = *impl_;
    const FitOptions& opt = im.options;
    if (photos.empty())
        fail(ErrorKind::usage, "fit: no photo given");
    for (std::size_t i = 0; i < photos.size(); ++i)
        check_photo(photos[i], i);
    const int k_id = im.identity_count, k_ex = im.expression_count;
    const Eigen::Index regions = Eigen::Index(im.region_vertex.size());

    VectorXd alpha = VectorXd::Zero(k_id);
    std::vector<PhotoState> states(photos.size());
    for (PhotoState& s : states)
        s.psi = VectorXd::Zero(k_ex);

    const auto update_shape = [&](PhotoState& s) {
        s.shape.resize(3, regions);
        Eigen::Map<VectorXd> out(s.shape.data(), 3 * regions);
        out = Eigen::Map<const VectorXd>(im.region_mean.data(), 3 * regions);
        out.noalias() += im.region_basis * alpha;
        if (k_ex > 0)
            out.noalias() += im.region_blend * s.psi;
    };
    const auto point = [&](const PhotoState& s, int row) -> Vec3 { return s.shape.col(row); };

    // Contour correspondences: each contour landmark to the nearest projection among its side's
    // model contour vertices and the vertices currently on the occluding silhouette.
    std::vector<int> silhouette_side[2];
    const auto match_contour = [&](PhotoState& s, const PhotoInput& photo) {
        s.corr_landmark.assign(im.mapped_landmark.begin(), im.mapped_landmark.end());
        s.corr_row.assign(im.mapped_row.begin(), im.mapped_row.end());
        if (!opt.fit_contour)
            return;
        const Vec3 view = s.camera.rotation.row(2).transpose();
        for (auto& list : silhouette_side)
            list.clear();
        for (const auto& e : im.candidate_edges) {
            double facing[2];
            for (int k = 0; k < 2; ++k) {
                const auto& f = e.faces[std::size_t(k)];
                const Vec3 a = point(s, f[0]), b = point(s, f[1]), c = point(s, f[2]);
                facing[k] = (b - a).cross(c - a).dot(view);
            }
            if ((facing[0] > 0) == (facing[1] > 0))
                continue;
            for (int row : e.rows)
                if (row >= 0)
                    silhouette_side[e.side].push_back(row);
        }
        const Eigen::Matrix<double, 2, 3> proj = s.camera.projection();
        for (int side = 0; side < 2; ++side) {
            for (int l : im.contour_landmark[std::size_t(side)]) {
                const Vec2 target = photo.landmarks.points[std::size_t(l)].cast<double>();
                int best = -1;
                double best_d = std::numeric_limits<double>::infinity();
                const auto consider = [&](int row) {
                    const double d =
                        (proj * point(s, row) + s.camera.translation - target).squaredNorm();
                    if (d < best_d)
                        best_d = d, best = row;
                };
                for (int row : im.contour_rows[std::size_t(side)])
                    consider(row);
                for (int row : silhouette_side[side])
                    consider(row);
                if (best >= 0) {
                    s.corr_landmark.push_back(l);
                    s.corr_row.push_back(best);
                }
            }
        }
    };
    const auto estimate_pose = [&](PhotoState& s, const PhotoInput& photo) {
        std::vector<Vec3> model_points;
        std::vector<Vec2> image_points;
        for (std::size_t i = 0; i < s.corr_row.size(); ++i) {
            model_points.push_back(point(s, s.corr_row[i]));
            image_points.push_back(
                photo.landmarks.points[std::size_t(s.corr_landmark[i])].cast<double>());
        }
        s.camera = estimate_camera(model_points, image_points);
    };
    // Cost in model units: sum of squared reprojection errors / scale^2.
    const auto data_cost = [&](const PhotoState& s, const PhotoInput& photo, double weight_scale) {
        const Eigen::Matrix<double, 2, 3> proj = s.camera.projection();
        double cost = 0;
        for (std::size_t i = 0; i < s.corr_row.size(); ++i) {
            const Vec2 r = photo.landmarks.points[std::size_t(s.corr_landmark[i])].cast<double>() -
                           (proj * point(s, s.corr_row[i]) + s.camera.translation);
            cost += r.squaredNorm();
        }
        return cost / (weight_scale * weight_scale);
    };

    // Start: the mean face, an affine camera from the mapped points, then the contour matches.
    for (std::size_t p = 0; p < photos.size(); ++p) {
        PhotoState& s = states[p];
        update_shape(s);
        s.corr_landmark = im.mapped_landmark;
        s.corr_row = im.mapped_row;
        estimate_pose(s, photos[p]);
        match_contour(s, photos[p]);
        estimate_pose(s, photos[p]);
    }

    // Then Levenberg-Marquardt on all parameters at once: the shared identity and, per photo,
    // rotation (a small-angle update), scale, translation and expression (kept in its bounds).
    // Solving them together avoids the slow zig-zag of alternating pose and shape, whose
    // coupling (depth of the face vs. pitch and yaw) is strong. Residuals are divided by the
    // camera scale, so the data term is in model units.
    const int per_photo = 6 + k_ex;
    const Eigen::Index unknowns = k_id + Eigen::Index(photos.size()) * per_photo;
    MatrixXd normal(unknowns, unknowns);
    VectorXd gradient(unknowns);
    Eigen::Matrix<double, 2, Eigen::Dynamic> jac(2, unknowns);
    const auto total_cost = [&](const VectorXd& a, const std::vector<PhotoState>& st) {
        double cost = opt.identity_prior_weight * a.squaredNorm();
        for (std::size_t p = 0; p < photos.size(); ++p)
            cost += data_cost(st[p], photos[p], states[p].camera.scale) +
                    opt.expression_prior_weight * st[p].psi.squaredNorm();
        return cost;
    };
    double damping = 1e-3;
    int iteration = 0;
    for (; iteration < opt.max_iterations; ++iteration) {
        for (std::size_t p = 0; p < photos.size(); ++p)
            match_contour(states[p], photos[p]);
        const double cost = total_cost(alpha, states);
        normal.setZero();
        gradient.setZero();
        for (std::size_t p = 0; p < photos.size(); ++p) {
            const PhotoState& s = states[p];
            const Eigen::Matrix<double, 2, 3> proj = s.camera.projection();
            const double w = 1.0 / (s.camera.scale * s.camera.scale);
            const Eigen::Index base = k_id + Eigen::Index(p) * per_photo;
            for (std::size_t i = 0; i < s.corr_row.size(); ++i) {
                const int row = s.corr_row[i];
                const Vec3 x = point(s, row);
                const Vec3 y = s.camera.rotation * x;
                const Vec2 r =
                    photos[p].landmarks.points[std::size_t(s.corr_landmark[i])].cast<double>() -
                    (proj * x + s.camera.translation);
                jac.setZero();
                jac.leftCols(k_id).noalias() = proj * im.region_basis.middleRows(3 * row, 3);
                Mat3 cross;
                cross << 0, -y.z(), y.y(), y.z(), 0, -y.x(), -y.y(), y.x(), 0;  // [y]x
                Eigen::Matrix<double, 2, 3> p_rows;
                p_rows << 1, 0, 0, 0, -1, 0;
                jac.block(0, base, 2, 3).noalias() = -s.camera.scale * p_rows * cross;
                jac.col(base + 3) = p_rows * y;
                jac.block(0, base + 4, 2, 2).setIdentity();
                if (k_ex > 0)
                    jac.block(0, base + 6, 2, k_ex).noalias() =
                        proj * im.region_blend.middleRows(3 * row, 3);
                // Only the identity block and this photo's block are non-zero.
                const auto add = [&](Eigen::Index r0, Eigen::Index n0, Eigen::Index r1,
                                     Eigen::Index n1) {
                    normal.block(r0, r1, n0, n1).noalias() +=
                        w * jac.middleCols(r0, n0).transpose() * jac.middleCols(r1, n1);
                };
                add(0, k_id, 0, k_id);
                add(0, k_id, base, per_photo);
                add(base, per_photo, base, per_photo);
                gradient.head(k_id).noalias() += w * jac.leftCols(k_id).transpose() * r;
                gradient.segment(base, per_photo).noalias() +=
                    w * jac.middleCols(base, per_photo).transpose() * r;
            }
        }
        for (std::size_t p = 0; p < photos.size(); ++p) {
            const Eigen::Index base = k_id + Eigen::Index(p) * per_photo;
            normal.block(base, 0, per_photo, k_id) =
                normal.block(0, base, k_id, per_photo).transpose();
            if (k_ex > 0) {
                normal.block(base + 6, base + 6, k_ex, k_ex).diagonal().array() +=
                    opt.expression_prior_weight;
                gradient.segment(base + 6, k_ex) -= opt.expression_prior_weight * states[p].psi;
            }
        }
        normal.topLeftCorner(k_id, k_id).diagonal().array() += opt.identity_prior_weight;
        gradient.head(k_id) -= opt.identity_prior_weight * alpha;
        // Bounds on the expression: a weight at a bound that the step would push outwards is
        // held fixed this iteration (active set), so the bound does not stall the steps.
        for (std::size_t p = 0; p < photos.size(); ++p)
            for (int j = 0; j < k_ex; ++j) {
                const Eigen::Index u = k_id + Eigen::Index(p) * per_photo + 6 + j;
                const double value = states[p].psi(j);
                if ((value <= 0.0 && gradient(u) < 0) ||
                    (value >= opt.max_expression_weight && gradient(u) > 0)) {
                    const double diagonal = normal(u, u);
                    normal.row(u).setZero();
                    normal.col(u).setZero();
                    normal(u, u) = diagonal;
                    gradient(u) = 0;
                }
            }

        // Try steps with growing damping until the cost goes down.
        bool improved = false;
        double new_cost = cost;
        for (int attempt = 0; attempt < 8 && !improved; ++attempt) {
            MatrixXd damped = normal;
            damped.diagonal().array() += damping * (normal.diagonal().array() + 1e-9);
            const VectorXd step = damped.ldlt().solve(gradient);
            if (!step.allFinite())
                break;
            VectorXd new_alpha = alpha + step.head(k_id);
            std::vector<PhotoState> trial = states;
            for (std::size_t p = 0; p < photos.size(); ++p) {
                PhotoState& s = trial[p];
                const Eigen::Index base = k_id + Eigen::Index(p) * per_photo;
                const Vec3 omega = step.segment<3>(base);
                if (omega.norm() > 0)
                    s.camera.rotation =
                        Eigen::AngleAxisd(omega.norm(), omega.normalized()).toRotationMatrix() *
                        s.camera.rotation;
                s.camera.scale =
                    std::max(s.camera.scale + step(base + 3), 1e-3 * states[p].camera.scale);
                s.camera.translation += step.segment<2>(base + 4);
                if (k_ex > 0)
                    s.psi = (s.psi + step.segment(base + 6, k_ex))
                                .cwiseMax(0.0)
                                .cwiseMin(opt.max_expression_weight);
            }
            const VectorXd saved_alpha = alpha;
            alpha = new_alpha;
            for (PhotoState& s : trial)
                update_shape(s);
            new_cost = total_cost(alpha, trial);
            if (new_cost < cost) {
                states = std::move(trial);
                damping = std::max(damping * 0.3, 1e-7);
                improved = true;
            } else {
                alpha = saved_alpha;
                damping *= 10.0;
            }
        }
        if (!improved || cost - new_cost <= opt.tolerance * cost) {
            ++iteration;
            break;
        }
    }
    for (PhotoState& s : states)
        update_shape(s);

    JointFit result;
    result.identity = alpha.cast<float>();
    result.iterations = iteration;
    const model::MorphableModel& m = im.face->model;
    for (std::size_t p = 0; p < photos.size(); ++p) {
        PhotoState& s = states[p];
        match_contour(s, photos[p]);
        PhotoFit out;
        out.camera = to_public(s.camera);
        out.pose = pose_from_rotation(out.camera.rotation);
        out.expression = s.psi.cast<float>();
        out.model_mesh = m.instance(result.identity, out.expression);
        for (std::size_t i = 0; i < s.corr_row.size(); ++i) {
            out.correspondences.landmark.push_back(s.corr_landmark[i]);
            out.correspondences.vertex.push_back(im.region_vertex[std::size_t(s.corr_row[i])]);
        }
        const FaceLandmarks& marks = photos[p].landmarks;
        out.nme_model =
            reprojection_error(out.model_mesh.vertices, out.camera, marks, out.correspondences).nme;
        out.mesh = out.model_mesh;
        if (opt.refine) {
            // Collocation: offsets d = green * a (in the camera's x/y, model units) with
            // d(vertex_i) = residual_i / scale for every correspondence.
            const std::size_t n = out.correspondences.vertex.size();
            std::vector<int> vertices, handles;
            std::vector<Vec2> residuals;
            for (std::size_t i = 0; i < n; ++i) {
                const int v = out.correspondences.vertex[i];
                const Eigen::Vector3f proj =
                    out.camera.project(out.model_mesh.vertices.row(v).transpose());
                const Vec2 r =
                    (marks.points[std::size_t(out.correspondences.landmark[i])] - proj.head<2>())
                        .cast<double>();
                const Vec2 offset(r.x() / s.camera.scale, -r.y() / s.camera.scale);
                // Two landmarks on one vertex: the vertex goes to their mean.
                const auto same = std::find(vertices.begin(), vertices.end(), v);
                if (same != vertices.end()) {
                    const std::size_t j = std::size_t(same - vertices.begin());
                    residuals[j] = 0.5 * (residuals[j] + offset);
                    continue;
                }
                vertices.push_back(v);
                handles.push_back(im.handle_of[std::size_t(v)]);
                residuals.push_back(offset);
            }
            const Eigen::Index c = Eigen::Index(vertices.size());
            MatrixXd k(c, c);
            MatrixXd b(c, 2);
            for (Eigen::Index i = 0; i < c; ++i) {
                for (Eigen::Index j = 0; j < c; ++j)
                    k(i, j) = im.green(vertices[std::size_t(i)], handles[std::size_t(j)]);
                b.row(i) = residuals[std::size_t(i)].transpose();
            }
            // Regularised least squares, robust to two vertices sharing a handle.
            const double scale = k.diagonal().cwiseAbs().mean();
            MatrixXd normal = k.transpose() * k;
            normal.diagonal().array() += (opt.refine_softness + 1e-12) * scale * scale;
            const MatrixXd a = normal.ldlt().solve(k.transpose() * b);
            Eigen::Matrix<float, Eigen::Dynamic, 2> d =
                Eigen::Matrix<float, Eigen::Dynamic, 2>::Zero(im.vertex_count, 2);
            for (Eigen::Index j = 0; j < c; ++j) {
                const auto column = im.green.col(handles[std::size_t(j)]);
                d.col(0) += float(a(j, 0)) * column;
                d.col(1) += float(a(j, 1)) * column;
            }
            // Offset in the image plane: model offset = R^T (dx, dy, 0), as a row (dx, dy) R.
            out.mesh.vertices.noalias() += d * out.camera.rotation.topRows<2>();
            model::compute_vertex_normals(out.mesh.vertices, out.mesh.triangles, out.mesh.normals);
        }
        const ReprojectionError final_error =
            reprojection_error(out.mesh.vertices, out.camera, marks, out.correspondences);
        out.landmark_error_px = final_error.mean_px;
        out.nme = final_error.nme;
        result.photos.push_back(std::move(out));
    }
    return result;
}

JointFit fit_photos(const model::FaceModel& model, const std::vector<PhotoInput>& photos,
                    const FitOptions& options) {
    return Fitter(model, options).fit(photos);
}

}  // namespace facetween::fit
