// The exception classes: facetween.Error and one subclass per exit code of the command line.

#include "common.hpp"
#include "facetween/core/error.hpp"

namespace facetween::python {
namespace {

struct ErrorClass {
    ErrorKind kind;
    const char* name;
    const char* doc;
    PyObject* extra_base;  ///< a built-in class the Python user may also catch it as
};

// Held for the life of the process (the module is never unloaded).
PyObject* error_base = nullptr;
PyObject* error_classes[7] = {};

PyObject* class_for(ErrorKind kind) {
    const int code = static_cast<int>(kind);
    if (code >= 1 && code <= 6 && error_classes[code])
        return error_classes[code];
    return error_base;
}

}  // namespace

void bind_errors(py::module_& m) {
    error_base = PyErr_NewExceptionWithDoc(
        "facetween.Error",
        "Base class of every error facetween raises. str(e) is one line naming the file and the "
        "problem; exit_code is the code the command line exits with for it.",
        PyExc_Exception, nullptr);
    if (!error_base)
        throw py::error_already_set();
    py::handle(error_base).attr("exit_code") = 1;
    m.attr("Error") = py::handle(error_base);

    const ErrorClass classes[] = {
        {ErrorKind::internal, "InternalError",
         "An unexpected failure (a bug, no OpenGL for rendering): exit code 1.", nullptr},
        {ErrorKind::usage, "UsageError",
         "A bad argument or option value, or an array of the wrong dtype or shape: exit code 2. "
         "Also a ValueError.",
         PyExc_ValueError},
        {ErrorKind::input, "InputError",
         "An input file is missing, unreadable or not a valid image / .pts file: exit code 3.",
         nullptr},
        {ErrorKind::no_face, "NoFaceError",
         "No face found in a photo, or the requested face does not exist: exit code 4.", nullptr},
        {ErrorKind::model, "ModelError",
         "Model data missing or corrupt (run scripts/setup.sh): exit code 5.", nullptr},
        {ErrorKind::output, "OutputError",
         "An output file or folder cannot be written (or exists, without force=True): exit "
         "code 6.",
         nullptr},
    };
    for (const ErrorClass& c : classes) {
        const std::string qualified = std::string("facetween.") + c.name;
        py::object bases =
            c.extra_base
                ? py::object(py::make_tuple(py::handle(error_base), py::handle(c.extra_base)))
                : py::reinterpret_borrow<py::object>(error_base);
        PyObject* type = PyErr_NewExceptionWithDoc(qualified.c_str(), c.doc, bases.ptr(), nullptr);
        if (!type)
            throw py::error_already_set();
        py::handle(type).attr("exit_code") = static_cast<int>(c.kind);
        error_classes[static_cast<int>(c.kind)] = type;
        m.attr(c.name) = py::handle(type);
    }

    py::register_exception_translator([](std::exception_ptr error) {
        try {
            if (error)
                std::rethrow_exception(error);
        } catch (const Cancelled& e) {
            PyErr_SetString(PyExc_KeyboardInterrupt, e.what());
        } catch (const Error& e) {
            PyErr_SetString(class_for(e.kind()), e.what());
        }
    });
}

}  // namespace facetween::python
