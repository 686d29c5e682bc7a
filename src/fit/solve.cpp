// The joint Levenberg-Marquardt solve: all parameters at once, the shared identity and, per
// photo, the camera (through its Projection) and the expression (kept in its bounds). Solving
// them together avoids the slow zig-zag of alternating pose and shape, whose coupling (depth of
// the face vs. pitch and yaw) is strong. Residuals are weighted by the projection's residual
// weight, so the data term is in model units. The mapped points are fitted alone first:
// matching the contour to the mean face in a rough pose pulls the shape into a wrong outline
// that later matchings keep (noise-free synthetic trials ended up to 5 degrees off without
// this). Then the contour correspondences are matched once per step (on the whole candidate
// region) and stay fixed for its trials, which evaluate only the correspondence vertices
// (whatever the model's resolution); the linear system uses precomputed products of the mapped
// points' basis rows for its identity block where the projection is affine.

#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/Cholesky>

#include "fit_state.hpp"

namespace facetween::fit::detail {
namespace {

/// The mapped points' fit only starts the contour's, so it stops sooner.
constexpr double start_tolerance = 1e-2;

/// Squared reprojection error of the correspondences (pixels^2), the contour points' in their
/// frames.
double data_cost(FitState& f, const PhotoState& s, const PhotoParams& q) {
    q.camera.residuals(s.target, q.points, f.residual);
    for (std::size_t i = 0; i < s.frame.size(); ++i) {
        const Vec2 r = s.frame[i] * Vec2(f.residual.col(f.n_mapped + Eigen::Index(i)));
        f.residual.col(f.n_mapped + Eigen::Index(i)) = r;
    }
    return f.residual.squaredNorm();
}

/// The cost of identity `a` and the photo parameters `q` under the current weights.
double total_cost(FitState& f, const VectorXd& a, const std::vector<PhotoParams*>& q) {
    double cost = f.opt.identity_prior_weight * a.squaredNorm();
    for (std::size_t p = 0; p < f.photos.size(); ++p)
        cost += f.weight[p] * data_cost(f, f.states[p], *q[p]) +
                f.opt.expression_prior_weight * q[p]->psi.squaredNorm() + q[p]->camera.prior_cost();
    return cost;
}

/// The residual weights for the next step, from the current cameras (fixed for the step: its
/// trials compare one cost).
void set_weights(FitState& f) {
    for (std::size_t p = 0; p < f.photos.size(); ++p)
        f.weight[p] = f.states[p].params.camera.residual_weight();
}

/// Residuals (rows 0..n-1 the x, rows n..2n-1 the y of each point) and their Jacobian (f.jac:
/// identity, camera parameters, expression) of photo `s`, the contour points' in their frames.
VectorXd photo_residuals(FitState& f, std::size_t p) {
    const PhotoState& s = f.states[p];
    const int cams = f.cams[p];
    const Projection& cam = s.params.camera;
    const Eigen::Index n = s.target.cols();
    const Rows& r = s.rows;
    const int k_id = f.k_id, k_ex = f.k_ex;
    f.jac.resize(2 * n, k_id + f.photo_unknowns(p));
    VectorXd res(2 * n);
    const Eigen::Matrix2Xd projected = cam.project(s.params.points);
    res.head(n) = (s.target.row(0) - projected.row(0)).transpose();
    res.tail(n) = (s.target.row(1) - projected.row(1)).transpose();
    // jp row 2c + d, column i: d pixel_d / d coordinate c of point i.
    MatrixXd jp(6, n);
    for (Eigen::Index i = 0; i < n; ++i) {
        const Projection::PointJacobian j = cam.point_jacobian(s.params.points.col(i));
        Eigen::Map<Projection::PointJacobian>(jp.col(i).data()) = j;
    }
    for (int d = 0; d < 2; ++d) {
        auto rows = f.jac.middleRows(d * n, n);
        const auto c0 = jp.row(d).transpose().asDiagonal();
        const auto c1 = jp.row(2 + d).transpose().asDiagonal();
        const auto c2 = jp.row(4 + d).transpose().asDiagonal();
        rows.leftCols(k_id).noalias() = c0 * r.basis[0];
        rows.leftCols(k_id).noalias() += c1 * r.basis[1];
        rows.leftCols(k_id).noalias() += c2 * r.basis[2];
        if (k_ex > 0) {
            rows.rightCols(k_ex).noalias() = c0 * r.blend[0];
            rows.rightCols(k_ex).noalias() += c1 * r.blend[1];
            rows.rightCols(k_ex).noalias() += c2 * r.blend[2];
        }
    }
    for (Eigen::Index i = 0; i < n; ++i) {
        const Projection::ParameterJacobian j = cam.parameter_jacobian(s.params.points.col(i));
        for (int d = 0; d < 2; ++d)
            f.jac.block(d * n + i, k_id, 1, cams) = j.row(d).head(cams);
    }
    for (std::size_t c = 0; c < s.frame.size(); ++c) {
        const Eigen::Index i = f.n_mapped + Eigen::Index(c);
        const Eigen::Matrix2d& frame = s.frame[c];
        const Vec2 rotated = frame * Vec2(res(i), res(n + i));
        res(i) = rotated.x();
        res(n + i) = rotated.y();
        const Eigen::RowVectorXd x = f.jac.row(i), y = f.jac.row(n + i);
        f.jac.row(i) = frame(0, 0) * x + frame(0, 1) * y;
        f.jac.row(n + i) = frame(1, 0) * x + frame(1, 1) * y;
    }
    return res;
}

/// Adds photo p's blocks to the normal equations (the identity block's lower triangle only).
void add_photo(FitState& f, std::size_t p) {
    const PhotoState& s = f.states[p];
    const int k_id = f.k_id;
    const Eigen::Index per_photo = f.photo_unknowns(p);
    const double w = f.weight[p];
    const Eigen::Index base = f.base[p];
    const Eigen::Index n = s.target.cols();
    const VectorXd res = photo_residuals(f, p);
    const auto j_id = f.jac.leftCols(k_id);
    const auto j_local = f.jac.rightCols(per_photo);
    auto id_block = f.normal.topLeftCorner(k_id, k_id);
    // Identity block. For an affine projection the mapped points' part comes from the
    // precomputed products of their basis rows, sum_i B_i^T J^T J B_i = sum_ab (J^T J)_ab G_ab;
    // the contour points' part (and every point's for another projection) from the Jacobian.
    Eigen::Index first_row = 0;
    if (s.params.camera.affine()) {
        const Mat3 g = s.params.camera.weighted_point_gram(w);
        const auto& gram = f.im.mapped_gram;
        id_block.noalias() += g(0, 0) * gram[0];
        id_block.noalias() += g(1, 1) * gram[1];
        id_block.noalias() += g(2, 2) * gram[2];
        id_block.noalias() += g(0, 1) * gram[3];
        id_block.noalias() += g(0, 2) * gram[4];
        id_block.noalias() += g(1, 2) * gram[5];
        first_row = f.n_mapped;
    }
    const Eigen::Index rest = n - first_row;
    if (rest > 0)
        for (int d = 0; d < 2; ++d)
            id_block.selfadjointView<Eigen::Lower>().rankUpdate(
                j_id.middleRows(d * n + first_row, rest).transpose(), w);
    f.normal.block(0, base, k_id, per_photo).noalias() = w * j_id.transpose() * j_local;
    f.normal.block(base, base, per_photo, per_photo).noalias() = w * j_local.transpose() * j_local;
    f.gradient.head(k_id).noalias() += w * j_id.transpose() * res;
    f.gradient.segment(base, per_photo).noalias() = w * j_local.transpose() * res;
    s.params.camera.add_prior(f.normal.block(base, base, f.cams[p], f.cams[p]),
                              f.gradient.segment(base, f.cams[p]));
}

/// The normal equations of the current state: photo blocks, priors, and the expression bounds.
void build_normal_equations(FitState& f) {
    const int k_id = f.k_id, k_ex = f.k_ex;
    f.normal.setZero();
    f.gradient.setZero();
    for (std::size_t p = 0; p < f.photos.size(); ++p)
        add_photo(f, p);
    for (std::size_t p = 0; p < f.photos.size(); ++p) {
        const Eigen::Index base = f.base[p], per_photo = f.photo_unknowns(p);
        const int cams = f.cams[p];
        f.normal.block(base, 0, per_photo, k_id) =
            f.normal.block(0, base, k_id, per_photo).transpose();
        if (k_ex > 0) {
            f.normal.block(base + cams, base + cams, k_ex, k_ex).diagonal().array() +=
                f.opt.expression_prior_weight;
            f.gradient.segment(base + cams, k_ex) -=
                f.opt.expression_prior_weight * f.states[p].params.psi;
        }
    }
    // The contour part above filled the lower triangle only.
    f.normal.topLeftCorner(k_id, k_id).triangularView<Eigen::StrictlyUpper>() =
        f.normal.topLeftCorner(k_id, k_id).transpose();
    f.normal.topLeftCorner(k_id, k_id).diagonal().array() += f.opt.identity_prior_weight;
    f.gradient.head(k_id) -= f.opt.identity_prior_weight * f.alpha;
    // Bounds on the expression: a weight at a bound that the step would push outwards is held
    // fixed this iteration (active set), so the bound does not stall the steps.
    for (std::size_t p = 0; p < f.photos.size(); ++p)
        for (int j = 0; j < k_ex; ++j) {
            const Eigen::Index u = f.base[p] + f.cams[p] + j;
            const double value = f.states[p].params.psi(j);
            if ((value <= 0.0 && f.gradient(u) < 0) ||
                (value >= f.opt.max_expression_weight && f.gradient(u) > 0)) {
                const double diagonal = f.normal(u, u);
                f.normal.row(u).setZero();
                f.normal.col(u).setZero();
                f.normal(u, u) = diagonal;
                f.gradient(u) = 0;
            }
        }
}

/// One LM step on fixed correspondences and weights: tries steps with growing damping until
/// the cost goes down. False when no step lowers it; `decrease` is the relative decrease.
bool lm_step(FitState& f, double& decrease) {
    const double cost = total_cost(f, f.alpha, f.current);
    build_normal_equations(f);
    const int k_id = f.k_id, k_ex = f.k_ex;
    for (int attempt = 0; attempt < 8; ++attempt) {
        MatrixXd damped = f.normal;
        damped.diagonal().array() += f.damping * (f.normal.diagonal().array() + 1e-9);
        const Eigen::LLT<MatrixXd> llt(damped);
        const VectorXd step = llt.info() == Eigen::Success
                                  ? VectorXd(llt.solve(f.gradient))
                                  : VectorXd(damped.ldlt().solve(f.gradient));
        if (!step.allFinite())
            return false;
        const VectorXd new_alpha = f.alpha + step.head(k_id);
        for (std::size_t p = 0; p < f.photos.size(); ++p) {
            const PhotoParams& from = f.states[p].params;
            PhotoParams& q = f.trial[p];
            const Eigen::Index base = f.base[p];
            q.camera = from.camera.updated(step.segment(base, f.cams[p]));
            q.psi = from.psi;
            if (k_ex > 0)
                q.psi = (from.psi + step.segment(base + f.cams[p], k_ex))
                            .cwiseMax(0.0)
                            .cwiseMin(f.opt.max_expression_weight);
            update_points(f, f.states[p].rows, new_alpha, q);
        }
        const double new_cost = total_cost(f, new_alpha, f.trying);
        if (new_cost < cost) {
            f.alpha = new_alpha;
            for (std::size_t p = 0; p < f.photos.size(); ++p)
                std::swap(f.states[p].params, f.trial[p]);
            f.damping = std::max(f.damping * 0.3, 1e-7);
            decrease = (cost - new_cost) / cost;
            return true;
        }
        f.damping *= 10.0;
    }
    return false;
}

/// Matches the contour of every photo again for the current parameters.
void rematch(FitState& f) {
    update_region_neutral(f);
    for (std::size_t p = 0; p < f.photos.size(); ++p) {
        PhotoState& s = f.states[p];
        update_region(f, s);
        match_contour(f, s, f.photos[p]);
        gather(f, s, f.photos[p]);
        update_points(f, s.rows, f.alpha, s.params);
    }
}

/// The best parameters seen with their own matching: a new matching can raise the cost (a
/// vertex the step moved onto a landmark has left the silhouette), so the last state need not
/// be the best one. Kept: what the results read (not the derived rows and shapes).
struct Best {
    struct Kept {
        PhotoParams params;
        std::vector<int> corr_landmark, corr_row;
    };
    double cost = std::numeric_limits<double>::infinity();
    VectorXd alpha;
    std::vector<Kept> photos;

