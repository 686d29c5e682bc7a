#include "facetween/pipeline/morph_job.hpp"

#include <algorithm>
#include <bit>
#include <string_view>

#include <fmt/ranges.h>

#include "facetween/core/error.hpp"
#include "facetween/io/files.hpp"

namespace facetween::pipeline {
namespace fs = std::filesystem;

void MorphOptions::validate() const {
    PrepareOptions::validate();
    if (frames < 2 || frames > 10000)
        fail(ErrorKind::usage, "frames {}: expected 2..10000", frames);
    if (fps < 1 || fps > 120)
        fail(ErrorKind::usage, "fps {}: expected 1..120", fps);
    if (size < 64 || size > 4096)
        fail(ErrorKind::usage, "size {}: expected 64..4096", size);
    if (views.empty())
        fail(ErrorKind::usage, "views: at least one view is needed");
    if (animation_samples < 1 || animation_samples > 16)
        fail(ErrorKind::usage, "animation_samples {}: expected 1..16", animation_samples);
    if (sheet_frames < 2 || sheet_frames > 21)
        fail(ErrorKind::usage, "sheet_frames {}: expected 2..21", sheet_frames);
    texture_morph.validate();
    gif_encoder.validate();
    in_photo.validate();
    still_render_options().validate();
    if (render.shading != render::Shading::photo && !light.enabled)
        fail(ErrorKind::usage, "shading {}: needs the light stage (light.enabled is false)",
             render::shading_name(render.shading));
}

render::RenderOptions MorphOptions::still_render_options() const {
    render::RenderOptions r = render;
    r.width = r.height = size;
    return r;
}

render::RenderOptions MorphOptions::animation_render_options() const {
    render::RenderOptions r = still_render_options();
    r.samples = animation_samples;
    // Trilinear filtering costs a third of a frame on llvmpipe: without mipmaps when the
    // texture is no larger than a view (about a texel per pixel).
    r.mipmaps = r.mipmaps && animation_texture_size() > size;
    return r;
}

int MorphOptions::animation_texture_size() const {
    const auto view = static_cast<unsigned>(std::max(size, 256));
    return std::min(texture_size, static_cast<int>(std::bit_ceil(view)));
}

namespace {

/// The switch of `options` that output `name` (one of output_names) sets; null for "report".
bool* output_switch(MorphOptions& options, std::string_view name) {
    if (name == "sheet")
        return &options.sheet;
    if (name == "overlays")
        return &options.overlays;
    if (name == "mp4")
        return &options.video;
    if (name == "gif")
        return &options.gif;
    if (name == "glb")
        return &options.glb;
    if (name == "meshes")
        return &options.meshes;
    if (name == "viewer")
        return &options.scene;
    return nullptr;
}

}  // namespace

void select_outputs(MorphOptions& options, const std::string& list) {
    const bool all = list == "all";
    for (const char* name : output_names) {
        if (bool* on = output_switch(options, name))
            *on = all;
    }
    if (all)
        return;
    std::vector<std::string> seen;
    std::size_t begin = 0;
    while (begin <= list.size()) {
        const std::size_t end = std::min(list.find(',', begin), list.size());
        const std::string name = list.substr(begin, end - begin);
        begin = end + 1;
        if (std::find(seen.begin(), seen.end(), name) != seen.end())
            fail(ErrorKind::usage, "'{}' is listed twice", name);
        if (std::find_if(output_names.begin(), output_names.end(),
                         [&](const char* known) { return name == known; }) == output_names.end())
            fail(ErrorKind::usage, "'{}' is not an output (expected all or some of {})", name,
                 fmt::join(output_names, ","));
        seen.push_back(name);
        if (bool* on = output_switch(options, name))
            *on = true;
    }
}

MorphResult run_morph(Resources& resources, const fs::path& a, const fs::path& b,
                      const fs::path& out, const MorphOptions& options, Progress& progress,
                      const CancelToken& cancel) {
    options.validate();
    const std::array<fs::path, 2> photos{a, b};
    // Refuse an existing or unwritable OUT before any work, and hold it while the job runs.
    io::StagedDirectory staged(out, output_folder_options(resources, photos, options));
    PairResult pair = prepare(resources, photos, options, cancel, progress);
    release_stage_buffers(pair);
    MorphResult result =
        write_outputs(pair, options, staged, resources.face_model(), cancel, progress);
    cancel.check();
    staged.commit();
    result.out = staged.target();
    return result;
}

}  // namespace facetween::pipeline
