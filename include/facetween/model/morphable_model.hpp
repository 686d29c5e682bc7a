#pragma once
// The 3D morphable model [paper: Generation of 3D Face Models]: the Surrey Face Model's shape PCA
// plus expression blendshapes, as used by eos, read from its cereal binary files.

#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "facetween/core/geometry.hpp"
#include "facetween/core/mesh.hpp"

namespace facetween::model {

/// A shape PCA model with expression blendshapes. V vertices, K identity components, E blendshapes.
/// Coordinates are in the model's millimetre-scale units, y up, z towards the viewer.
struct MorphableModel {
    Eigen::VectorXf mean;         ///< 3V: x0 y0 z0 x1 ...
    Eigen::MatrixXf basis;        ///< 3V x K, orthonormal columns as stored in the file
    Eigen::VectorXf eigenvalues;  ///< K, variances of the components (> 0, mm^2)
    Eigen::MatrixXf blendshapes;  ///< 3V x E, column j = deformation of blendshape j
    std::vector<std::string> blendshape_names;  ///< E names ("anger", ..., "surprise")
    MatrixX3i triangles;                        ///< #F x 3, 0-based, as in the file
    MatrixX2f uvs;  ///< #V x 2, image convention (v down), as in the file

    Eigen::Index vertex_count() const noexcept { return mean.size() / 3; }
    int identity_count() const noexcept { return static_cast<int>(basis.cols()); }
    int expression_count() const noexcept { return static_cast<int>(blendshapes.cols()); }

    /// The shape mean + basis * (sqrt(eigenvalues) .* alpha) + blendshapes * psi as a Mesh
    /// (#V x 3 vertices, triangles, uvs, area-weighted unit normals). `alpha` has at most K
    /// entries and `psi` at most E (missing trailing entries count as 0; empty = the mean).
    /// Throws Error(usage) when either is longer than the model's or holds NaN / infinity.
    Mesh instance(const Eigen::VectorXf& alpha, const Eigen::VectorXf& psi) const;
};

/// Expression blendshapes as stored in expression_blendshapes_*.bin.
struct Blendshapes {
    std::vector<std::string> names;  ///< E names
    Eigen::MatrixXf deformations;    ///< 3V x E
};

/// Parses an eos MorphableModel cereal binary archive (class version 1: shape PCA, empty or
/// ignored colour PCA, per-vertex texture coordinates; ../shared/models/sfm/FORMAT.md). The
/// returned model has no blendshapes. `name` is used in messages. Every count is checked against
/// the bytes left before anything is allocated; throws Error(model) naming `name` and the field on
/// an unknown version, truncation, inconsistent sizes, out-of-range triangle indices, non-finite
/// numbers or trailing bytes, and on implausible values (the byte offset of the value named):
/// a mean coordinate beyond +-1000 mm, a basis entry beyond +-1 or a basis column whose length
/// is not 1 +- 0.01 (the basis is orthonormal), a variance not in (0, 1000^2] mm^2, a texture
/// coordinate outside [0, 1].
MorphableModel parse_morphable_model(std::span<const std::uint8_t> bytes, const std::string& name);

/// Parses an eos blendshapes archive (vector of {string name, 3V x 1 float deformation}). Same
/// checks and errors as parse_morphable_model; all deformations must have the same length and
/// every offset must be within +-1000 mm.
Blendshapes parse_blendshapes(std::span<const std::uint8_t> bytes, const std::string& name);

/// Reads the file with read_model_file (checked against its folder's SHA256SUMS when that lists
/// it) and parses it (Error(model) also when it is missing, unreadable or corrupt).
MorphableModel load_morphable_model(const std::filesystem::path& path);
Blendshapes load_blendshapes(const std::filesystem::path& path);

}  // namespace facetween::model
