// facetween morph2d A B -o OUT [--frames N] [--overwrite]: the paper's 2D photo morph (Fig. 7).

#include <filesystem>
#include <memory>

#include "commands.hpp"
#include "facetween/core/error.hpp"
#include "facetween/export/sheet.hpp"
#include "facetween/io/files.hpp"
#include "facetween/io/image_io.hpp"
#include "facetween/landmarks/detector.hpp"
#include "facetween/morph/photo_morph.hpp"

namespace facetween::cli {
namespace fs = std::filesystem;

namespace {

struct Morph2dArgs {
    std::string a;
    std::string b;
    std::string output;
    int frames = 11;
    int sheet_height = 256;
    bool overwrite = false;
};

FaceLandmarks largest_face(const landmarks::LandmarkDetector& detector, const Image& photo,
                           const std::string& path, const GlobalOptions& global) {
    const landmarks::LargestFace found = detector.detect_largest(photo, path);
    if (found.faces_found > 1)
        note(global, "found {} faces in {}; using the largest", found.faces_found, path);
    return found.landmarks;
}

int run_morph2d(const Morph2dArgs& args, const GlobalOptions& global) {
    // Refuse an existing OUT before the slow work.
    io::OutputFolderOptions folder;
    folder.overwrite = args.overwrite;
    folder.keep = {args.a, args.b};
    io::StagedDirectory out(args.output, folder);
    TerminalProgress progress(global);

    progress.begin_stage("landmarks");
    const Image a = load_photo(args.a, global);
    const Image b = load_photo(args.b, global);
    const landmarks::LandmarkDetector detector;
    const FaceLandmarks landmarks_a = largest_face(detector, a, args.a, global);
    const FaceLandmarks landmarks_b = largest_face(detector, b, args.b, global);
    progress.end_stage();

    progress.begin_stage("morph");
    const morph::PiecewiseAffineMorph morph =
        morph::make_photo_morph(a, landmarks_a, b, landmarks_b);
    fs::create_directories(out.path() / "frames");
    std::vector<Image> frames(static_cast<std::size_t>(args.frames), Image(a.width, a.height));
    for (int i = 0; i < args.frames; ++i) {
        const float t =
            args.frames == 1 ? 0.0f : static_cast<float>(i) / static_cast<float>(args.frames - 1);
        morph.frame(t, frames[static_cast<std::size_t>(i)]);
        io::save_image(out.path() / "frames" / fmt::format("frame_{:03d}.png", i),
                       frames[static_cast<std::size_t>(i)]);
        progress.update(static_cast<double>(i + 1) / args.frames);
    }
    io::save_image(out.path() / "sheet.png",
                   exporter::contact_sheet(frames, args.frames, args.sheet_height));
    progress.end_stage();
    out.commit();
    detail(global, "{}: {} frames of {} x {}, {} triangles", args.output, args.frames, a.width,
           a.height, morph.triangles().rows());
    return 0;
}

}  // namespace

std::function<int()> setup_morph2d(CLI::App& app, const GlobalOptions& global) {
    auto args = std::make_shared<Morph2dArgs>();
    app.add_option("A", args->a, "first photo (t = 0)")->required();
    app.add_option("B", args->b, "second photo (t = 1); scaled to the size of A when it differs")
        ->required();
    app.add_option("-o,--output", args->output, "output folder: frames/frame_NNN.png and sheet.png")
        ->required();
    app.add_option("--frames", args->frames,
                   "number of frames, t = 0 ... 1 evenly spaced (default 11)")
        ->check(CLI::Range(1, 1000));
    app.add_option("--sheet-height", args->sheet_height,
                   "height of one cell of sheet.png in pixels (default 256)")
        ->check(CLI::Range(16, 2048));
    app.add_flag(
        "--force,--overwrite", args->overwrite,
        "replace OUT when it exists (only a folder facetween wrote, holding nothing else)");
    app.footer(
        "Landmarks on both photos plus the image corners and edge midpoints are "
        "Delaunay-triangulated; "
        "each frame warps both photos piecewise-affinely to the in-between points and blends "
        "them.\n"
        "Exit codes: 0 ok, 2 usage, 3 bad input file, 4 no face, 5 landmark model missing, 6 "
        "output not writable.");
    return [args, &global] { return run_morph2d(*args, global); };
}

}  // namespace facetween::cli
