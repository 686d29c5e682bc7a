// The per-model precomputation of a Fitter: the region of vertices the iterations look at, the
// model rows of the mapped landmarks and their products, the silhouette candidates and the
// refinement's Green's functions.

#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/Geometry>
#include <Eigen/Sparse>
#include <Eigen/SparseCholesky>

#include <opencv2/core.hpp>

#include "facetween/core/error.hpp"
#include "fit_state.hpp"

namespace facetween::fit::detail {
namespace {

Vec3 mean_vertex(const model::MorphableModel& m, Eigen::Index v) {
    return m.mean.segment<3>(3 * v).cast<double>();
}

/// Error(model) unless the model's sizes, landmark mapping, contour and edge topology agree.
void check_model(const model::FaceModel& fm) {
    const model::MorphableModel& m = fm.model;
    const Eigen::Index vertex_count = m.vertex_count();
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
    for (std::size_t i = 0; i < fm.landmarks.vertex.size(); ++i) {
        check_vertex(fm.landmarks.vertex[i], "landmark");
        if (fm.landmarks.landmark[i] < 0 || fm.landmarks.landmark[i] >= int(landmark_count))
            fail(ErrorKind::model, "{}: landmark index {} outside the 68 points", fm.dir.string(),
                 fm.landmarks.landmark[i]);
    }
    for (const auto* list : {&fm.contour.right, &fm.contour.left})
        for (int v : *list)
            check_vertex(v, "contour");
    for (const auto* list : {&fm.landmarks.contour_right, &fm.landmarks.contour_left})
        for (int l : *list)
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
}

/// The model vertex of an ibug landmark (1-based number) in the mapping, -1 when unmapped.
int landmark_vertex(const model::FaceModel& fm, int ibug_number) {
    for (std::size_t i = 0; i < fm.landmarks.landmark.size(); ++i)
        if (fm.landmarks.landmark[i] == ibug_number - 1)
            return fm.landmarks.vertex[i];
    return -1;
}

/// Vertices (#V flags) where the jaw-line landmarks can sit on the occluding silhouette: in the
/// lateral lower face (below the eyes, outside the mouth and nose, whose silhouettes are not the
/// face outline) and on the silhouette of the mean face for some pose a photo may show (yaw
/// +-60, pitch +-30 degrees). None when the mapping lacks the eye, chin or mouth points.
std::vector<char> silhouette_candidates(const model::FaceModel& fm) {
    const model::MorphableModel& m = fm.model;
    const Eigen::Index vertex_count = m.vertex_count();
    const Eigen::Index faces = m.triangles.rows();
    std::vector<char> plausible(std::size_t(vertex_count), 0);
    const int eye_r = landmark_vertex(fm, 37), eye_l = landmark_vertex(fm, 46),
              chin = landmark_vertex(fm, 9);
    const int mouth_r = landmark_vertex(fm, 49), mouth_l = landmark_vertex(fm, 55),
              lip = landmark_vertex(fm, 58);
    if (eye_r < 0 || eye_l < 0 || chin < 0 || mouth_r < 0 || mouth_l < 0 || lip < 0)
        return plausible;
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
        in_zone[std::size_t(v)] = p.y() < y_eye + 0.1 * (y_eye - y_chin) &&
                                  (dx > 1.1 * x_mouth || p.y() < y_lip - 0.3 * (y_lip - y_chin));
    }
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
    return plausible;
}

/// The region tables of `wanted` (#V flags).
void build_region(Prepared& p, const std::vector<char>& wanted) {
    p.region_row.assign(std::size_t(p.vertex_count), -1);
    p.region_vertex.clear();
    for (Eigen::Index v = 0; v < p.vertex_count; ++v)
        if (wanted[std::size_t(v)]) {
            p.region_row[std::size_t(v)] = int(p.region_vertex.size());
            p.region_vertex.push_back(int(v));
        }
    const model::MorphableModel& m = p.face->model;
    const Eigen::Index n = Eigen::Index(p.region_vertex.size());
    p.region_mean.resize(3, n);
    p.region_basis.resize(3 * n, p.identity_count);
    p.region_blend.resize(3 * n, p.expression_count);
    const Eigen::VectorXf sd = m.eigenvalues.array().sqrt();
    for (Eigen::Index r = 0; r < n; ++r) {
        const Eigen::Index v = p.region_vertex[std::size_t(r)];
        for (int c = 0; c < 3; ++c) {
            p.region_mean(c, r) = m.mean(3 * v + c);
            p.region_basis.row(3 * r + c) = m.basis.row(3 * v + c).cwiseProduct(sd.transpose());
            if (p.expression_count > 0)
                p.region_blend.row(3 * r + c) = m.blendshapes.row(3 * v + c);
        }
    }
}

/// The candidate edges (inner edges with a candidate end) and their faces, in region rows.
void build_candidate_edges(Prepared& p, const std::vector<std::size_t>& edges,
                           const std::vector<char>& plausible) {
    const model::FaceModel& fm = *p.face;
    const model::MorphableModel& m = fm.model;
    const int eye_r = landmark_vertex(fm, 37), eye_l = landmark_vertex(fm, 46);
    std::vector<int> face_slot(std::size_t(m.triangles.rows()), -1);
    for (std::size_t e : edges) {
        Prepared::CandidateEdge ce;
        for (int k = 0; k < 2; ++k) {
            const int f = fm.edges.adjacent_faces[e][std::size_t(k)];
            if (face_slot[std::size_t(f)] < 0) {
                face_slot[std::size_t(f)] = int(p.candidate_faces.size());
                p.candidate_faces.push_back({p.region_row[std::size_t(m.triangles(f, 0))],
                                             p.region_row[std::size_t(m.triangles(f, 1))],
                                             p.region_row[std::size_t(m.triangles(f, 2))]});
            }
            ce.faces[std::size_t(k)] = face_slot[std::size_t(f)];
            const int v = fm.edges.adjacent_vertices[e][std::size_t(k)];
            ce.rows[std::size_t(k)] = plausible[std::size_t(v)] ? p.region_row[std::size_t(v)] : -1;
            ce.ends[std::size_t(k)] = p.region_row[std::size_t(v)];
        }
        const int v0 = fm.edges.adjacent_vertices[e][0];
        ce.side =
            mean_vertex(m, v0).x() < 0.5 * (mean_vertex(m, eye_r).x() + mean_vertex(m, eye_l).x())
                ? 0
                : 1;
        p.candidate_edges.push_back(ce);
    }
}

/// The mapped points' rows and the products of their identity rows.
void build_mapped(Prepared& p) {
    const model::FaceModel& fm = *p.face;
    for (std::size_t i = 0; i < fm.landmarks.vertex.size(); ++i) {
        p.mapped_landmark.push_back(fm.landmarks.landmark[i]);
        p.mapped_row.push_back(p.region_row[std::size_t(fm.landmarks.vertex[i])]);
    }
    const Eigen::Index n_mapped = Eigen::Index(p.mapped_row.size());
    for (int c = 0; c < 3; ++c) {
        p.mapped.basis[c].resize(n_mapped, p.identity_count);
        p.mapped.blend[c].resize(n_mapped, p.expression_count);
        p.mapped.mean[c].resize(n_mapped);
        for (Eigen::Index i = 0; i < n_mapped; ++i) {
            const int row = p.mapped_row[std::size_t(i)];
            p.mapped.basis[c].row(i) = p.region_basis.row(3 * row + c).cast<double>();
            p.mapped.blend[c].row(i) = p.region_blend.row(3 * row + c).cast<double>();
            p.mapped.mean[c](i) = p.region_mean(c, row);
        }
    }
    for (int c = 0; c < 3; ++c)
        p.mapped_gram[std::size_t(c)] = p.mapped.basis[c].transpose() * p.mapped.basis[c];
    const std::array<std::array<int, 2>, 3> pairs{{{0, 1}, {0, 2}, {1, 2}}};
    for (std::size_t k = 0; k < 3; ++k) {
        const MatrixXd g = p.mapped.basis[pairs[k][0]].transpose() * p.mapped.basis[pairs[k][1]];
        p.mapped_gram[3 + k] = g + g.transpose();
    }
}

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

/// Handles: the `fixed_handles` (mapped and contour vertices) and the silhouette `candidates`
/// thinned to handle_spacing; every candidate is represented by its nearest handle. Fills
/// p.handle_of and returns the handles' vertices.
std::vector<int> choose_handles(Prepared& p, const std::vector<int>& fixed_handles,
                                const std::vector<int>& candidates, double handle_spacing) {
    const model::MorphableModel& m = p.face->model;
    p.handle_of.assign(std::size_t(p.vertex_count), -1);
    std::vector<int> handles;
    const auto add_handle = [&](int v) {
        if (p.handle_of[std::size_t(v)] >= 0 &&
            handles[std::size_t(p.handle_of[std::size_t(v)])] == v)
            return;
        p.handle_of[std::size_t(v)] = int(handles.size());
        handles.push_back(v);
    };
    for (int v : fixed_handles)
        add_handle(v);
    const double spacing2 = handle_spacing * handle_spacing;
    for (int v : candidates) {
        const Vec3 pos = mean_vertex(m, v);
        int best = -1;
        double best_d = std::numeric_limits<double>::infinity();
        for (std::size_t h = 0; h < handles.size(); ++h) {
            const double d = (mean_vertex(m, handles[h]) - pos).squaredNorm();
            if (d < best_d)
                best_d = d, best = int(h);
        }
        if (best >= 0 && best_d < spacing2)
            p.handle_of[std::size_t(v)] = best;
        else
            add_handle(v);
    }
    return handles;
}

/// Smoothness: uniform Laplacian scaled to model units (4 / h^2 (I - D^-1 A) ~ -Laplace),
/// Q = L^T L + I / radius^4, so that offsets fade out over about `radius`.
Eigen::SparseMatrix<double> smoothness_system(const model::MorphableModel& m, double radius) {
    const Eigen::Index n = m.vertex_count();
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
    const double r2 = radius * radius;
    for (Eigen::Index v = 0; v < n; ++v)
        q.coeffRef(v, v) += 1.0 / (r2 * r2);
    return q;
}

void prepare_refinement(Prepared& p, const std::vector<int>& fixed_handles,
                        const std::vector<int>& candidates, const FitOptions& options) {
    const std::vector<int> handles =
        choose_handles(p, fixed_handles, candidates, options.handle_spacing);
    const Eigen::SparseMatrix<double> q = smoothness_system(p.face->model, options.refine_radius);
    Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> solver(q);
    if (solver.info() != Eigen::Success)
        fail(ErrorKind::model, "{}: refinement system is singular", p.face->dir.string());
    p.green.resize(p.vertex_count, Eigen::Index(handles.size()));
    if (!solve_unit_columns(solver, q, handles, p.green))
        fail(ErrorKind::model, "{}: refinement system could not be solved accurately",
             p.face->dir.string());
}

}  // namespace

