// facetween landmarks IMG [-o FILE.pts] [--overlay FILE.png] [--all-faces] [--face N] [--json]

#include <filesystem>
#include <memory>

#include <nlohmann/json.hpp>

#include "commands.hpp"
#include "facetween/core/error.hpp"
#include "facetween/export/overlay.hpp"
#include "facetween/io/files.hpp"
#include "facetween/io/image_io.hpp"
#include "facetween/io/pts.hpp"
#include "facetween/landmarks/detector.hpp"

namespace facetween::cli {
namespace fs = std::filesystem;

namespace {

struct LandmarksArgs {
    std::string image;
    std::string output;
    std::string overlay;
    bool all_faces = false;
    int face = 0;  // 1-based, 0 = the largest
    bool json = false;
    int upsample = 0;
    bool force = false;  // replace existing .pts / overlay files
};

std::vector<Eigen::Vector2f> as_vector(const FaceLandmarks& face) {
    return {face.points.begin(), face.points.end()};
}

/// FILE.pts for the first face, FILE.2.pts, FILE.3.pts ... for the others.
fs::path numbered(const fs::path& path, std::size_t index) {
    if (index == 0)
        return path;
    fs::path out = path;
    out.replace_extension(fmt::format(".{}{}", index + 1, path.extension().string()));
    return out;
}

int run_landmarks(const LandmarksArgs& args, const GlobalOptions& global) {
    if (args.all_faces && args.face > 0)
        fail(ErrorKind::usage, "--all-faces and --face cannot be combined");
    if (!args.output.empty() && fs::path(args.output).extension() != ".pts")
        fail(ErrorKind::usage, "-o {}: the landmarks file must end in .pts", args.output);
    if (!args.overlay.empty() && fs::path(args.overlay).extension() != ".png")
        fail(ErrorKind::usage, "--overlay {}: the overlay must be a .png file", args.overlay);

    const Image photo = load_photo(args.image, global);
    const landmarks::LandmarkDetector detector;
    landmarks::DetectOptions options;
    options.upsample = args.upsample;
    const std::vector<landmarks::DetectedFace> found = detector.detect(photo, options);
    landmarks::require_face(found.size(), args.image);

    std::vector<std::size_t> chosen;
    if (args.all_faces) {
        for (std::size_t i = 0; i < found.size(); ++i)
            chosen.push_back(i);
    } else if (args.face > 0) {
        if (static_cast<std::size_t>(args.face) > found.size())
            fail(ErrorKind::no_face, "face {} requested but {} has only {}", args.face, args.image,
                 found.size());
        chosen.push_back(static_cast<std::size_t>(args.face - 1));
    } else {
        chosen.push_back(0);
        if (found.size() > 1)
            note(global, "found {} faces in {}; using the largest (see --face N, --all-faces)",
                 found.size(), args.image);
    }

    std::vector<FaceLandmarks> faces;
    for (std::size_t i : chosen)
        faces.push_back(found[i].landmarks);

    // Every file refused before any is written: no run leaves half of its files.
    std::vector<fs::path> pts_files;
    for (std::size_t k = 0; !args.output.empty() && k < faces.size(); ++k)
        pts_files.push_back(numbered(args.output, k));
    io::WriteOptions write;
    write.overwrite = args.force;
    if (!args.force) {
        std::vector<fs::path> targets = pts_files;
        if (!args.overlay.empty())
            targets.emplace_back(args.overlay);
        for (const fs::path& target : targets) {
            std::error_code ec;
            if (fs::exists(fs::symlink_status(target, ec)))
                fail(ErrorKind::output,
                     "{} already exists; it is kept (pass --force to replace it)", target.string());
        }
    }
    if (!args.overlay.empty())
        io::write_file_atomic(
            args.overlay, io::encode_image(exporter::draw_landmarks(photo, faces), "png"), write);
    for (std::size_t k = 0; k < pts_files.size(); ++k)
        io::write_text_atomic(pts_files[k], io::format_pts(as_vector(faces[k])), write);
    if (args.json) {
        nlohmann::json doc;
        doc["path"] = args.image;
        doc["width"] = photo.width;
        doc["height"] = photo.height;
        doc["faces_found"] = found.size();
        doc["faces"] = nlohmann::json::array();
        for (std::size_t k = 0; k < faces.size(); ++k) {
            nlohmann::json face;
            face["index"] = chosen[k] + 1;
            face["score"] = found[chosen[k]].score;
            face["box"] = {{"left", faces[k].box.left},
                           {"top", faces[k].box.top},
                           {"width", faces[k].box.width},
                           {"height", faces[k].box.height}};
            face["landmarks"] = nlohmann::json::array();
            for (const auto& p : faces[k].points)
                face["landmarks"].push_back({p.x(), p.y()});
            doc["faces"].push_back(face);
        }
        fmt::print("{}\n", doc.dump(2));
    } else if (args.output.empty()) {
        for (const FaceLandmarks& face : faces)
            fmt::print("{}", io::format_pts(as_vector(face)));
    }
    detail(global, "{}: {} x {}, {} face(s) found", args.image, photo.width, photo.height,
           found.size());
    return 0;
}

}  // namespace

std::function<int()> setup_landmarks(CLI::App& app, const GlobalOptions& global) {
    auto args = std::make_shared<LandmarksArgs>();
    app.add_option("IMG", args->image, "photo (JPEG, PNG, GIF, BMP, TIFF, WebP)")->required();
    app.add_option("-o,--output", args->output,
                   "write the 68 points as an ibug .pts file (1-based pixels); with --all-faces "
                   "the second face goes to FILE.2.pts and so on (default: print to stdout)");
    app.add_option("--overlay", args->overlay,
                   "write a PNG of the photo with the points and box drawn");
    app.add_flag("--all-faces", args->all_faces, "output every face found, largest first");
    app.add_option("--face", args->face, "output face N (1 = largest)")->check(CLI::PositiveNumber);
    app.add_flag("--json", args->json, "print the faces as JSON on stdout (0-based pixels)");
    app.add_flag("--force", args->force, "replace the -o and --overlay files when they exist");
    app.add_option("--upsample", args->upsample,
                   "upsample the photo N times (x2) before detection, for small faces")
        ->check(CLI::Range(0, 3));
    app.footer(
        "Exit codes: 0 ok, 2 usage, 3 bad input file, 4 no face (or no face N), 5 landmark model "
        "missing, "
        "6 output not writable.");
    return [args, &global] { return run_landmarks(*args, global); };
}

}  // namespace facetween::cli
