// Python keywords -> the library's option structs, and small results as Python objects.

#include <cmath>

#include "facetween/animate/easing.hpp"
#include "facetween/core/error.hpp"
#include "state.hpp"

namespace facetween::python {
namespace {

/// Moves kwargs[key] into `value` (converted, TypeError naming the key) if it is there.
template <typename T>
void take(py::dict& kwargs, const char* key, T& value) {
    if (!kwargs.contains(key))
        return;
    py::object item = kwargs[key];
    PyDict_DelItemString(kwargs.ptr(), key);
    try {
        value = item.cast<T>();
    } catch (const py::cast_error&) {
        throw py::type_error(std::string(key) + ": expected " + py::type_id<T>() + ", got " +
                             py::str(py::type::of(item)).cast<std::string>());
    }
}

}  // namespace

render::View parse_view(py::handle view) {
    if (py::isinstance<py::str>(view)) {
        const auto name = view.cast<std::string>();
        if (name == "front")
            return render::front_view;
        if (name == "side")
            return render::side_view;
        if (name == "photo") {
            render::View photo;
            photo.photo = true;
            return photo;
        }
        fail(ErrorKind::usage,
             "view '{}': expected 'front', 'side', 'photo', a yaw in degrees or (yaw, "
             "pitch)",
             name);
    }
    double yaw = 0, pitch = 0;
    if (py::isinstance<py::tuple>(view) || py::isinstance<py::list>(view)) {
        auto pair = view.cast<std::vector<double>>();
        if (pair.size() != 2)
            fail(ErrorKind::usage, "view: expected (yaw, pitch) in degrees, got {} numbers",
                 pair.size());
        yaw = pair[0];
        pitch = pair[1];
    } else {
        yaw = view.cast<double>();
    }
    if (!std::isfinite(yaw) || !std::isfinite(pitch) || std::abs(yaw) > 180 || std::abs(pitch) > 90)
        fail(ErrorKind::usage, "view ({}, {}): expected yaw -180..180 and pitch -90..90 degrees",
             yaw, pitch);
    return {yaw, pitch};
}

void read_prepare_options(py::dict& kwargs, pipeline::PrepareOptions& options) {
    std::string identity = pipeline::identity_mode_name(options.identity);
    take(kwargs, "identity", identity);
    options.identity = pipeline::parse_identity_mode(identity);
    take(kwargs, "texture_size", options.texture_size);
    take(kwargs, "identity_prior", options.fit.identity_prior_weight);
    take(kwargs, "refine", options.fit.refine);
    std::string camera = fit::camera_choice_name(options.fit.camera);
    take(kwargs, "camera", camera);
    options.fit.camera = fit::parse_camera_choice(camera);
    take(kwargs, "focal_mm", options.fit.focal_35mm);
    take(kwargs, "light", options.light.enabled);
    take(kwargs, "eyes", options.eyes);
    take(kwargs, "mouth", options.mouth);
    std::string transfer = texture::transfer_name(options.light.transfer);
    take(kwargs, "transfer", transfer);
    options.light.transfer = texture::parse_transfer(transfer);
}

void read_write_options(py::dict& kwargs, pipeline::MorphOptions& options) {
    take(kwargs, "frames", options.frames);
    take(kwargs, "fps", options.fps);
    take(kwargs, "size", options.size);
    take(kwargs, "sheet_frames", options.sheet_frames);
    take(kwargs, "ping_pong", options.ping_pong);
    take(kwargs, "video", options.video);
    take(kwargs, "gif", options.gif);
    take(kwargs, "glb", options.glb);
    take(kwargs, "meshes", options.meshes);
    take(kwargs, "force", options.force);
    std::string easing(animate::easing_name(options.easing));
    take(kwargs, "easing", easing);
    options.easing = animate::parse_easing(easing);
    std::string shading = render::shading_name(options.render.shading);
    take(kwargs, "shading", shading);
    options.render.shading = render::parse_shading(shading);
    std::string photo = options.in_photo.photo == 0 ? "a" : "b";
    take(kwargs, "photo", photo);
    options.in_photo.photo = pipeline::parse_photo_choice(photo);
    if (kwargs.contains("views")) {
        py::object views = kwargs["views"];
        PyDict_DelItemString(kwargs.ptr(), "views");
        options.views.clear();
        if (py::isinstance<py::str>(views)) {
            options.views.push_back(parse_view(views));
        } else {
            for (py::handle v : views)
                options.views.push_back(parse_view(v));
        }
    }
}

void refuse_unknown(const py::dict& kwargs, const char* function) {
    for (auto item : kwargs)
        throw py::type_error(std::string(function) + "() got an unexpected keyword argument '" +
                             py::str(item.first).cast<std::string>() + "'");
}

py::dict timings_dict(const pipeline::Timings& t) {
    py::dict d;
    for (const auto& [name, ms] : t.named())
        d[name] = ms;
    return d;
}

}  // namespace facetween::python
