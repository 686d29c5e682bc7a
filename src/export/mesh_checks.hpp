#pragma once
// Input checks shared by the export writers (private to the export module).

#include <string>

#include "facetween/core/error.hpp"
#include "facetween/core/mesh.hpp"

namespace facetween::exporter::detail {

/// Error(internal) naming `what` unless every value is finite.
template <typename Matrix>
void check_finite(const Matrix& values, const std::string& what) {
    if (!values.allFinite())
        fail(ErrorKind::internal, "{} has a value that is not finite", what);
}

/// Error(internal) unless the triangles index [0, vertex_count) and uvs / normals have
/// vertex_count rows (or none).
void check_mesh(const Mesh& mesh, const std::string& what);

}  // namespace facetween::exporter::detail
