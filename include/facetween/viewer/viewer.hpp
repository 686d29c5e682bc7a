#pragma once
// The interactive viewer of `facetween view` (like the paper's visualizer, Results): a GLFW
// window with Dear ImGui controls over the renderer's FaceDrawer, morphing mesh and texture
// live through the pipeline's FrameEngine, from a scene saved by `facetween morph` (io/scene.hpp)
// or one made in memory (pipeline::prepare).

#include <filesystem>

#include "facetween/animate/easing.hpp"
#include "facetween/io/scene.hpp"
#include "facetween/pipeline/frame_engine.hpp"
#include "facetween/pipeline/prepare.hpp"
#include "facetween/render/framing.hpp"
#include "facetween/render/options.hpp"

namespace facetween::viewer {

struct ViewerOptions {
    int width = 1280;  ///< window size in pixels, 64..8192
    int height = 720;  ///< 64..8192
    float t = 0.0f;    ///< the start t in [0, 1]
    /// When not empty: render one frame at t without any overlay, save it there (PNG) and
    /// return, as the offscreen Renderer would render it with `shading` and `view`.
    std::filesystem::path screenshot;
    /// When > 0: play (with the overlay) for this many seconds, then return the measured rate.
    double benchmark_seconds = 0;
    bool play = false;           ///< start playing
    bool loop = true;            ///< A -> B -> A -> ... rather than stopping at B
    double seconds_per_way = 2;  ///< duration of A -> B at speed 1, > 0
    animate::Easing easing = animate::Easing::linear;
    /// Texture morph size while playing (texels, square), when smaller than the scene's
    /// textures; 0 = always the full size. Paused frames and screenshots use the full size.
    int playback_texture_size = 512;
    /// Multisampling while playing, 1..16 (shading.samples when still).
    int playback_samples = 1;
    render::View view = render::front_view;  ///< or the photo view (View::photo): see below
    bool wireframe = false;         ///< start with the mesh edges drawn instead of the faces
    bool landmarks = false;         ///< start with the 68 landmarks painted into the texture
    bool textured = true;           ///< start textured (else grey)
    render::RenderOptions shading;  ///< width and height are ignored (the window's)
    /// Where `S` saves screenshots (screenshot-0001.png, ...).
    std::filesystem::path screenshot_dir = ".";

    /// Throws Error(usage) naming the first field out of range.
    void validate() const;
};

/// What one session measured.
struct ViewerStats {
    int frames = 0;               ///< frames drawn
    double fps = 0;               ///< frames per second over the session (wall clock)
    double interpolation_ms = 0;  ///< mean time per frame of the mesh and texture morph
};

/// Opens the window and runs until it is closed (Esc or the close button), or until the
/// screenshot is written / the benchmark time is over. Throws Error(internal) with the message
/// "no display for the viewer (...); use 'facetween morph' for offscreen output" when $DISPLAY
/// is not set or GLFW cannot open a window with an OpenGL 3.3 core context, Error(output) when
/// the screenshot cannot be written, Error(usage) for bad options.
ViewerStats run_viewer(io::Scene scene, const ViewerOptions& options);

/// The same over an engine already made (its playback texture size is the engine's; options'
/// playback_texture_size is not used).
/// `albedo`: an engine of the same scene's albedos (FrameEngine with relit shading) for relit
/// and studio shading, or none (then options.shading must be photo: Error(usage)).
ViewerStats run_viewer(const pipeline::FrameEngine& engine, const ViewerOptions& options,
                       const pipeline::FrameEngine* albedo = nullptr);

/// The same over a pair prepared in memory (`facetween view A B`): its scene, its albedos, and
/// the photo view (a checkbox "in the photo"; options.view.photo starts with it: the face at t
/// in photo A, pipeline/in_photo.hpp). The other overloads refuse options.view.photo
/// (Error(usage): a saved scene holds no photo).
ViewerStats run_viewer(const pipeline::PairResult& pair, const ViewerOptions& options);

}  // namespace facetween::viewer
