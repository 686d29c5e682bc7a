#include "facetween/animate/interpolate.hpp"

#include "facetween/animate/mesh_morph.hpp"
#include "facetween/core/error.hpp"

namespace facetween::animate {

void interpolate_vertices(const MatrixX3f& a, const MatrixX3f& b, float t, MatrixX3f& out) {
    if (a.rows() != b.rows() || out.rows() != a.rows()) {
        fail(ErrorKind::internal,
             "interpolate_vertices: meshes of {} and {} vertices into a buffer of {} rows",
             a.rows(), b.rows(), out.rows());
    }
    // (1 - t) a + t b rather than a + t (b - a): the ends are then exact (1 * a + 0 * b == a).
    const float wa = 1.0f - t;
    const float* pa = a.data();
    const float* pb = b.data();
    float* po = out.data();
    const Eigen::Index n = a.size();
    for (Eigen::Index i = 0; i < n; ++i)
        po[i] = wa * pa[i] + t * pb[i];
}

MeshMorph::MeshMorph(MatrixX3f a, MatrixX3f b, const MatrixX3i& triangles)
    : a_(std::move(a)), b_(std::move(b)), normals_(triangles, a_.rows()) {
    if (a_.rows() != b_.rows()) {
        fail(ErrorKind::internal, "MeshMorph: end meshes have {} and {} vertices", a_.rows(),
             b_.rows());
    }
}

void MeshMorph::evaluate(float t, MatrixX3f& vertices, MatrixX3f& normals) const {
    interpolate_vertices(a_, b_, t, vertices);
    normals_.compute(vertices, normals);
}

}  // namespace facetween::animate