    void keep_if_best(const FitState& f, double new_cost) {
        if (new_cost < cost) {
            cost = new_cost;
            alpha = f.alpha;
            photos.resize(f.states.size());
            for (std::size_t p = 0; p < f.states.size(); ++p)
                photos[p] = {f.states[p].params, f.states[p].corr_landmark, f.states[p].corr_row};
        }
    }
    void restore(FitState& f) {
        if (!(cost < std::numeric_limits<double>::infinity()))
            return;
        f.alpha = alpha;
        for (std::size_t p = 0; p < f.states.size(); ++p) {
            f.states[p].params = std::move(photos[p].params);
            f.states[p].corr_landmark = std::move(photos[p].corr_landmark);
            f.states[p].corr_row = std::move(photos[p].corr_row);
        }
    }
};

}  // namespace

void solve(FitState& f) {
    const FitOptions& opt = f.opt;
    bool settled = false;        // the last step lowered the cost by less than the tolerance
    bool matched_final = false;  // the correspondences were matched for the final parameters
    std::vector<std::vector<int>> previous(f.photos.size());
    double cost_before_match = 0;
    double best_after_match = std::numeric_limits<double>::infinity();
    int stalls = 0;
    Best best;
    set_weights(f);
    while (f.iterations < opt.max_iterations) {
        // Match the contour again (the start has matched the mapped points for the first step).
        if (f.iterations > 0)
            rematch(f);
        bool changed = false;
        for (std::size_t p = 0; p < f.photos.size(); ++p) {
            changed = changed || f.states[p].corr_row != previous[p];
            previous[p] = f.states[p].corr_row;
        }
        // Converged: the last step lowered the cost by less than the tolerance and the new
        // matching changes nothing, or changes the cost by less than the tolerance (the
        // matching can flip between two equally good silhouette vertices). Also converged:
        // three matchings in a row without lowering the cost by the tolerance (the matching
        // cycles between a few vertices).
        const double tolerance =
            f.contour_phase ? opt.tolerance : std::max(opt.tolerance, start_tolerance);
        set_weights(f);
        const double cost_after_match = total_cost(f, f.alpha, f.current);
        best.keep_if_best(f, cost_after_match);
        if (cost_after_match < best_after_match * (1 - tolerance)) {
            best_after_match = cost_after_match;
            stalls = 0;
        } else {
            ++stalls;
        }
        if ((settled && (!changed || std::abs(cost_after_match - cost_before_match) <=
                                         tolerance * cost_before_match)) ||
            stalls >= 3) {
            if (opt.fit_contour && !f.contour_phase) {
                // The mapped points have converged: the contour joins from here.
                f.contour_phase = true;
                settled = false;
                stalls = 0;
                best_after_match = best.cost = std::numeric_limits<double>::infinity();
                continue;
            }
            matched_final = true;
            break;
        }
        ++f.iterations;
        double decrease = 0;
        settled = !lm_step(f, decrease) || decrease <= tolerance;
        cost_before_match = total_cost(f, f.alpha, f.current);
    }
    if (!matched_final) {
        if (opt.fit_contour && !f.contour_phase) {
            f.contour_phase = true;
            best.cost = std::numeric_limits<double>::infinity();
        }
        rematch(f);
        set_weights(f);
        best.keep_if_best(f, total_cost(f, f.alpha, f.current));
    }
    best.restore(f);
}

}  // namespace facetween::fit::detail
