// The fitted model's landmarks in the photo (fit.hpp: projected_landmarks).

#include "facetween/core/error.hpp"
#include "facetween/fit/fit.hpp"

namespace facetween::fit {

std::vector<std::optional<Eigen::Vector2f>> projected_landmarks(const PhotoFit& fit,
                                                                int landmark_count) {
    std::vector<std::optional<Eigen::Vector2f>> points(
        static_cast<std::size_t>(std::max(landmark_count, 0)));
    const Correspondences& c = fit.correspondences;
    if (c.landmark.size() != c.vertex.size())
        fail(ErrorKind::internal, "correspondences: {} landmarks but {} vertices",
             c.landmark.size(), c.vertex.size());
    for (std::size_t k = 0; k < c.landmark.size(); ++k) {
        const int landmark = c.landmark[k], vertex = c.vertex[k];
        if (landmark < 0 || landmark >= landmark_count || vertex < 0 ||
            vertex >= fit.model_mesh.vertices.rows())
            fail(ErrorKind::internal, "correspondence {} ({} -> {}) is out of range", k, landmark,
                 vertex);
        const Eigen::Vector3f p =
            fit.camera.project(fit.model_mesh.vertices.row(vertex).transpose());
        points[static_cast<std::size_t>(landmark)] = Eigen::Vector2f(p.x(), p.y());
    }
    return points;
}

}  // namespace facetween::fit
