#pragma once
// The fit's private data: the per-model precomputation a Fitter holds (Prepared), the state of
// one fit (FitState, what the stages read and write) and the stages as functions over it. One
// file per stage: prepare.cpp (the precomputation), fit_state.cpp (start: the state, the model
// rows of the correspondences and the initial cameras), contour.cpp (contour matching),
// solve.cpp (the joint Levenberg-Marquardt solve), refine.cpp (the results and the refinement).

#include <array>
#include <vector>

#include <Eigen/Core>

#include "facetween/fit/fit.hpp"
#include "projection.hpp"

namespace facetween::fit::detail {

using Vec2 = Eigen::Vector2d;
using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;
using MatrixXd = Eigen::MatrixXd;
using VectorXd = Eigen::VectorXd;

/// Model rows of a list of correspondences, split by coordinate: row i of basis[c] is the
/// identity basis row (scaled by the standard deviations) of coordinate c of correspondence i.
struct Rows {
    std::array<MatrixXd, 3> basis;  // n x K
    std::array<MatrixXd, 3> blend;  // n x E
    std::array<VectorXd, 3> mean;   // n
};

/// The per-model precomputation of a Fitter (see prepare()).
struct Prepared {
    const model::FaceModel* face = nullptr;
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
};

/// Checks the model's sizes, mapping, contour and topology (Error(model)) and builds every
/// table of Prepared that `options` asks for (fit_contour: the silhouette candidates; refine:
/// the refinement's handles and Green's functions, which use refine_radius and handle_spacing).
Prepared prepare(const model::FaceModel& face, const FitOptions& options);

/// Parameters of one photo that a Levenberg-Marquardt step changes, and the positions of the
/// correspondence vertices for them.
struct PhotoParams {
    Projection camera;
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

/// A contour candidate of one side: a region row, its projection and the outline's direction
/// there (a sum of unit directions, not normalised).
struct Candidate {
    int row;
    Vec2 projected;
    Vec2 tangent;
};

/// Everything one fit reads and writes. Built by start(); the buffers (candidates, facing,
/// slot, residual, normal, gradient, jac, trial) are reused across the iterations so that the
/// steps do not allocate.
struct FitState {
    /// The state of a fit with the cameras `camera` (orthographic or perspective).
    FitState(const Prepared& prepared, const FitOptions& options,
             const std::vector<PhotoInput>& photos, CameraModel camera);
    /// Unknowns of photo p: its camera parameters and its expression.
    Eigen::Index photo_unknowns(std::size_t p) const { return cams[p] + k_ex; }

    const Prepared& im;
    const FitOptions& opt;
    const std::vector<PhotoInput>& photos;
    CameraModel camera;
    int k_id = 0, k_ex = 0;
    Eigen::Index regions = 0, n_mapped = 0;
    // Per photo: its camera's kind, the number of its camera parameters and the first of its
    // unknowns (camera parameters, then the expression) after the identity's.
    std::vector<CameraKind> kinds;
    std::vector<int> cams;
    std::vector<Eigen::Index> base;

    VectorXd alpha;  // identity coefficients (standard deviations), shared by the photos
    std::vector<PhotoState> states;
    // Positions of the whole region for the current identity (3|R|, the expression left out):
    // updated once per contour matching, not in the inner steps.
    Eigen::VectorXf region_neutral;

    // Contour matching. The contour joins once the mapped points alone have converged.
    bool contour_phase = false;
    std::array<std::vector<Candidate>, 2> candidates;
    std::vector<char> facing;
    std::vector<int> slot;

    // The joint solve.
    MatrixXd residual;
    MatrixXd normal;
    VectorXd gradient;
    MatrixXd jac;
    std::vector<double> weight;  // per photo, the projection's residual weight for the step
    std::vector<PhotoParams> trial;
    std::vector<PhotoParams*> current, trying;
    double damping = 1e-3;
    int iterations = 0;
};

// Start (fit_state.cpp).
/// The camera of a photo in a fit with `camera` cameras: its principal point (the photo's
/// centre), its fixed focal length (photo.focal_px) or the prior of an estimated one.
CameraKind camera_kind(const PhotoInput& photo, const FitOptions& options, CameraModel camera);
/// Error(input) naming the photo (1-based) when its size or landmarks cannot be fitted.
void check_photo(const PhotoInput& photo, std::size_t index);
/// Region positions for the current identity into region_neutral.
void update_region_neutral(FitState& f);
/// s.shape = region_neutral plus the photo's expression.
void update_region(const FitState& f, PhotoState& s);
/// The model rows of the current correspondences and their landmark positions.
void gather(const FitState& f, PhotoState& s, const PhotoInput& photo);
/// q.points for identity `a` and q.psi over the rows `r`.
void update_points(const FitState& f, const Rows& r, const VectorXd& a, PhotoParams& q);
/// Matching, rows, points and camera of every photo for the mean face from the mapped points.
void start(FitState& f);

// Contour matching (contour.cpp).
/// The correspondences of photo `s`: the mapped points, and in the contour phase each contour
/// landmark matched to the nearest projected candidate of its side, with its residual frame.
void match_contour(FitState& f, PhotoState& s, const PhotoInput& photo);

// The joint solve (solve.cpp).
/// Runs the Levenberg-Marquardt iterations with the contour matchings between them, and leaves
/// the best parameters and correspondences found in f.alpha and f.states.
void solve(FitState& f);

// Results (refine.cpp).
/// The public result of a solved state: full meshes, (options.refine) refined, and errors.
JointFit make_result(const FitState& f);

}  // namespace facetween::fit::detail
