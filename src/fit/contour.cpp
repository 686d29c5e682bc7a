// Contour matching: each contour landmark to the nearest projection among its side's model
// contour vertices and the vertices currently on the occluding silhouette, with the outline's
// direction there (from the contour's neighbours and the silhouette edges).

#include <limits>

#include "fit_state.hpp"

namespace facetween::fit::detail {
namespace {

/// The candidates of each side (contour vertices, then silhouette vertices), each once,
/// projected once; a candidate's tangent sums the directions given for it, each turned to agree
/// with the first.
void collect_candidates(FitState& f, const PhotoState& s) {
    const Prepared& im = f.im;
    const Projection& cam = s.params.camera;
    // Which way each candidate face looks (once per face, not per edge).
    f.facing.resize(im.candidate_faces.size());
    for (std::size_t k = 0; k < im.candidate_faces.size(); ++k) {
        const auto& c = im.candidate_faces[k];
        f.facing[k] = cam.faces_camera(s.shape.col(c[0]), s.shape.col(c[1]), s.shape.col(c[2]));
    }
    f.slot.assign(std::size_t(f.regions), -1);
    const auto project = [&](int row) -> Vec2 {
        return cam.project(Vec3(s.shape.col(row).cast<double>()));
    };
    for (auto& list : f.candidates)
        list.clear();
    const auto add = [&](int side, int row, const Vec2& direction) {
        // slot: 2 * index + side (a vertex belongs to the side that gave it first).
        int& k = f.slot[std::size_t(row)];
        if (k < 0) {
            k = 2 * int(f.candidates[std::size_t(side)].size()) + side;
            f.candidates[std::size_t(side)].push_back({row, project(row), Vec2::Zero()});
        }
        if (k % 2 != side)
            return;
        Vec2& t = f.candidates[std::size_t(side)][std::size_t(k / 2)].tangent;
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
        if (f.facing[std::size_t(e.faces[0])] == f.facing[std::size_t(e.faces[1])])
            continue;
        const Vec2 direction = (project(e.ends[1]) - project(e.ends[0])).normalized();
        for (int row : e.rows)
            if (row >= 0)
                add(e.side, row, direction);
    }
}

}  // namespace

void match_contour(FitState& f, PhotoState& s, const PhotoInput& photo) {
    s.corr_landmark.assign(f.im.mapped_landmark.begin(), f.im.mapped_landmark.end());
    s.corr_row.assign(f.im.mapped_row.begin(), f.im.mapped_row.end());
    s.frame.clear();
    if (!f.opt.fit_contour || !f.contour_phase)
        return;
    collect_candidates(f, s);
    for (int side = 0; side < 2; ++side) {
        for (int l : f.im.contour_landmark[std::size_t(side)]) {
            const Vec2 target = photo.landmarks.points[std::size_t(l)].cast<double>();
            const Candidate* best = nullptr;
            double best_d = std::numeric_limits<double>::infinity();
            for (const Candidate& c : f.candidates[std::size_t(side)]) {
                const double d = (c.projected - target).squaredNorm();
                if (d < best_d)
                    best_d = d, best = &c;
            }
            if (!best)
                continue;
            s.corr_landmark.push_back(l);
            s.corr_row.push_back(best->row);
            // Without a direction (one vertex alone) the residual stays as it is.
            Eigen::Matrix2d frame = Eigen::Matrix2d::Identity();
            const double length = best->tangent.norm();
            if (length > 1e-9) {
                const Vec2 t = best->tangent / length;
                frame.row(0) = Vec2(-t.y(), t.x()).transpose();
                frame.row(1) = f.opt.contour_tangent_weight * t.transpose();
            }
            s.frame.push_back(frame);
        }
    }
}

}  // namespace facetween::fit::detail
