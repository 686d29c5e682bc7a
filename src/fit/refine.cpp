// The results of a solved fit: the full meshes of every photo and the per-photo refinement that
// moves the landmark regions onto the detected landmarks.

#include <algorithm>

#include <Eigen/Cholesky>

#include "facetween/core/normals.hpp"
#include "fit_state.hpp"

namespace facetween::fit::detail {
namespace {

/// Moves out.mesh so that the correspondence vertices land on the landmarks. Collocation:
/// offsets d = green * a (in the camera's x/y, model units) with d(vertex_i) = the
/// correspondence's residual in model units, by regularised least squares (robust to two
/// vertices sharing a handle).
void refine(const FitState& f, const Projection& camera, const FaceLandmarks& marks,
            PhotoFit& out) {
    const Prepared& im = f.im;
    const std::size_t n = out.correspondences.vertex.size();
    std::vector<int> vertices, handles;
    std::vector<Vec2> residuals;
    for (std::size_t i = 0; i < n; ++i) {
        const int v = out.correspondences.vertex[i];
        const Eigen::Vector3f proj = out.camera.project(out.model_mesh.vertices.row(v).transpose());
        const Vec2 r = (marks.points[std::size_t(out.correspondences.landmark[i])] - proj.head<2>())
                           .cast<double>();
        const Vec2 offset =
            camera.model_offset(r, out.model_mesh.vertices.row(v).transpose().cast<double>());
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
    const double scale = k.diagonal().cwiseAbs().mean();
    MatrixXd normal = MatrixXd::Zero(c, c);
    normal.selfadjointView<Eigen::Lower>().rankUpdate(k.transpose());
    normal.diagonal().array() += (f.opt.refine_softness + 1e-12) * scale * scale;
    const MatrixXd a = normal.selfadjointView<Eigen::Lower>().ldlt().solve(k.transpose() * b);
    Eigen::Matrix<float, Eigen::Dynamic, 2> d =
        Eigen::Matrix<float, Eigen::Dynamic, 2>::Zero(im.vertex_count, 2);
    for (Eigen::Index j = 0; j < c; ++j) {
        const auto column = im.green.col(handles[std::size_t(j)]);
        d.col(0) += float(a(j, 0)) * column;
        d.col(1) += float(a(j, 1)) * column;
    }
    out.mesh.vertices.noalias() += d * camera.camera_plane_axes();
    compute_vertex_normals(out.mesh.vertices, out.mesh.triangles, out.mesh.normals);
}

/// The result of photo `p`: its model mesh on `neutral_shape` (the shared identity), then the
/// refinement and the errors.
PhotoFit photo_result(const FitState& f, std::size_t p, const Eigen::VectorXf& neutral_shape) {
    const PhotoState& s = f.states[p];
    const PhotoInput& photo = f.photos[p];
    const model::MorphableModel& m = f.im.face->model;
    PhotoFit out;
    out.camera = s.params.camera.to_public();
    out.focal_source = f.kinds[p].source;
    out.pose = pose_from_rotation(out.camera.rotation);
    out.expression = s.params.psi.cast<float>();
    out.model_mesh.triangles = m.triangles;
    out.model_mesh.uvs = m.uvs;
    out.model_mesh.vertices.resize(f.im.vertex_count, 3);
    Eigen::Map<Eigen::VectorXf> shape(out.model_mesh.vertices.data(),
                                      out.model_mesh.vertices.size());
    shape = neutral_shape;
    if (f.k_ex > 0)
        shape.noalias() += m.blendshapes * out.expression;
    compute_vertex_normals(out.model_mesh.vertices, out.model_mesh.triangles,
                           out.model_mesh.normals);
    for (std::size_t i = 0; i < s.corr_row.size(); ++i) {
        out.correspondences.landmark.push_back(s.corr_landmark[i]);
        out.correspondences.vertex.push_back(f.im.region_vertex[std::size_t(s.corr_row[i])]);
    }
    const FaceLandmarks& marks = photo.landmarks;
    out.nme_model =
        reprojection_error(out.model_mesh.vertices, out.camera, marks, out.correspondences).nme;
    out.mesh = out.model_mesh;
    if (f.opt.refine)
        refine(f, s.params.camera, marks, out);
    const ReprojectionError final_error =
        reprojection_error(out.mesh.vertices, out.camera, marks, out.correspondences);
    out.landmark_error_px = final_error.mean_px;
    out.nme = final_error.nme;
    return out;
}

}  // namespace

JointFit make_result(const FitState& f) {
    JointFit result;
    result.identity = f.alpha.cast<float>();
    result.iterations = f.iterations;
    result.camera = f.camera;
    const model::MorphableModel& m = f.im.face->model;
    // The shared neutral shape once; each photo adds its expression.
    Eigen::VectorXf neutral_shape = m.mean;
    neutral_shape.noalias() +=
        m.basis * (m.eigenvalues.array().sqrt() * result.identity.array()).matrix();
    for (std::size_t p = 0; p < f.photos.size(); ++p)
        result.photos.push_back(photo_result(f, p, neutral_shape));
    return result;
}

}  // namespace facetween::fit::detail