Prepared prepare(const model::FaceModel& fm, const FitOptions& options) {
    check_model(fm);
    const model::MorphableModel& m = fm.model;
    Prepared p;
    p.face = &fm;
    p.vertex_count = m.vertex_count();
    p.identity_count = m.identity_count();
    p.expression_count = m.expression_count();
    std::vector<char> wanted(std::size_t(p.vertex_count), 0);
    for (int v : fm.landmarks.vertex)
        wanted[std::size_t(v)] = 1;
    for (const auto* list : {&fm.contour.right, &fm.contour.left})
        for (int v : *list)
            wanted[std::size_t(v)] = 1;
    const std::vector<char> plausible = options.fit_contour
                                            ? silhouette_candidates(fm)
                                            : std::vector<char>(std::size_t(p.vertex_count), 0);
    // Candidate edges: inner edges with a plausible end; their faces' corners join the region.
    std::vector<int> candidate_list;
    for (Eigen::Index v = 0; v < p.vertex_count; ++v)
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
    build_region(p, wanted);
    build_candidate_edges(p, edges, plausible);
    build_mapped(p);
    if (options.fit_contour) {
        p.contour_landmark[0] = fm.landmarks.contour_right;
        p.contour_landmark[1] = fm.landmarks.contour_left;
        for (int v : fm.contour.right)
            p.contour_rows[0].push_back(p.region_row[std::size_t(v)]);
        for (int v : fm.contour.left)
            p.contour_rows[1].push_back(p.region_row[std::size_t(v)]);
    }
    std::vector<int> handles = fm.landmarks.vertex;
    for (int v : fm.contour.right)
        handles.push_back(v);
    for (int v : fm.contour.left)
        handles.push_back(v);
    if (options.refine)
        prepare_refinement(p, handles, candidate_list, options);
    return p;
}

}  // namespace facetween::fit::detail
