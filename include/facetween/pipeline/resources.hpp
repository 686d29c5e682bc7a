#pragma once
// What a process loads once and every job reuses: the landmark detector, the face model, the
// fitter's precomputation, the UV rasters and the symmetry map.

#include <filesystem>
#include <memory>
#include <optional>
#include <vector>

#include "facetween/core/geometry.hpp"
#include "facetween/fit/fit.hpp"
#include "facetween/landmarks/detector.hpp"
#include "facetween/model/face_model.hpp"
#include "facetween/model/face_parts.hpp"
#include "facetween/texture/uv_raster.hpp"

namespace facetween::pipeline {

/// Everything loaded once per process and reused by every job: the landmark detector (99 MB),
/// the face model, the fitter's precomputation, the UV rasters and the symmetry map. Safe to
/// share between jobs running on several threads.
class Resources {
public:
    /// Loads the detector and the model from `model_dir` or the lookup of the README when empty.
    /// `fit_options` shape the fitter's precomputation (fit_contour, refine_radius,
    /// handle_spacing: a job's fit options must match them); its other fields are only the
    /// defaults. Error(model) when either file is missing or corrupt.
    explicit Resources(const std::filesystem::path& model_dir = {},
                       const fit::FitOptions& fit_options = {});
    ~Resources();
    const landmarks::LandmarkDetector& detector() const;
    const model::FaceModel& face_model() const;
    const fit::Fitter& fitter() const;
    /// The UV raster of the model at `size` (built on first use, then cached).
    const texture::UvRaster& uv_raster(int size);
    /// Vertex -> mirrored vertex of the model (built on first use).
    const std::vector<int>& symmetry();
    /// The cap over the model's mouth slit (model::mouth_cap), drawn with the model's triangles:
    /// without it the background shows between the lips.
    const MatrixX3i& mouth_cap() const;
    /// Where the eyes and the mouth's interior attach (model::parts_layout); nothing for a model
    /// whose landmark mapping lacks the eyes' or the mouth's points.
    const std::optional<model::PartsLayout>& parts_layout() const;

private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

}  // namespace facetween::pipeline
