#pragma once
// Area-weighted vertex normals: of the fitted meshes, of every in-between mesh of the morph
// (paper: Interpolation of Mesh Coordinates, "normals recomputed"; the renderer's Phong shading
// needs them) and of the meshes written to OBJ and glTF.

#include <Eigen/Core>

#include "facetween/core/geometry.hpp"

namespace facetween {

/// Area-weighted vertex normals for one fixed topology. The triangles are checked once, in the
/// constructor, so compute() is a flat loop with no checks and no allocation per call.
class NormalComputer {
public:
    /// `triangles` is #F x 3, 0-based, counter-clockwise seen from outside (the normal points
    /// outwards); `vertex_count` is #V. Throws Error(internal) when an index is outside
    /// [0, vertex_count) or vertex_count is negative.
    explicit NormalComputer(const MatrixX3i& triangles, Eigen::Index vertex_count);

    /// normals (#V x 3, preallocated, unit length) from vertices (#V x 3): each vertex gets the
    /// normalised sum of the cross products (twice the area times the unit normal) of the
    /// triangles around it. A vertex in no triangle, or only in degenerate ones, gets (0, 0, 1).
    /// Thread-safe (const, no shared scratch). Throws Error(internal) when either matrix does
    /// not have vertex_count() rows.
    void compute(const MatrixX3f& vertices, MatrixX3f& normals) const;

    Eigen::Index vertex_count() const noexcept { return vertex_count_; }

private:
    MatrixX3i triangles_;
    Eigen::Index vertex_count_ = 0;
};

/// The normals of one mesh, once: NormalComputer(triangles, #V).compute(vertices, normals) with
/// `normals` resized to #V x 3 first. For a topology used for many meshes, keep a
/// NormalComputer instead. Throws Error(internal) when a triangle index is outside [0, #V).
void compute_vertex_normals(const MatrixX3f& vertices, const MatrixX3i& triangles,
                            MatrixX3f& normals);

}  // namespace facetween
