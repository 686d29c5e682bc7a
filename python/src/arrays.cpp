// numpy arrays in and out: views of the library's buffers, images moved into arrays, photos
// from Python.

#include <cstring>
#include <utility>

#include "common.hpp"
#include "facetween/core/error.hpp"
#include "facetween/io/image_io.hpp"

namespace facetween::python {

py::array image_view(const Image& image, py::handle owner, bool writeable) {
    const auto h = static_cast<py::ssize_t>(image.height);
    const auto w = static_cast<py::ssize_t>(image.width);
    if (image.channels == 1)
        return view<std::uint8_t>(image.pixels.data(), {h, w}, owner, writeable);
    return view<std::uint8_t>(image.pixels.data(), {h, w, py::ssize_t{image.channels}}, owner,
                              writeable);
}

py::array image_array(Image&& image) {
    auto* owned = new Image(std::move(image));
    py::capsule owner(owned, [](void* p) { delete static_cast<Image*>(p); });
    return image_view(*owned, owner, true);
}

namespace {

bool is_path(py::handle object) {
    return py::isinstance<py::str>(object) || py::hasattr(object, "__fspath__");
}

Image image_from_array(py::handle object, const std::string& name) {
    auto array = py::reinterpret_borrow<py::array>(object);
    const py::dtype dtype = array.dtype();
    if (dtype.kind() != 'u' || dtype.itemsize() != 1)
        fail(ErrorKind::usage, "{}: expected a uint8 array (H x W x 3 RGB or H x W grey), got {}",
             name, dtype.attr("name").cast<std::string>());
    const bool grey = array.ndim() == 2;
    if (!grey && !(array.ndim() == 3 && array.shape(2) == 3)) {
        std::string shape;
        for (py::ssize_t i = 0; i < array.ndim(); ++i)
            shape += (i ? ", " : "") + std::to_string(array.shape(i));
        fail(ErrorKind::usage, "{}: expected shape (H, W, 3) RGB or (H, W) grey, got ({})", name,
             shape);
    }
    const auto height = array.shape(0), width = array.shape(1);
    if (height < 1 || width < 1 || height > 100'000 || width > 100'000)
        fail(ErrorKind::usage, "{}: {} x {} pixels: expected 1..100000 each", name, width, height);
    // A view (a slice, a transposed or BGR-reversed array) is made contiguous first.
    auto contiguous = py::array_t<std::uint8_t, py::array::c_style>::ensure(array);
    if (!contiguous)
        throw py::error_already_set();
    Image image(static_cast<int>(width), static_cast<int>(height), 3);
    const std::uint8_t* src = contiguous.data();
    const std::size_t count = static_cast<std::size_t>(width) * height;
    if (grey) {
        for (std::size_t i = 0; i < count; ++i)
            std::memset(&image.pixels[3 * i], src[i], 3);
    } else {
        std::memcpy(image.pixels.data(), src, 3 * count);
    }
    return image;
}

}  // namespace

PhotoArg photo_arg(py::handle photo, const std::string& array_name) {
    PhotoArg arg;
    if (is_path(photo)) {
        arg.path = py::module_::import("os").attr("fspath")(photo).cast<std::filesystem::path>();
        arg.name = arg.path->string();
    } else if (py::isinstance<py::array>(photo)) {
        arg.name = array_name;
        arg.image = image_from_array(photo, array_name);
    } else {
        throw py::type_error(array_name + ": expected a path or a numpy uint8 array, got " +
                             py::str(py::type::of(photo)).cast<std::string>());
    }
    return arg;
}

Image load_photo(const PhotoArg& photo, std::vector<std::string>* warnings) {
    if (!photo.path)
        return photo.image;
    io::DecodedImage decoded = io::load_image_with_warnings(*photo.path);
    if (warnings)
        warnings->insert(warnings->end(), decoded.warnings.begin(), decoded.warnings.end());
    return std::move(decoded.image);
}

}  // namespace facetween::python
