#pragma once
// Progress reporting: long stages tell a Progress sink how far they are; the CLI draws a bar.

#include <string_view>

namespace facetween {

/// Receives progress from long-running stages. The default implementation ignores everything,
/// so library callers that do not care pass nothing.
class Progress {
public:
    virtual ~Progress() = default;
    /// A stage starts; `name` is short and human-readable ("detect", "fit", "render").
    virtual void begin_stage(std::string_view name) { (void)name; }
    /// The current stage is `fraction` (0..1) done.
    virtual void update(double fraction) { (void)fraction; }
    /// The current stage has finished.
    virtual void end_stage() {}
};

/// A Progress that ignores everything.
inline Progress& null_progress() {
    static Progress sink;
    return sink;
}

}  // namespace facetween
