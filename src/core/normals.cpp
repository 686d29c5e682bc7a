#include "facetween/core/normals.hpp"

#include <cmath>

#include "facetween/core/error.hpp"

namespace facetween {

NormalComputer::NormalComputer(const MatrixX3i& triangles, Eigen::Index vertex_count)
    : triangles_(triangles), vertex_count_(vertex_count) {
    if (vertex_count < 0)
        fail(ErrorKind::internal, "NormalComputer: negative vertex count");
    const int* index = triangles_.data();
    for (Eigen::Index i = 0; i < triangles_.size(); ++i) {
        if (index[i] < 0 || index[i] >= vertex_count) {
            fail(ErrorKind::internal,
                 "NormalComputer: triangle {} uses vertex {} but the mesh has {} vertices", i / 3,
                 index[i], vertex_count);
        }
    }
}

void NormalComputer::compute(const MatrixX3f& vertices, MatrixX3f& normals) const {
    if (vertices.rows() != vertex_count_ || normals.rows() != vertex_count_) {
        fail(ErrorKind::internal,
             "NormalComputer: {} vertices and {} normal rows for a topology of {} vertices",
             vertices.rows(), normals.rows(), vertex_count_);
    }
    // Scatter: the output buffer is the accumulator, so no scratch memory is needed. The cross
    // product's length is twice the triangle's area, which gives the area weighting for free.
    const float* p = vertices.data();
    float* n = normals.data();
    const Eigen::Index value_count = normals.size();
    for (Eigen::Index i = 0; i < value_count; ++i)
        n[i] = 0.0f;

    const int* tri = triangles_.data();
    const Eigen::Index triangle_count = triangles_.rows();
    for (Eigen::Index f = 0; f < triangle_count; ++f) {
        const int i0 = 3 * tri[3 * f];
        const int i1 = 3 * tri[3 * f + 1];
        const int i2 = 3 * tri[3 * f + 2];
        const float e1x = p[i1] - p[i0], e1y = p[i1 + 1] - p[i0 + 1], e1z = p[i1 + 2] - p[i0 + 2];
        const float e2x = p[i2] - p[i0], e2y = p[i2 + 1] - p[i0 + 1], e2z = p[i2 + 2] - p[i0 + 2];
        const float cx = e1y * e2z - e1z * e2y;
        const float cy = e1z * e2x - e1x * e2z;
        const float cz = e1x * e2y - e1y * e2x;
        for (const int i : {i0, i1, i2}) {
            n[i] += cx;
            n[i + 1] += cy;
            n[i + 2] += cz;
        }
    }

    // The length as x^2 + (y^2 + z^2) and a division by it (not a multiplication by its
    // inverse): the written meshes (OBJ, glTF) depend on these bits, so keep this arithmetic.
    for (Eigen::Index v = 0; v < vertex_count_; ++v) {
        float* nv = n + 3 * v;
        const float length = std::sqrt(nv[0] * nv[0] + (nv[1] * nv[1] + nv[2] * nv[2]));
        if (length > 0.0f && std::isfinite(length)) {
            nv[0] /= length;
            nv[1] /= length;
            nv[2] /= length;
        } else {
            nv[0] = 0.0f;
            nv[1] = 0.0f;
            nv[2] = 1.0f;
        }
    }
}

void compute_vertex_normals(const MatrixX3f& vertices, const MatrixX3i& triangles,
                            MatrixX3f& normals) {
    const NormalComputer computer(triangles, vertices.rows());
    normals.resize(vertices.rows(), 3);
    computer.compute(vertices, normals);
}

}  // namespace facetween
