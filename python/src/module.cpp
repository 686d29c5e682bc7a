// The native module facetween._facetween; the package facetween (python/facetween/__init__.py)
// re-exports it.

#include "common.hpp"
#include "facetween/core/version.hpp"
#include "facetween/io/image_io.hpp"

namespace facetween::python {
namespace {

py::array read_image(const std::filesystem::path& path) {
    Image image;
    {
        py::gil_scoped_release release;
        image = io::load_image(path);
    }
    return image_array(std::move(image));
}

}  // namespace
}  // namespace facetween::python

PYBIND11_MODULE(_facetween, m) {
    namespace py = pybind11;
    using namespace facetween::python;
    m.doc() = "facetween's native module: the C++ library's staged pipeline over numpy arrays.";
    init_main_thread();
    m.attr("__version__") = facetween::version_string;
    m.attr("git_revision") = facetween::git_revision;
    bind_errors(m);
    bind_model(m);
    bind_pipeline(m);
    bind_pair(m);
    m.def("read_image", &read_image, py::arg("path"), R"doc(
The photo at `path` decoded as facetween decodes its inputs (JPEG, PNG, GIF, WebP, TIFF, BMP;
EXIF orientation applied, grey and alpha made RGB): an (H, W, 3) uint8 array. InputError for a
missing, unreadable or broken file.)doc");
}
