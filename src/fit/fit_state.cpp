// The start of a fit: the photos' checks, the fit state, the model rows of the correspondences
// and the cameras of the mean face.

#include <cmath>

#include <Eigen/Eigenvalues>

#include "facetween/core/error.hpp"
#include "fit_state.hpp"

namespace facetween::fit::detail {

FitState::FitState(const Prepared& prepared, const FitOptions& options,
                   const std::vector<PhotoInput>& photo_inputs, CameraModel camera_model)
    : im(prepared),
      opt(options),
      photos(photo_inputs),
      camera(camera_model),
      k_id(prepared.identity_count),
      k_ex(prepared.expression_count),
      regions(Eigen::Index(prepared.region_vertex.size())),
      n_mapped(Eigen::Index(prepared.mapped_row.size())),
      alpha(VectorXd::Zero(prepared.identity_count)),
      states(photo_inputs.size()),
      weight(photo_inputs.size()),
      trial(photo_inputs.size()),
      current(photo_inputs.size()),
      trying(photo_inputs.size()) {
    for (PhotoState& s : states)
        s.params.psi = VectorXd::Zero(k_ex);
    region_neutral = Eigen::Map<const Eigen::VectorXf>(im.region_mean.data(), 3 * regions);
    Eigen::Index unknowns = k_id;
    for (const PhotoInput& photo : photos) {
        kinds.push_back(camera_kind(photo, options, camera));
        cams.push_back(camera == CameraModel::perspective && kinds.back().focal_px == 0 ? 7 : 6);
        base.push_back(unknowns);
        unknowns += cams.back() + k_ex;
    }
    normal.resize(unknowns, unknowns);
    gradient.resize(unknowns);
    for (std::size_t p = 0; p < photos.size(); ++p) {
        current[p] = &states[p].params;
        trying[p] = &trial[p];
    }
}

CameraKind camera_kind(const PhotoInput& photo, const FitOptions& options, CameraModel camera) {
    CameraKind kind;
    kind.model = camera;
    // The principal point: the photo's centre (0-based pixel centres).
    kind.centre = Vec2(0.5 * (photo.image_width - 1), 0.5 * (photo.image_height - 1));
    const int w = photo.image_width, h = photo.image_height;
    if (camera == CameraModel::perspective) {
        kind.focal_px =
            options.focal_35mm > 0 ? focal_px_from_35mm(options.focal_35mm, w, h) : photo.focal_px;
        kind.source = options.focal_35mm > 0 ? FocalSource::option
                      : photo.focal_px > 0   ? FocalSource::photo
                                             : FocalSource::estimated;
    }
    kind.prior.log_focal_px = std::log(focal_px_from_35mm(options.focal_prior_35mm, w, h));
    kind.prior.sigma = options.focal_prior_sigma;
    return kind;
}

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
    // A focal length is a lens's: from a fisheye's (a tenth of the diagonal) to a long
    // telephoto's (a hundred diagonals).
    const double diagonal = std::hypot(double(photo.image_width), double(photo.image_height));
    if (!(photo.focal_px == 0 ||
          (photo.focal_px >= 0.1 * diagonal && photo.focal_px <= 100 * diagonal)))
        fail(ErrorKind::input,
             "photo {}: focal length {} px is not a lens's for a {} x {} photo (expected 0, not "
             "known, or {:.0f} to {:.0f} px)",
             number, photo.focal_px, photo.image_width, photo.image_height, 0.1 * diagonal,
             100 * diagonal);
}

void update_region_neutral(FitState& f) {
    f.region_neutral = Eigen::Map<const Eigen::VectorXf>(f.im.region_mean.data(), 3 * f.regions);
    f.region_neutral.noalias() += f.im.region_basis * f.alpha.cast<float>();
}

void update_region(const FitState& f, PhotoState& s) {
    s.shape.resize(3, f.regions);
    Eigen::Map<Eigen::VectorXf> out(s.shape.data(), 3 * f.regions);
    out = f.region_neutral;
    if (f.k_ex > 0)
        out.noalias() += f.im.region_blend * s.params.psi.cast<float>();
}

void gather(const FitState& f, PhotoState& s, const PhotoInput& photo) {
    const Prepared& im = f.im;
    const Eigen::Index n = Eigen::Index(s.corr_row.size());
    for (int c = 0; c < 3; ++c) {
        Rows& r = s.rows;
        r.basis[c].resize(n, f.k_id);
        r.blend[c].resize(n, f.k_ex);
        r.mean[c].resize(n);
        r.basis[c].topRows(f.n_mapped) = im.mapped.basis[c];
        r.blend[c].topRows(f.n_mapped) = im.mapped.blend[c];
        r.mean[c].head(f.n_mapped) = im.mapped.mean[c];
        for (Eigen::Index i = f.n_mapped; i < n; ++i) {
            const Eigen::Index row = 3 * Eigen::Index(s.corr_row[std::size_t(i)]) + c;
            r.basis[c].row(i) = im.region_basis.row(row).cast<double>();
            if (f.k_ex > 0)
                r.blend[c].row(i) = im.region_blend.row(row).cast<double>();
            r.mean[c](i) = im.region_mean(c, s.corr_row[std::size_t(i)]);
        }
    }
    s.target.resize(2, n);
    for (Eigen::Index i = 0; i < n; ++i)
        s.target.col(i) =
            photo.landmarks.points[std::size_t(s.corr_landmark[std::size_t(i)])].cast<double>();
}

void update_points(const FitState& f, const Rows& r, const VectorXd& a, PhotoParams& q) {
    const Eigen::Index n = r.mean[0].size();
    q.points.resize(3, n);
    for (int c = 0; c < 3; ++c) {
        VectorXd v = r.mean[c];
        v.noalias() += r.basis[c] * a;
        if (f.k_ex > 0)
            v.noalias() += r.blend[c] * q.psi;
        q.points.row(c) = v.transpose();
    }
}

namespace {

/// The camera that best maps the photo's correspondence points onto its landmarks.
void estimate_pose(PhotoState& s, const CameraKind& kind) {
    const Eigen::Index n = s.target.cols();
    std::vector<Vec3> model_points(static_cast<std::size_t>(n));
    std::vector<Vec2> image_points(static_cast<std::size_t>(n));
    for (Eigen::Index i = 0; i < n; ++i) {
        model_points[std::size_t(i)] = s.params.points.col(i);
        image_points[std::size_t(i)] = s.target.col(i);
    }
    s.params.camera = Projection::estimate(model_points, image_points, kind);
}

}  // namespace

void start(FitState& f) {
    for (std::size_t p = 0; p < f.photos.size(); ++p) {
        PhotoState& s = f.states[p];
        match_contour(f, s, f.photos[p]);
        gather(f, s, f.photos[p]);
        update_points(f, s.rows, f.alpha, s.params);
        estimate_pose(s, f.kinds[p]);
    }
}

}  // namespace facetween::fit::detail
