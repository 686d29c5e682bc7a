#pragma once
// Everything the fitting stage needs about the face model, loaded from one model folder: the
// morphable model with its blendshapes, the ibug-68 landmark to vertex mapping, the face contour
// vertices and the mesh's edge topology (eos's companion files; ../shared/models/sfm).

#include <array>
#include <filesystem>
#include <string>
#include <vector>

#include "facetween/model/checksums.hpp"
#include "facetween/model/morphable_model.hpp"

namespace facetween::model {

/// ibug landmarks with a fixed model vertex (ibug_to_sfm.txt, [landmark_mappings]): parallel
/// arrays, landmark[i] is a 0-based ibug index (ibug(n) = n - 1) and vertex[i] its 0-based model
/// vertex. For the SFM these are the 50 points other than the contour and the inner mouth corners.
/// contour_right / contour_left ([contour_landmarks]) are the 0-based ibug indices of the face
/// contour points that are matched to the model contour instead (ibug 1-8 and 10-17).
struct LandmarkMapping {
    std::vector<int> landmark;
    std::vector<int> vertex;
    std::vector<int> contour_right;
    std::vector<int> contour_left;
};

/// The model's face-contour vertices (sfm_model_contours.json), 0-based, from the top of the face
/// side down to the chin. "right" is the subject's right (image left of a frontal photo).
struct ContourVertices {
    std::vector<int> right;
    std::vector<int> left;
};

/// Mesh edges with their two faces and two end vertices (sfm_*_edge_topology.json, stored there
/// 1-based with 0 = none), here 0-based with -1 = none. One entry per edge, both arrays parallel.
struct EdgeTopology {
    std::vector<std::array<int, 2>> adjacent_faces;
    std::vector<std::array<int, 2>> adjacent_vertices;
};

/// A loaded model folder.
struct FaceModel {
    MorphableModel model;
    LandmarkMapping landmarks;
    ContourVertices contour;
    EdgeTopology edges;
    std::filesystem::path dir;
    ModelIntegrity integrity;  ///< which of the files read were checked against SHA256SUMS
};

/// The model folder, looked up in the order of ARCHITECTURE.md: `explicit_dir` when not empty
/// (then only that one), $FACETWEEN_DATA, ${XDG_CACHE_HOME:-~/.cache}/facetween/sfm,
/// <install prefix>/share/facetween/sfm. A folder qualifies when it holds ibug_to_sfm.txt and a
/// .bin file. Throws Error(model) naming every folder tried and saying "run scripts/setup.sh".
std::filesystem::path find_model_dir(const std::filesystem::path& explicit_dir = {});

/// Loads every model file of `dir`: the shape model (sfm_shape_*.bin, else the first *.bin that
/// parses as a MorphableModel), expression_blendshapes_*.bin, ibug_to_sfm.txt,
/// sfm_model_contours.json and sfm_*_edge_topology.json (for each, the file whose number matches
/// the shape model's vertex count is preferred). Works for any SFM resolution. When `dir` holds
/// a SHA256SUMS, every file read that it lists must match its SHA-256 (read_model_file; files it
/// lists but the model does not need are not read); without one the files load unchecked, which
/// FaceModel::integrity records. The values are checked for plausibility either way
/// (parse_morphable_model, parse_blendshapes). Throws Error(model) naming the file and field on
/// anything missing, malformed, corrupt (checksum mismatch, implausible values) or inconsistent
/// with the shape model (vertex indices out of range, blendshapes of another length), and naming
/// SHA256SUMS when that is malformed.
FaceModel load_face_model(const std::filesystem::path& dir);

/// The individual readers used by load_face_model, each reading with read_model_file (checked
/// against the folder's SHA256SUMS) (Error(model) naming `path` and the field).
/// `vertex_count` bounds the vertex indices; face indices of the topology must be below
/// `triangle_count`.
LandmarkMapping load_landmark_mapping(const std::filesystem::path& path, Eigen::Index vertex_count);
ContourVertices load_contour_vertices(const std::filesystem::path& path, Eigen::Index vertex_count);
EdgeTopology load_edge_topology(const std::filesystem::path& path, Eigen::Index vertex_count,
                                Eigen::Index triangle_count);

}  // namespace facetween::model
