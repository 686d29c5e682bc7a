// facetween.Model: the face model's topology and mean as arrays.

#include <fmt/format.h>

#include "facetween/model/mouth.hpp"
#include "state.hpp"

namespace facetween::python {
namespace {

/// A Model: the face model, shared with the pipeline it came from (or its own).
struct ModelRef {
    std::shared_ptr<const model::FaceModel> model;
    const model::FaceModel* operator->() const noexcept { return model.get(); }
    const model::FaceModel& operator*() const noexcept { return *model; }
};
using ModelPtr = ModelRef;

const model::MorphableModel& mm(const ModelPtr& m) {
    return m->model;
}

}  // namespace

/// The Model of a Pipeline: shares the pipeline's (an aliasing pointer keeps it alive).
py::object model_of(const std::shared_ptr<PipelineState>& state) {
    return py::cast(ModelRef{{state, &state->resources->face_model()}});
}

void bind_model(py::module_& m) {
    py::class_<ModelRef>(m, "Model", R"doc(
The Surrey Face Model as arrays: its topology (faces, uvs), mean shape and landmark mapping.

Model(model_dir=None) loads the model folder alone (found like the command line: model_dir, else
$FACETWEEN_DATA, ~/.cache/facetween/sfm, ...; ModelError when missing or corrupt);
Pipeline.model is the pipeline's. The arrays are read-only views of the model's buffers and keep
the model alive.)doc")
        .def(py::init([](std::optional<std::filesystem::path> dir) {
                 py::gil_scoped_release release;
                 return ModelRef{std::make_shared<const model::FaceModel>(
                     model::load_face_model(model::find_model_dir(dir.value_or(""))))};
             }),
             py::arg("model_dir") = py::none(), "Loads the model folder (see the class doc).")
        .def_property_readonly(
            "vertex_count", [](const ModelPtr& self) { return mm(self).vertex_count(); },
            "Number of vertices V (3448 for sfm_shape_3448).")
        .def_property_readonly(
            "faces",
            [](py::object self) {
                const auto& t = mm(self.cast<const ModelRef&>()).triangles;
                return view<int>(t.data(), {t.rows(), 3}, self);
            },
            "(F, 3) int32: 0-based vertex indices, counter-clockwise seen from outside.")
        .def_property_readonly(
            "uvs",
            [](py::object self) {
                const auto& uv = mm(self.cast<const ModelRef&>()).uvs;
                return view<float>(uv.data(), {uv.rows(), 2}, self);
            },
            "(V, 2) float32 texture coordinates in [0, 1], v = 0 at the top of the texture.")
        .def_property_readonly(
            "mean",
            [](py::object self) {
                const auto& mean = mm(self.cast<const ModelRef&>()).mean;
                return view<float>(mean.data(), {mean.size() / 3, 3}, self);
            },
            "(V, 3) float32: the mean face, model units (about millimetres), y up.")
        .def_property_readonly(
            "identity_basis",
            [](py::object self) {
                const auto& basis = mm(self.cast<const ModelRef&>()).basis;  // 3V x K, by column
                return view<float>(basis.data(), {basis.cols(), basis.rows() / 3, 3}, self);
            },
            "(K, V, 3) float32: the orthonormal identity basis, one (V, 3) shape per "
            "coefficient (scale by sqrt(eigenvalues) for one standard deviation).")
        .def_property_readonly(
            "eigenvalues",
            [](py::object self) {
                const auto& e = mm(self.cast<const ModelRef&>()).eigenvalues;
                return view<float>(e.data(), {e.size()}, self);
            },
            "(K,) float32 variances of the identity components (mm^2).")
        .def_property_readonly(
            "blendshapes",
            [](py::object self) {
                const auto& b = mm(self.cast<const ModelRef&>()).blendshapes;  // 3V x E
                return view<float>(b.data(), {b.cols(), b.rows() / 3, 3}, self);
            },
            "(E, V, 3) float32: the expression blendshapes' deformations, one per weight.")
        .def_property_readonly(
            "landmark_vertices",
            [](const ModelPtr& self) {
                const auto& map = self->landmarks;
                py::array_t<int> out(
                    {static_cast<py::ssize_t>(map.landmark.size()), py::ssize_t{2}});
                auto o = out.mutable_unchecked<2>();
                for (std::size_t i = 0; i < map.landmark.size(); ++i) {
                    o(i, 0) = map.landmark[i];
                    o(i, 1) = map.vertex[i];
                }
                return out;
            },
            "(N, 2) int32: rows (ibug landmark index, 0-based; model vertex) of the landmarks "
            "with a fixed vertex (the contour ones are matched per fit).")
        .def_property_readonly(
            "mouth_cap",
            [](const ModelPtr& self) {
                MatrixX3i cap = model::mouth_cap(*self);
                py::array_t<int> out({cap.rows(), Eigen::Index{3}});
                std::copy(cap.data(), cap.data() + cap.size(), out.mutable_data());
                return out;
            },
            "(C, 3) int32: the triangles drawn over the mouth slit besides `faces`.")
        .def_property_readonly(
            "identity_count", [](const ModelPtr& self) { return mm(self).identity_count(); },
            "Number of identity (shape) coefficients K.")
        .def_property_readonly(
            "expression_names", [](const ModelPtr& self) { return mm(self).blendshape_names; },
            "The blendshapes' names, the order of every expression vector.")
        .def_property_readonly(
            "dir", [](const ModelPtr& self) { return self->dir; }, "The model folder.")
        .def("__repr__", [](const ModelPtr& self) {
            return fmt::format(
                "<facetween.Model {} vertices, {} faces, {} identity, {} expression "
                "coefficients from '{}'>",
                mm(self).vertex_count(), mm(self).triangles.rows(), mm(self).identity_count(),
                mm(self).expression_count(), self->dir.string());
        });
}

}  // namespace facetween::python
