#pragma once
// One in-between mesh per frame: interpolated vertices plus recomputed normals (paper:
// Interpolation of Mesh Coordinates).

#include "facetween/core/geometry.hpp"
#include "facetween/core/normals.hpp"

namespace facetween::animate {

/// The two end meshes of a morph (same topology) and what is precomputed for them, so that
/// each frame costs one blend and one normal pass into caller-owned buffers.
class MeshMorph {
public:
    /// a and b are #V x 3 (model units), triangles #F x 3 (0-based, CCW from outside).
    /// Throws Error(internal) when a and b differ in rows or a triangle index is out of range.
    MeshMorph(MatrixX3f a, MatrixX3f b, const MatrixX3i& triangles);

    /// vertices = (1 - t) a + t b and their area-weighted unit normals. Both outputs must have
    /// vertex_count() rows already (no allocation). Throws Error(internal) otherwise.
    void evaluate(float t, MatrixX3f& vertices, MatrixX3f& normals) const;

    Eigen::Index vertex_count() const noexcept { return a_.rows(); }
    const MatrixX3f& a() const noexcept { return a_; }
    const MatrixX3f& b() const noexcept { return b_; }

private:
    MatrixX3f a_;
    MatrixX3f b_;
    NormalComputer normals_;
};

}  // namespace facetween::animate
