// The runner of long calls (common.hpp, run_job): which thread is Python's main thread.

#include <atomic>

#include "common.hpp"

namespace facetween::python {
namespace {
std::atomic<unsigned long> main_thread_ident{0};
}  // namespace

void init_main_thread() {
    main_thread_ident =
        py::module_::import("threading").attr("main_thread")().attr("ident").cast<unsigned long>();
}

bool on_main_thread() noexcept {
    return PyThread_get_thread_ident() == main_thread_ident.load();
}

bool wait_released(Done& done, std::chrono::milliseconds timeout) {
    py::gil_scoped_release release;
    return done.wait_for(timeout);
}

}  // namespace facetween::python
