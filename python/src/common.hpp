#pragma once
// What the parts of the Python module share: numpy views of the library's buffers, photos from
// Python (a path or an array), the error classes and the runner of long calls (the GIL released,
// Ctrl-C cancelling the call's CancelToken).

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>
#include <pybind11/stl/filesystem.h>

#include <pythread.h>

#include <chrono>
#include <condition_variable>
#include <csignal>
#include <exception>
#include <filesystem>
#include <initializer_list>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <type_traits>
#include <vector>

#include "facetween/core/cancel.hpp"
#include "facetween/core/image.hpp"

namespace facetween::python {

namespace py = pybind11;

// --- arrays.cpp ----------------------------------------------------------------------------

/// A numpy view (no copy) of `shape` elements at `data`, C order, whose base is `owner`: the
/// array keeps `owner` (the Python object holding the buffer) alive. Read-only unless
/// `writeable`. `data` must stay where it is for as long as `owner` lives.
template <typename T>
py::array_t<T> view(const T* data, std::initializer_list<py::ssize_t> shape, py::handle owner,
                    bool writeable = false) {
    std::vector<py::ssize_t> dims(shape);
    std::vector<py::ssize_t> strides(dims.size());
    py::ssize_t stride = sizeof(T);
    for (std::size_t i = dims.size(); i-- > 0;) {
        strides[i] = stride;
        stride *= dims[i];
    }
    py::array_t<T> array(dims, strides, data, owner);
    if (!writeable)
        py::detail::array_proxy(array.ptr())->flags &= ~py::detail::npy_api::NPY_ARRAY_WRITEABLE_;
    return array;
}

/// A view of `image`: H x W x C uint8 (H x W for one channel), base `owner`.
py::array image_view(const Image& image, py::handle owner, bool writeable = false);
/// `image` moved into a new array (H x W x C uint8) that owns it: no copy of the pixels.
py::array image_array(Image&& image);
/// A copy of `count` 2D points as a count x 2 float32 array.
template <typename Points>
py::array_t<float> points_array(const Points& points) {
    py::array_t<float> out({static_cast<py::ssize_t>(points.size()), py::ssize_t{2}});
    auto o = out.template mutable_unchecked<2>();
    for (std::size_t i = 0; i < points.size(); ++i) {
        o(i, 0) = points[i].x();
        o(i, 1) = points[i].y();
    }
    return out;
}

/// A photo given from Python: a path (str or os.PathLike), or an H x W x 3 RGB / H x W grey
/// uint8 array (copied; a non-contiguous array is made contiguous first).
struct PhotoArg {
    std::optional<std::filesystem::path> path;  ///< set for a file
    Image image;                                ///< set for an array
    std::string name;                           ///< for messages: the path, or `array_name`
};
/// Reads `photo` (see PhotoArg). Error(usage) for an array of another dtype or shape, TypeError
/// for anything else. Needs the GIL.
PhotoArg photo_arg(py::handle photo, const std::string& array_name);
/// The image of `photo`: its array, or its file decoded (Error(input) naming it); `warnings`
/// gets the decoder's. Runs without Python (call it with the GIL released).
Image load_photo(const PhotoArg& photo, std::vector<std::string>* warnings = nullptr);

// --- errors.cpp ----------------------------------------------------------------------------

/// Creates facetween.Error and its subclasses in `m` and translates facetween::Error into them
/// (facetween::Cancelled into KeyboardInterrupt).
void bind_errors(py::module_& m);

// --- the runner of long calls (call.cpp) ------------------------------------------------------

/// Remembers the main thread's id (module initialisation).
void init_main_thread();
/// True on the thread Python runs signal handlers on.
bool on_main_thread() noexcept;

/// A one-shot event a worker sets and the waiting thread waits for.
class Done {
public:
    void set() {
        std::lock_guard lock(mutex_);
        done_ = true;
        ready_.notify_all();
    }
    /// Waits at most `timeout`; true once set.
    bool wait_for(std::chrono::milliseconds timeout) {
        std::unique_lock lock(mutex_);
        return ready_.wait_for(lock, timeout, [this] { return done_; });
    }

private:
    std::mutex mutex_;
    std::condition_variable ready_;
    bool done_ = false;
};

/// Waits for `done` with the GIL released, at most `timeout`.
bool wait_released(Done& done, std::chrono::milliseconds timeout);

/// Runs `job(cancel)` with the GIL released and a CancelToken of its own, and returns its
/// result. On the main thread the job runs on a worker thread while this one runs Python's
/// signal handlers every 20 ms: when one raises (Ctrl-C: KeyboardInterrupt) the token is
/// cancelled, the job unwinds at its next check point (removing what it had staged) and that
/// exception is raised here. On other threads (where Python runs no signal handlers) the job
/// runs on the calling thread. The job must not touch Python objects.
template <typename Job>
auto run_job(Job&& job) -> std::invoke_result_t<Job&, const CancelToken&> {
    using Result = std::invoke_result_t<Job&, const CancelToken&>;
    static_assert(!std::is_void_v<Result>, "run_job needs a job that returns a value");
    CancelToken cancel;
    if (!on_main_thread()) {
        py::gil_scoped_release release;
        return job(cancel);
    }
    std::optional<Result> result;
    std::exception_ptr error;
    Done done;
    std::thread worker([&] {
        try {
            result.emplace(job(cancel));
        } catch (...) {
            error = std::current_exception();
        }
        done.set();
    });
    bool interrupted = false;
    while (!wait_released(done, std::chrono::milliseconds(20))) {
        if (PyErr_CheckSignals() != 0) {
            interrupted = true;
            cancel.cancel(SIGINT);
            while (!wait_released(done, std::chrono::milliseconds(1000))) {
            }
            break;
        }
    }
    {
        py::gil_scoped_release release;
        worker.join();
    }
    if (interrupted)
        throw py::error_already_set();  // the handler's exception, KeyboardInterrupt for Ctrl-C
    if (error)
        std::rethrow_exception(error);
    return std::move(*result);
}

// --- the bindings ----------------------------------------------------------------------------

void bind_model(py::module_& m);
void bind_pipeline(py::module_& m);
void bind_pair(py::module_& m);

}  // namespace facetween::python
