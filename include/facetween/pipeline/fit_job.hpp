#pragma once
// The job of `facetween fit`: photos of one person -> the joint fit (one identity, a pose and
// expression per photo), written as OUT/photo_N.obj, photo_N_fit.png and fit.json.

#include <filesystem>
#include <string>
#include <vector>

#include "facetween/core/cancel.hpp"
#include "facetween/fit/fit.hpp"
#include "facetween/model/checksums.hpp"

namespace facetween::pipeline {

struct FitJobOptions {
    fit::FitOptions fit;
    /// One .pts file per photo, in order, used instead of detecting the landmarks; empty:
    /// detect (the largest face of each photo).
    std::vector<std::filesystem::path> landmarks;
    /// The model folder; empty: the lookup of the README.
    std::filesystem::path model_dir;
    bool force = false;  ///< replace an existing OUT (only one facetween wrote: io/files.hpp)
    /// Throws Error(usage) naming the field (landmarks: one per photo).
    void validate(std::size_t photo_count) const;
};

struct FitJobResult {
    std::filesystem::path out;          ///< the output folder (in place)
    std::vector<std::string> warnings;  ///< decoder warnings, more than one face found, ...
    fit::JointFit fit;
    model::ModelIntegrity integrity;  ///< how the model files were checked
};

/// Fits photos `photos` and writes OUT (claimed first, built beside itself and renamed into
/// place: a failed or cancelled run leaves nothing). Throws Error: usage, input (a photo or .pts
/// unreadable), no_face, model, output; Cancelled once `cancel` was cancelled.
FitJobResult run_fit(const std::vector<std::filesystem::path>& photos,
                     const std::filesystem::path& out, const FitJobOptions& options = {},
                     const CancelToken& cancel = {});

}  // namespace facetween::pipeline
