#include "facetween/pipeline/resources.hpp"

#include <future>
#include <map>
#include <mutex>
#include <optional>

#include "facetween/core/error.hpp"
#include "facetween/model/mouth.hpp"
#include "facetween/texture/fuse.hpp"

namespace facetween::pipeline {
namespace fs = std::filesystem;

struct Resources::Impl {
    std::optional<landmarks::LandmarkDetector> detector;
    MatrixX3i mouth_cap;
    std::optional<model::PartsLayout> parts;
    model::FaceModel face;
    std::unique_ptr<fit::Fitter> fitter;
    std::mutex mutex;
    std::map<int, texture::UvRaster> rasters;
    std::vector<int> symmetry;
};

Resources::Resources(const fs::path& model_dir, const fit::FitOptions& fit_options)
    : impl_(std::make_unique<Impl>()) {
    // The predictor (about a second) loads on another thread while the model is read and the
    // fitter makes its precomputation here. A missing predictor is reported first, as it would be
    // if they loaded one after the other.
    auto detector = std::async(std::launch::async, [] { return landmarks::LandmarkDetector(); });
    try {
        impl_->face = model::load_face_model(model::find_model_dir(model_dir));
        impl_->fitter = std::make_unique<fit::Fitter>(impl_->face, fit_options);
    } catch (...) {
        detector.get();
        throw;
    }
    impl_->detector.emplace(detector.get());
    impl_->mouth_cap = model::mouth_cap(impl_->face);
    try {
        impl_->parts = model::parts_layout(impl_->face);
    } catch (const Error&) {
        impl_->parts.reset();  // a model without the eyes' or the mouth's landmarks
    }
}

Resources::~Resources() = default;

const landmarks::LandmarkDetector& Resources::detector() const {
    return *impl_->detector;
}
const model::FaceModel& Resources::face_model() const {
    return impl_->face;
}
const fit::Fitter& Resources::fitter() const {
    return *impl_->fitter;
}
const MatrixX3i& Resources::mouth_cap() const {
    return impl_->mouth_cap;
}

const std::optional<model::PartsLayout>& Resources::parts_layout() const {
    return impl_->parts;
}

const texture::UvRaster& Resources::uv_raster(int size) {
    std::lock_guard lock(impl_->mutex);
    auto it = impl_->rasters.find(size);
    if (it == impl_->rasters.end()) {
        const model::MorphableModel& m = impl_->face.model;
        Mesh mesh;
        mesh.vertices = Eigen::Map<const MatrixX3f>(m.mean.data(), m.vertex_count(), 3);
        mesh.triangles = m.triangles;
        mesh.uvs = m.uvs;
        it = impl_->rasters.emplace(size, texture::build_uv_raster(mesh, size)).first;
    }
    return it->second;
}

const std::vector<int>& Resources::symmetry() {
    std::lock_guard lock(impl_->mutex);
    if (impl_->symmetry.empty()) {
        const model::MorphableModel& m = impl_->face.model;
        impl_->symmetry =
            texture::build_symmetry_map(m.instance(Eigen::VectorXf::Zero(m.identity_count()),
                                                   Eigen::VectorXf::Zero(m.expression_count())));
    }
    return impl_->symmetry;
}

}  // namespace facetween::pipeline
