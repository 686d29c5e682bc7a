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

#include <opencv2/core.hpp>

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

/// Model rows of a list of correspondences, split by coordinate: row i of basis[c] is the
/// identity basis row (scaled by the standard deviations) of coordinate c of correspondence i.
struct Rows {
    std::array<MatrixXd, 3> basis;  // n x K
    std::array<MatrixXd, 3> blend;  // n x E
    std::array<VectorXd, 3> mean;   // n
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
    if (!(contour_tangent_weight >= 0 && contour_tangent_weight <= 1))
        fail(ErrorKind::usage, "fit: contour_tangent_weight must be in [0, 1], got {}",
             contour_tangent_weight);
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
    std::vector<int> region_row;   // #V, -1 outside the region
    Eigen::MatrixXf region_mean;   // 3 x |R|
    Eigen::MatrixXf region_basis;  // 3|R| x K, scaled by sqrt(eigenvalues)
    Eigen::MatrixXf region_blend;  // 3|R| x E

    std::vector<int> mapped_landmark, mapped_row;
    // The mapped points' model rows, and the products of their identity rows by coordinate,
    // G_ab = basis[a]^T basis[b]: G_xx, G_yy, G_zz, G_xy + G_yx, G_xz + G_zx, G_yz + G_zy.
    Rows mapped;
    std::array<MatrixXd, 6> mapped_gram;
    std::array<std::vector<int>, 2> contour_landmark;  // right, left: ibug indices
    std::array<std::vector<int>, 2> contour_rows;      // model contour vertices (region rows)
    struct CandidateEdge {
        std::array<int, 2> faces;  // indices into candidate_faces
        std::array<int, 2> rows;   // candidate end vertices (region rows, -1 = not one)
        std::array<int, 2> ends;   // both end vertices (region rows)
        int side;                  // 0 right (x < 0), 1 left
    };
    std::vector<CandidateEdge> candidate_edges;
    std::vector<std::array<int, 3>> candidate_faces;  // region rows of the corners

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
        const Eigen::VectorXf sd = m.eigenvalues.array().sqrt();
        for (Eigen::Index r = 0; r < n; ++r) {
            const Eigen::Index v = region_vertex[std::size_t(r)];
            for (int c = 0; c < 3; ++c) {
                region_mean(c, r) = m.mean(3 * v + c);
                region_basis.row(3 * r + c) = m.basis.row(3 * v + c).cwiseProduct(sd.transpose());
                if (expression_count > 0)
                    region_blend.row(3 * r + c) = m.blendshapes.row(3 * v + c);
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
    std::vector<int> face_slot(std::size_t(faces), -1);
    for (std::size_t e : edges) {
        CandidateEdge ce;
        for (int k = 0; k < 2; ++k) {
            const int f = fm.edges.adjacent_faces[e][std::size_t(k)];
            if (face_slot[std::size_t(f)] < 0) {
                face_slot[std::size_t(f)] = int(candidate_faces.size());
                candidate_faces.push_back({region_row[std::size_t(m.triangles(f, 0))],
                                           region_row[std::size_t(m.triangles(f, 1))],
                                           region_row[std::size_t(m.triangles(f, 2))]});
            }
            ce.faces[std::size_t(k)] = face_slot[std::size_t(f)];
            const int v = fm.edges.adjacent_vertices[e][std::size_t(k)];
            ce.rows[std::size_t(k)] = plausible[std::size_t(v)] ? region_row[std::size_t(v)] : -1;
            ce.ends[std::size_t(k)] = region_row[std::size_t(v)];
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
    const Eigen::Index n_mapped = Eigen::Index(mapped_row.size());
    for (int c = 0; c < 3; ++c) {
        mapped.basis[c].resize(n_mapped, identity_count);
        mapped.blend[c].resize(n_mapped, expression_count);
        mapped.mean[c].resize(n_mapped);
        for (Eigen::Index i = 0; i < n_mapped; ++i) {
            const int row = mapped_row[std::size_t(i)];
            mapped.basis[c].row(i) = region_basis.row(3 * row + c).cast<double>();
            mapped.blend[c].row(i) = region_blend.row(3 * row + c).cast<double>();
            mapped.mean[c](i) = region_mean(c, row);
        }
    }
    for (int c = 0; c < 3; ++c)
        mapped_gram[std::size_t(c)] = mapped.basis[c].transpose() * mapped.basis[c];
    const std::array<std::array<int, 2>, 3> pairs{{{0, 1}, {0, 2}, {1, 2}}};
    for (std::size_t k = 0; k < 3; ++k) {
        const MatrixXd g = mapped.basis[pairs[k][0]].transpose() * mapped.basis[pairs[k][1]];
        mapped_gram[3 + k] = g + g.transpose();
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

namespace {

/// out.col(j) = Q^-1 e_(columns[j]) for a factorised Q = P^T L D L^T P. Eigen's solve with a
/// matrix right-hand side reads the whole factor once per column, so on a large mesh its
/// memory traffic dominates; here blocks of columns share one pass over the factor (each entry
/// updates a row of the block), the forward pass skips the rows still zero (a unit vector
/// reaches only its elimination-tree ancestors), and blocks run in parallel. The first column
/// of every block is checked against `q`: false when its relative residual is not small.
bool solve_unit_columns(const Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>>& solver,
                        const Eigen::SparseMatrix<double>& q, const std::vector<int>& columns,
                        Eigen::MatrixXf& out) {
    constexpr int block = 32;
    using Block = Eigen::Matrix<double, Eigen::Dynamic, block, Eigen::RowMajor>;
    const Eigen::SparseMatrix<double>& l = solver.matrixL().nestedExpression();
    const Eigen::VectorXd& d = solver.vectorD();
    const auto& perm = solver.permutationP().indices();  // (P b)(perm(v)) = b(v)
    const Eigen::Index n = l.rows();
    const int* start = l.outerIndexPtr();
    const int* row = l.innerIndexPtr();
    const double* value = l.valuePtr();
    const int blocks = int((columns.size() + block - 1) / block);
    std::vector<char> solved(std::size_t(blocks), 0);
    cv::parallel_for_(cv::Range(0, blocks), [&](const cv::Range& range) {
        Block x(n, block);
        Eigen::VectorXd check(n);
        for (int b = range.start; b < range.end; ++b) {
            const std::size_t first = std::size_t(b) * block;
            const std::size_t count = std::min<std::size_t>(block, columns.size() - first);
            x.setZero();
            Eigen::Index top = n;
            for (std::size_t k = 0; k < count; ++k) {
                const Eigen::Index r = perm(columns[first + k]);
                x(r, Eigen::Index(k)) = 1.0;
                top = std::min(top, r);
            }
            // L y = P e (L unit lower triangular, stored by columns below the diagonal).
            for (Eigen::Index j = top; j < n; ++j) {
                const auto xj = x.row(j);
                if (xj.isZero(0.0))
                    continue;
                for (int p = start[j]; p < start[j + 1]; ++p)
                    if (row[p] > j)
                        x.row(row[p]).noalias() -= value[p] * xj;
            }
            // D z = y, then L^T w = z.
            for (Eigen::Index j = 0; j < n; ++j)
                x.row(j) /= d(j);
            for (Eigen::Index j = n - 1; j >= 0; --j) {
                Eigen::Matrix<double, 1, block> sum = x.row(j);
                for (int p = start[j]; p < start[j + 1]; ++p)
                    if (row[p] > j)
                        sum.noalias() -= value[p] * x.row(row[p]);
                x.row(j) = sum;
            }
            for (Eigen::Index v = 0; v < n; ++v) {
                for (std::size_t k = 0; k < count; ++k)
                    out(v, Eigen::Index(first + k)) = float(x(perm(v), Eigen::Index(k)));
                check(v) = x(perm(v), 0);
            }
            Eigen::VectorXd residual = q * check;
            residual(columns[first]) -= 1.0;
            solved[std::size_t(b)] = residual.allFinite() && residual.norm() < 1e-6;
        }
    });
    return std::all_of(solved.begin(), solved.end(), [](char ok) { return ok != 0; });
}

}  // namespace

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
    green.resize(n, Eigen::Index(handles.size()));
    if (!solve_unit_columns(solver, q, handles, green))
        fail(ErrorKind::model, "{}: refinement system could not be solved accurately",
             face->dir.string());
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

/// Parameters of one photo that a Levenberg-Marquardt step changes, and the positions of the
/// correspondence vertices for them.
struct PhotoParams {
    Camera camera;
    VectorXd psi;
    MatrixXd points;  // 3 x n
};

/// Per-photo state of the iterations.
struct PhotoState {
    PhotoParams params;
    Eigen::MatrixXf shape;  // 3 x |R| region positions (silhouette and contour matching only)
    std::vector<int> corr_landmark, corr_row;
    // Per contour correspondence (after the mapped ones): the residual's frame, rows the
    // outline's normal and its tangent scaled by the tangent weight, both in the image.
    std::vector<Eigen::Matrix2d> frame;
    Rows rows;        // of corr_row
    MatrixXd target;  // 2 x n landmark positions (pixels)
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
    const Eigen::Index n_mapped = Eigen::Index(im.mapped_row.size());

    VectorXd alpha = VectorXd::Zero(k_id);
    std::vector<PhotoState> states(photos.size());
    for (PhotoState& s : states)
        s.params.psi = VectorXd::Zero(k_ex);

    // Positions of the whole region: once per contour matching, not in the inner steps; the
    // identity part is shared by all photos.
    Eigen::VectorXf region_neutral =
        Eigen::Map<const Eigen::VectorXf>(im.region_mean.data(), 3 * regions);
    const auto update_region_neutral = [&] {
        region_neutral = Eigen::Map<const Eigen::VectorXf>(im.region_mean.data(), 3 * regions);
        region_neutral.noalias() += im.region_basis * alpha.cast<float>();
    };
    const auto update_region = [&](PhotoState& s) {
        s.shape.resize(3, regions);
        Eigen::Map<Eigen::VectorXf> out(s.shape.data(), 3 * regions);
        out = region_neutral;
        if (k_ex > 0)
            out.noalias() += im.region_blend * s.params.psi.cast<float>();
    };
    // The model rows of the current correspondences and their landmark positions.
    const auto gather = [&](PhotoState& s, const PhotoInput& photo) {
        const Eigen::Index n = Eigen::Index(s.corr_row.size());
        for (int c = 0; c < 3; ++c) {
            Rows& r = s.rows;
            r.basis[c].resize(n, k_id);
            r.blend[c].resize(n, k_ex);
            r.mean[c].resize(n);
            r.basis[c].topRows(n_mapped) = im.mapped.basis[c];
            r.blend[c].topRows(n_mapped) = im.mapped.blend[c];
            r.mean[c].head(n_mapped) = im.mapped.mean[c];
            for (Eigen::Index i = n_mapped; i < n; ++i) {
                const Eigen::Index row = 3 * Eigen::Index(s.corr_row[std::size_t(i)]) + c;
                r.basis[c].row(i) = im.region_basis.row(row).cast<double>();
                if (k_ex > 0)
                    r.blend[c].row(i) = im.region_blend.row(row).cast<double>();
                r.mean[c](i) = im.region_mean(c, s.corr_row[std::size_t(i)]);
            }
        }
        s.target.resize(2, n);
        for (Eigen::Index i = 0; i < n; ++i)
            s.target.col(i) =
                photo.landmarks.points[std::size_t(s.corr_landmark[std::size_t(i)])].cast<double>();
    };
    const auto update_points = [&](const Rows& r, const VectorXd& a, PhotoParams& q) {
        const Eigen::Index n = r.mean[0].size();
        q.points.resize(3, n);
        for (int c = 0; c < 3; ++c) {
            VectorXd v = r.mean[c];
            v.noalias() += r.basis[c] * a;
            if (k_ex > 0)
                v.noalias() += r.blend[c] * q.psi;
            q.points.row(c) = v.transpose();
        }
    };

    // Contour correspondences: each contour landmark to the nearest projection among its side's
    // model contour vertices and the vertices currently on the occluding silhouette, with the
    // outline's direction there (from the contour's neighbours and the silhouette edges).
    struct Candidate {
        int row;
        Vec2 projected;
        Vec2 tangent;
    };
    std::array<std::vector<Candidate>, 2> candidates;
    // The contour joins once the mapped points alone have converged (see the iterations).
    bool contour_phase = false;
    constexpr double start_tolerance = 1e-2;
    std::vector<char> facing;
    std::vector<int> slot;
    const auto match_contour = [&](PhotoState& s, const PhotoInput& photo) {
        s.corr_landmark.assign(im.mapped_landmark.begin(), im.mapped_landmark.end());
        s.corr_row.assign(im.mapped_row.begin(), im.mapped_row.end());
        s.frame.clear();
        if (!opt.fit_contour || !contour_phase)
            return;
        const Camera& cam = s.params.camera;
        const Eigen::Vector3f view = cam.rotation.row(2).transpose().cast<float>();
        // Which way each candidate face looks (once per face, not per edge).
        facing.resize(im.candidate_faces.size());
        for (std::size_t f = 0; f < im.candidate_faces.size(); ++f) {
            const auto& c = im.candidate_faces[f];
            const Eigen::Vector3f a = s.shape.col(c[0]), b = s.shape.col(c[1]),
                                  d = s.shape.col(c[2]);
            facing[f] = (b - a).cross(d - a).dot(view) > 0;
        }
        // The candidates of each side (contour vertices, then silhouette vertices), each once,
        // projected once.
        slot.assign(std::size_t(regions), -1);
        const Eigen::Matrix<double, 2, 3> proj = cam.projection();
        const auto project = [&](int row) -> Vec2 {
            return proj * s.shape.col(row).cast<double>() + cam.translation;
        };
        for (auto& list : candidates)
            list.clear();
        // A candidate once per vertex; its tangent sums the directions given for it, each
        // turned to agree with the first.
        const auto add = [&](int side, int row, const Vec2& direction) {
            // slot: 2 * index + side (a vertex belongs to the side that gave it first).
            int& k = slot[std::size_t(row)];
            if (k < 0) {
                k = 2 * int(candidates[std::size_t(side)].size()) + side;
                candidates[std::size_t(side)].push_back({row, project(row), Vec2::Zero()});
            }
            if (k % 2 != side)
                return;
            Vec2& t = candidates[std::size_t(side)][std::size_t(k / 2)].tangent;
            t += t.dot(direction) < 0 ? Vec2(-direction) : direction;
        };
        for (int side = 0; side < 2; ++side) {
            const auto& list = im.contour_rows[std::size_t(side)];
            for (std::size_t k = 0; k < list.size(); ++k) {
                const int before = list[k > 0 ? k - 1 : k];
                const int after = list[k + 1 < list.size() ? k + 1 : k];
                add(side, list[k], (project(after) - project(before)).normalized());
            }
        }
        for (const auto& e : im.candidate_edges) {
            if (facing[std::size_t(e.faces[0])] == facing[std::size_t(e.faces[1])])
                continue;
            const Vec2 direction = (project(e.ends[1]) - project(e.ends[0])).normalized();
            for (int row : e.rows)
                if (row >= 0)
                    add(e.side, row, direction);
        }
        for (int side = 0; side < 2; ++side) {
            for (int l : im.contour_landmark[std::size_t(side)]) {
                const Vec2 target = photo.landmarks.points[std::size_t(l)].cast<double>();
                const Candidate* best = nullptr;
                double best_d = std::numeric_limits<double>::infinity();
                for (const Candidate& c : candidates[std::size_t(side)]) {
                    const double d = (c.projected - target).squaredNorm();
                    if (d < best_d)
                        best_d = d, best = &c;
                }
                if (best) {
                    s.corr_landmark.push_back(l);
                    s.corr_row.push_back(best->row);
                    // Without a direction (one vertex alone) the residual stays as it is.
                    Eigen::Matrix2d frame = Eigen::Matrix2d::Identity();
                    const double length = best->tangent.norm();
                    if (length > 1e-9) {
                        const Vec2 t = best->tangent / length;
                        frame.row(0) = Vec2(-t.y(), t.x()).transpose();
                        frame.row(1) = opt.contour_tangent_weight * t.transpose();
                    }
                    s.frame.push_back(frame);
                }
            }
        }
    };
    const auto estimate_pose = [&](PhotoState& s) {
        const Eigen::Index n = s.target.cols();
        std::vector<Vec3> model_points(static_cast<std::size_t>(n));
        std::vector<Vec2> image_points(static_cast<std::size_t>(n));
        for (Eigen::Index i = 0; i < n; ++i) {
            model_points[std::size_t(i)] = s.params.points.col(i);
            image_points[std::size_t(i)] = s.target.col(i);
        }
        s.params.camera = estimate_camera(model_points, image_points);
    };
    // Squared reprojection error of the correspondences (pixels^2), the contour points' in their
    // frames.
    MatrixXd residual;
    const auto data_cost = [&](const PhotoState& s, const PhotoParams& q) {
        const Eigen::Matrix<double, 2, 3> proj = q.camera.projection();
        residual.noalias() = s.target - proj * q.points;
        residual.colwise() -= q.camera.translation;
        for (std::size_t i = 0; i < s.frame.size(); ++i) {
            const Vec2 r = s.frame[i] * Vec2(residual.col(n_mapped + Eigen::Index(i)));
            residual.col(n_mapped + Eigen::Index(i)) = r;
        }
        return residual.squaredNorm();
    };

    // Start: the mean face and an affine camera from the mapped points.
    for (std::size_t p = 0; p < photos.size(); ++p) {
        PhotoState& s = states[p];
        match_contour(s, photos[p]);
        gather(s, photos[p]);
        update_points(s.rows, alpha, s.params);
        estimate_pose(s);
    }

    // Then Levenberg-Marquardt on all parameters at once: the shared identity and, per photo,
    // rotation (a small-angle update), scale, translation and expression (kept in its bounds).
    // Solving them together avoids the slow zig-zag of alternating pose and shape, whose
    // coupling (depth of the face vs. pitch and yaw) is strong. Residuals are divided by the
    // camera scale, so the data term is in model units. The mapped points are fitted alone
    // first: matching the contour to the mean face in a rough pose pulls the shape into a
    // wrong outline that later matchings keep (noise-free synthetic trials ended up to 5
    // degrees off without this). Then the contour correspondences are matched
    // once per step (on the whole candidate region) and stay fixed for its trials, which
    // evaluate only the correspondence vertices (whatever the model's resolution); the linear
    // system uses precomputed products of the mapped points' basis rows for its identity block.
    const int per_photo = 6 + k_ex;
    const Eigen::Index unknowns = k_id + Eigen::Index(photos.size()) * per_photo;
    MatrixXd normal(unknowns, unknowns);
    VectorXd gradient(unknowns);
    std::vector<double> weight(photos.size());
    const auto total_cost = [&](const VectorXd& a, const std::vector<PhotoParams*>& q) {
        double cost = opt.identity_prior_weight * a.squaredNorm();
        for (std::size_t p = 0; p < photos.size(); ++p)
            cost += weight[p] * data_cost(states[p], *q[p]) +
                    opt.expression_prior_weight * q[p]->psi.squaredNorm();
        return cost;
    };
    std::vector<PhotoParams> trial(photos.size());
    std::vector<PhotoParams*> current(photos.size()), trying(photos.size());
    for (std::size_t p = 0; p < photos.size(); ++p) {
        current[p] = &states[p].params;
        trying[p] = &trial[p];
    }
    MatrixXd jac;
    Eigen::Matrix<double, 2, 3> p_rows;
    p_rows << 1, 0, 0, 0, -1, 0;

    // One LM step on fixed correspondences and weights; false when no step lowers the cost.
    // `decrease` is the cost's relative decrease.
    double damping = 1e-3;
    const auto set_weights = [&] {
        for (std::size_t p = 0; p < photos.size(); ++p)
            weight[p] = 1.0 / (states[p].params.camera.scale * states[p].params.camera.scale);
    };
    const auto lm_step = [&](double& decrease) {
        const double cost = total_cost(alpha, current);
        normal.setZero();
        gradient.setZero();
        for (std::size_t p = 0; p < photos.size(); ++p) {
            const PhotoState& s = states[p];
            const Camera& cam = s.params.camera;
            const Eigen::Matrix<double, 2, 3> proj = cam.projection();
            const double w = weight[p];
            const Eigen::Index base = k_id + Eigen::Index(p) * per_photo;
            const Eigen::Index n = s.target.cols();
            const Rows& r = s.rows;
            // Residuals and Jacobian: rows 0..n-1 the x, rows n..2n-1 the y of each point.
            jac.resize(2 * n, k_id + per_photo);
            VectorXd res(2 * n);
            const Eigen::Matrix2Xd projected = (proj * s.params.points).colwise() + cam.translation;
            res.head(n) = (s.target.row(0) - projected.row(0)).transpose();
            res.tail(n) = (s.target.row(1) - projected.row(1)).transpose();
            for (int d = 0; d < 2; ++d) {
                auto rows = jac.middleRows(d * n, n);
                rows.leftCols(k_id).noalias() = proj(d, 0) * r.basis[0];
                rows.leftCols(k_id).noalias() += proj(d, 1) * r.basis[1];
                rows.leftCols(k_id).noalias() += proj(d, 2) * r.basis[2];
                if (k_ex > 0) {
                    rows.rightCols(k_ex).noalias() = proj(d, 0) * r.blend[0];
                    rows.rightCols(k_ex).noalias() += proj(d, 1) * r.blend[1];
                    rows.rightCols(k_ex).noalias() += proj(d, 2) * r.blend[2];
                }
            }
            for (Eigen::Index i = 0; i < n; ++i) {
                const Vec3 y = cam.rotation * s.params.points.col(i);
                Mat3 cross;
                cross << 0, -y.z(), y.y(), y.z(), 0, -y.x(), -y.y(), y.x(), 0;  // [y]x
                const Eigen::Matrix<double, 2, 3> d_rot = -cam.scale * p_rows * cross;
                const Vec2 d_scale = p_rows * y;
                for (int d = 0; d < 2; ++d) {
                    const Eigen::Index row = d * n + i;
                    jac.block<1, 3>(row, k_id) = d_rot.row(d);
                    jac(row, k_id + 3) = d_scale(d);
                    jac(row, k_id + 4) = d == 0 ? 1.0 : 0.0;
                    jac(row, k_id + 5) = d == 1 ? 1.0 : 0.0;
                }
            }
            // The contour points' residuals and rows in their frames.
            for (std::size_t c = 0; c < s.frame.size(); ++c) {
                const Eigen::Index i = n_mapped + Eigen::Index(c);
                const Eigen::Matrix2d& f = s.frame[c];
                const Vec2 r = f * Vec2(res(i), res(n + i));
                res(i) = r.x();
                res(n + i) = r.y();
                const Eigen::RowVectorXd x = jac.row(i), y = jac.row(n + i);
                jac.row(i) = f(0, 0) * x + f(0, 1) * y;
                jac.row(n + i) = f(1, 0) * x + f(1, 1) * y;
            }
            const auto j_id = jac.leftCols(k_id);
            const auto j_local = jac.rightCols(per_photo);
            // Identity block: the mapped points' part from the precomputed products of their
            // basis rows, sum_i B_i^T (sPR)^T (sPR) B_i = s^2 sum_i B_i^T (I - v v^T) B_i with
            // v the viewing direction; the contour points' part from their Jacobian rows.
            const Vec3 v = cam.rotation.row(2).transpose();
            auto id_block = normal.topLeftCorner(k_id, k_id);
            const double s2w = cam.scale * cam.scale * w;
            id_block.noalias() += s2w * (1 - v.x() * v.x()) * im.mapped_gram[0];
            id_block.noalias() += s2w * (1 - v.y() * v.y()) * im.mapped_gram[1];
            id_block.noalias() += s2w * (1 - v.z() * v.z()) * im.mapped_gram[2];
            id_block.noalias() -= s2w * v.x() * v.y() * im.mapped_gram[3];
            id_block.noalias() -= s2w * v.x() * v.z() * im.mapped_gram[4];
            id_block.noalias() -= s2w * v.y() * v.z() * im.mapped_gram[5];
            const Eigen::Index n_contour = n - n_mapped;
            if (n_contour > 0)
                for (int d = 0; d < 2; ++d)
                    id_block.selfadjointView<Eigen::Lower>().rankUpdate(
                        j_id.middleRows(d * n + n_mapped, n_contour).transpose(), w);
            normal.block(0, base, k_id, per_photo).noalias() = w * j_id.transpose() * j_local;
            normal.block(base, base, per_photo, per_photo).noalias() =
                w * j_local.transpose() * j_local;
            gradient.head(k_id).noalias() += w * j_id.transpose() * res;
            gradient.segment(base, per_photo).noalias() = w * j_local.transpose() * res;
        }
        for (std::size_t p = 0; p < photos.size(); ++p) {
            const Eigen::Index base = k_id + Eigen::Index(p) * per_photo;
            normal.block(base, 0, per_photo, k_id) =
                normal.block(0, base, k_id, per_photo).transpose();
            if (k_ex > 0) {
                normal.block(base + 6, base + 6, k_ex, k_ex).diagonal().array() +=
                    opt.expression_prior_weight;
                gradient.segment(base + 6, k_ex) -=
                    opt.expression_prior_weight * states[p].params.psi;
            }
        }
        // The contour part above filled the lower triangle only.
        normal.topLeftCorner(k_id, k_id).triangularView<Eigen::StrictlyUpper>() =
            normal.topLeftCorner(k_id, k_id).transpose();
        normal.topLeftCorner(k_id, k_id).diagonal().array() += opt.identity_prior_weight;
        gradient.head(k_id) -= opt.identity_prior_weight * alpha;
        // Bounds on the expression: a weight at a bound that the step would push outwards is
        // held fixed this iteration (active set), so the bound does not stall the steps.
        for (std::size_t p = 0; p < photos.size(); ++p)
            for (int j = 0; j < k_ex; ++j) {
                const Eigen::Index u = k_id + Eigen::Index(p) * per_photo + 6 + j;
                const double value = states[p].params.psi(j);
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
        for (int attempt = 0; attempt < 8; ++attempt) {
            MatrixXd damped = normal;
            damped.diagonal().array() += damping * (normal.diagonal().array() + 1e-9);
            const Eigen::LLT<MatrixXd> llt(damped);
            const VectorXd step = llt.info() == Eigen::Success
                                      ? VectorXd(llt.solve(gradient))
                                      : VectorXd(damped.ldlt().solve(gradient));
            if (!step.allFinite())
                return false;
            const VectorXd new_alpha = alpha + step.head(k_id);
            for (std::size_t p = 0; p < photos.size(); ++p) {
                const PhotoParams& from = states[p].params;
                PhotoParams& q = trial[p];
                q.camera = from.camera;
                const Eigen::Index base = k_id + Eigen::Index(p) * per_photo;
                const Vec3 omega = step.segment<3>(base);
                if (omega.norm() > 0)
                    q.camera.rotation =
                        Eigen::AngleAxisd(omega.norm(), omega.normalized()).toRotationMatrix() *
                        from.camera.rotation;
                q.camera.scale =
                    std::max(from.camera.scale + step(base + 3), 1e-3 * from.camera.scale);
                q.camera.translation += step.segment<2>(base + 4);
                q.psi = from.psi;
                if (k_ex > 0)
                    q.psi = (from.psi + step.segment(base + 6, k_ex))
                                .cwiseMax(0.0)
                                .cwiseMin(opt.max_expression_weight);
                update_points(states[p].rows, new_alpha, q);
            }
            const double new_cost = total_cost(new_alpha, trying);
            if (new_cost < cost) {
                alpha = new_alpha;
                for (std::size_t p = 0; p < photos.size(); ++p)
                    std::swap(states[p].params, trial[p]);
                damping = std::max(damping * 0.3, 1e-7);
                decrease = (cost - new_cost) / cost;
                return true;
            }
            damping *= 10.0;
        }
        return false;
    };

    int iteration = 0;
    bool settled = false;        // the last step lowered the cost by less than the tolerance
    bool matched_final = false;  // the correspondences were matched for the final parameters
    std::vector<std::vector<int>> previous(photos.size());
    double cost_before_match = 0;
    double best_after_match = std::numeric_limits<double>::infinity();
    int stalls = 0;
    // The best parameters seen with their own matching: a new matching can raise the cost (a
    // vertex the step moved onto a landmark has left the silhouette), so the last state need
    // not be the best one. Kept: what the results below read (not the derived rows and shapes).
    struct Kept {
        PhotoParams params;
        std::vector<int> corr_landmark, corr_row;
    };
    double best_cost = std::numeric_limits<double>::infinity();
    VectorXd best_alpha;
    std::vector<Kept> best(photos.size());
    const auto keep_if_best = [&](double cost) {
        if (cost < best_cost) {
            best_cost = cost;
            best_alpha = alpha;
            for (std::size_t p = 0; p < photos.size(); ++p)
                best[p] = {states[p].params, states[p].corr_landmark, states[p].corr_row};
        }
    };
    set_weights();
    while (iteration < opt.max_iterations) {
        // Match the contour again (the start has matched the mapped points for the first step).
        bool changed = false;
        if (iteration > 0) {
            update_region_neutral();
            for (std::size_t p = 0; p < photos.size(); ++p) {
                PhotoState& s = states[p];
                update_region(s);
                match_contour(s, photos[p]);
                gather(s, photos[p]);
                update_points(s.rows, alpha, s.params);
            }
        }
        for (std::size_t p = 0; p < photos.size(); ++p) {
            changed = changed || states[p].corr_row != previous[p];
            previous[p] = states[p].corr_row;
        }
        // Converged: the last step lowered the cost by less than the tolerance and the new
        // matching changes nothing, or changes the cost by less than the tolerance (the
        // matching can flip between two equally good silhouette vertices).
        // Also converged: three matchings in a row without lowering the cost by the tolerance
        // (the matching cycles between a few vertices).
        // The mapped points' fit only starts the contour's, so it stops sooner.
        const double tolerance =
            contour_phase ? opt.tolerance : std::max(opt.tolerance, start_tolerance);
        set_weights();
        const double cost_after_match = total_cost(alpha, current);
        keep_if_best(cost_after_match);
        if (cost_after_match < best_after_match * (1 - tolerance)) {
            best_after_match = cost_after_match;
            stalls = 0;
        } else {
            ++stalls;
        }
        if ((settled && (!changed || std::abs(cost_after_match - cost_before_match) <=
                                         tolerance * cost_before_match)) ||
            stalls >= 3) {
            if (opt.fit_contour && !contour_phase) {
                // The mapped points have converged: the contour joins from here.
                contour_phase = true;
                settled = false;
                stalls = 0;
                best_after_match = best_cost = std::numeric_limits<double>::infinity();
                continue;
            }
            matched_final = true;
            break;
        }
        // The weights 1 / scale^2 are fixed for the step (its trials compare one cost).
        ++iteration;
        double decrease = 0;
        settled = !lm_step(decrease) || decrease <= tolerance;
        cost_before_match = total_cost(alpha, current);
    }

    if (!matched_final) {
        if (opt.fit_contour && !contour_phase) {
            contour_phase = true;
            best_cost = std::numeric_limits<double>::infinity();
        }
        update_region_neutral();
        for (std::size_t p = 0; p < photos.size(); ++p) {
            update_region(states[p]);
            match_contour(states[p], photos[p]);
            gather(states[p], photos[p]);
            update_points(states[p].rows, alpha, states[p].params);
        }
        set_weights();
        keep_if_best(total_cost(alpha, current));
    }
    if (best_cost < std::numeric_limits<double>::infinity()) {
        alpha = best_alpha;
        for (std::size_t p = 0; p < photos.size(); ++p) {
            states[p].params = std::move(best[p].params);
            states[p].corr_landmark = std::move(best[p].corr_landmark);
            states[p].corr_row = std::move(best[p].corr_row);
        }
    }

    JointFit result;
    result.identity = alpha.cast<float>();
    result.iterations = iteration;
    const model::MorphableModel& m = im.face->model;
    // The shared neutral shape once; each photo adds its expression.
    Eigen::VectorXf neutral_shape = m.mean;
    neutral_shape.noalias() +=
        m.basis * (m.eigenvalues.array().sqrt() * result.identity.array()).matrix();
    for (std::size_t p = 0; p < photos.size(); ++p) {
        PhotoState& s = states[p];
        PhotoFit out;
        out.camera = to_public(s.params.camera);
        out.pose = pose_from_rotation(out.camera.rotation);
        out.expression = s.params.psi.cast<float>();
        out.model_mesh.triangles = m.triangles;
        out.model_mesh.uvs = m.uvs;
        out.model_mesh.vertices.resize(im.vertex_count, 3);
        Eigen::Map<Eigen::VectorXf> shape(out.model_mesh.vertices.data(),
                                          out.model_mesh.vertices.size());
        shape = neutral_shape;
        if (k_ex > 0)
            shape.noalias() += m.blendshapes * out.expression;
        model::compute_vertex_normals(out.model_mesh.vertices, out.model_mesh.triangles,
                                      out.model_mesh.normals);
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
                const Vec2 offset(r.x() / s.params.camera.scale, -r.y() / s.params.camera.scale);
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
            MatrixXd normal = MatrixXd::Zero(c, c);
            normal.selfadjointView<Eigen::Lower>().rankUpdate(k.transpose());
            normal.diagonal().array() += (opt.refine_softness + 1e-12) * scale * scale;
            const MatrixXd a =
                normal.selfadjointView<Eigen::Lower>().ldlt().solve(k.transpose() * b);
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
