// The GIF encoder against the one before it (docs/BENCHMARKS.md, "GIF: the encoder against the
// one before it"): both encode the same frames, interleaved old / new, and the bench prints the
// wall and process CPU time of each run, their medians, the file sizes and the PSNR of each
// decoded file against the frames it was given.
//   build/bench/facetween_gif_bench [--runs N] [--frames FILE.rgb --size WxH] [--save-frames F]
//                                   [--out DIR]
// The frames are by default the job's animation, rendered here: `facetween morph` on the London
// pair 001 at the defaults (60 frames, front and side views of 512 side by side: 1024 x 512).
// --frames reads raw RGB frames instead (e.g. `ffmpeg -i morph.mp4 -f rawvideo -pix_fmt rgb24`),
// --save-frames writes the rendered ones in that form. The old encoder is
// bench/gif_reference.cpp, the baseline copy of the code before the change (never in the
// library). --out keeps both files (old.gif, new.gif) for looking at them.

#include <gif_lib.h>

#include <unistd.h>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <stdexcept>
#include <string>
#include <vector>

#include "bench_harness.hpp"
#include "facetween/animate/easing.hpp"
#include "facetween/core/error.hpp"
#include "facetween/export/gif.hpp"
#include "facetween/pipeline/frame_engine.hpp"
#include "facetween/pipeline/morph_job.hpp"
#include "facetween/pipeline/prepare.hpp"
#include "facetween/render/renderer.hpp"
#include "gif_reference.hpp"

namespace {
namespace fs = std::filesystem;
using namespace facetween;

/// The job's animation frames (RGB, views side by side), rendered as write_outputs renders them.
std::vector<Image> render_job_frames() {
    const fs::path shared = FACETWEEN_SHARED_DIR;
    const fs::path pairs = shared / "faces" / "pairs";
    pipeline::Resources resources(shared / "models" / "sfm");
    pipeline::MorphOptions options;
    const pipeline::PairResult pair = pipeline::prepare(
        resources, {pairs / "london_001_neutral.jpg", pairs / "london_001_smile.jpg"}, options);
    pipeline::FrameEngine engine(pair.scene, options.animation_texture_size(),
                                 options.texture_morph);
    render::Renderer renderer(options.animation_render_options());
    engine.set_topology(renderer);
    pipeline::Frame frame;
    Image view;
    std::vector<Image> frames;
    const int n_views = int(options.views.size());
    for (const float t : animate::frame_times(options.frames, options.easing, options.ping_pong)) {
        engine.texture(t, frame.texture, pipeline::TextureDetail::playback);
        engine.mesh(t, frame.vertices, frame.normals);
        Image out(options.size * n_views, options.size, 3);
        for (int v = 0; v < n_views; ++v) {
            engine.render(renderer, frame, options.views[v], view);
            for (int y = 0; y < view.height; ++y)
                for (int x = 0; x < view.width; ++x)
                    std::copy_n(view.at(x, y), 3, out.at(v * options.size + x, y));
        }
        frames.push_back(std::move(out));
    }
    return frames;
}

std::vector<Image> read_frames(const fs::path& path, int width, int height) {
    std::ifstream in(path, std::ios::binary);
    if (!in)
        throw std::runtime_error("cannot read " + path.string());
    std::vector<Image> frames;
    for (;;) {
        Image frame(width, height, 3);
        if (!in.read(reinterpret_cast<char*>(frame.pixels.data()),
                     std::streamsize(frame.pixels.size())))
            break;
        frames.push_back(std::move(frame));
    }
    if (frames.empty())
        throw std::runtime_error(path.string() + ": not one frame of " + std::to_string(width) +
                                 " x " + std::to_string(height));
    return frames;
}

void save_frames(const fs::path& path, const std::vector<Image>& frames) {
    std::ofstream out(path, std::ios::binary);
    for (const Image& f : frames)
        out.write(reinterpret_cast<const char*>(f.pixels.data()), std::streamsize(f.pixels.size()));
    if (!out)
        throw std::runtime_error("cannot write " + path.string());
}

/// PSNR (dB) of the decoded GIF against `frames`: over all frames, and the worst frame's. The
/// frames are composited as a viewer shows them (rectangles, transparency, disposal).
struct Quality {
    double psnr = 0, worst_frame_psnr = 0;
    int frames = 0;
};

double psnr_of(double squared_error, double count) {
    return squared_error <= 0 ? 99.0 : 10 * std::log10(255.0 * 255.0 * count / squared_error);
}

Quality decoded_quality(const fs::path& path, const std::vector<Image>& frames) {
    int error = 0;
    GifFileType* gif = DGifOpenFileName(path.c_str(), &error);
    if (!gif || DGifSlurp(gif) != GIF_OK)
        throw std::runtime_error("cannot decode " + path.string());
    const int w = gif->SWidth, h = gif->SHeight;
    std::vector<std::uint8_t> canvas(std::size_t(w) * h * 3, 0);
    Quality q;
    q.frames = gif->ImageCount;
    q.worst_frame_psnr = 99;
    double total = 0;
    for (int f = 0; f < gif->ImageCount && f < int(frames.size()); ++f) {
        const SavedImage& image = gif->SavedImages[f];
        GraphicsControlBlock control{};
        control.TransparentColor = NO_TRANSPARENT_COLOR;
        DGifSavedExtensionToGCB(gif, f, &control);
        const GifImageDesc& d = image.ImageDesc;
        const ColorMapObject* map = d.ColorMap ? d.ColorMap : gif->SColorMap;
        for (int y = 0; y < d.Height; ++y) {
            for (int x = 0; x < d.Width; ++x) {
                const int index = image.RasterBits[y * d.Width + x];
                if (index == control.TransparentColor)
                    continue;
                const GifColorType c = map->Colors[index];
                std::uint8_t* p = &canvas[(std::size_t(d.Top + y) * w + d.Left + x) * 3];
                p[0] = c.Red, p[1] = c.Green, p[2] = c.Blue;
            }
        }
        double squared = 0;
        const std::uint8_t* s = frames[f].pixels.data();
        for (std::size_t i = 0; i < canvas.size(); ++i) {
            const double e = double(canvas[i]) - s[i];
            squared += e * e;
        }
        total += squared;
        q.worst_frame_psnr = std::min(q.worst_frame_psnr, psnr_of(squared, double(canvas.size())));
        if (control.DisposalMode == DISPOSE_BACKGROUND)
            throw std::runtime_error("the bench does not composite DISPOSE_BACKGROUND");
    }
    q.psnr = psnr_of(total, double(canvas.size()) * q.frames);
    DGifCloseFile(gif, &error);
    return q;
}

struct Sample {
    double wall_ms, cpu_ms, finish_ms;
};

/// One encode with a fresh writer: every add() and the finish(), timed.
template <typename Writer>
Sample encode(const fs::path& path, const std::vector<Image>& frames) {
    using Clock = std::chrono::steady_clock;
    const double cpu0 = bench::process_cpu_seconds();
    const auto t0 = Clock::now();
    Writer writer(path, frames[0].width, frames[0].height, 30);
    for (const Image& f : frames)
        writer.add(f);
    const auto t1 = Clock::now();
    writer.finish();
    const auto t2 = Clock::now();
    const auto ms = [](auto d) { return std::chrono::duration<double, std::milli>(d).count(); };
    return {ms(t2 - t0), 1e3 * (bench::process_cpu_seconds() - cpu0), ms(t2 - t1)};
}

int run(int argc, char** argv) {
    int runs = 7, width = 0, height = 0;
    fs::path frames_file, save_file, out_dir;
    for (int i = 1; i < argc; ++i) {
        const std::string arg = argv[i];
        const auto value = [&]() -> std::string {
            if (i + 1 >= argc)
                throw std::runtime_error(arg + " needs a value");
            return argv[++i];
        };
        if (arg == "--runs")
            runs = std::max(1, std::stoi(value()));
        else if (arg == "--frames")
            frames_file = value();
        else if (arg == "--size") {
            const std::string s = value();
            if (std::sscanf(s.c_str(), "%dx%d", &width, &height) != 2)
                throw std::runtime_error("--size WxH");
        } else if (arg == "--save-frames")
            save_file = value();
        else if (arg == "--out")
            out_dir = value();
        else
            throw std::runtime_error("unknown argument " + arg + " (see the file's comment)");
    }
    const std::vector<Image> frames =
        frames_file.empty() ? render_job_frames() : read_frames(frames_file, width, height);
    if (!save_file.empty())
        save_frames(save_file, frames);
    const bool keep = !out_dir.empty();
    if (!keep)
        out_dir = fs::temp_directory_path() / ("facetween-gif-bench-" + std::to_string(getpid()));
    fs::create_directories(out_dir);
    const fs::path old_path = out_dir / "old.gif", new_path = out_dir / "new.gif";
    std::printf("%zu frames %d x %d, %d interleaved runs (old, new)\n", frames.size(),
                frames[0].width, frames[0].height, runs);
    std::vector<double> old_wall, new_wall, old_cpu, new_cpu, old_finish, new_finish;
    for (int r = 0; r < runs; ++r) {
        const Sample o = encode<bench::reference::ReferenceGifWriter>(old_path, frames);
        const Sample n = encode<exporter::GifWriter>(new_path, frames);
        std::printf(
            "run %d: old %.1f ms (cpu %.1f, finish %.1f)  new %.1f ms (cpu %.1f, finish "
            "%.1f)\n",
            r + 1, o.wall_ms, o.cpu_ms, o.finish_ms, n.wall_ms, n.cpu_ms, n.finish_ms);
        old_wall.push_back(o.wall_ms), old_cpu.push_back(o.cpu_ms),
            old_finish.push_back(o.finish_ms);
        new_wall.push_back(n.wall_ms), new_cpu.push_back(n.cpu_ms),
            new_finish.push_back(n.finish_ms);
    }
    const auto median = [](std::vector<double> v) { return bench::spread_of(std::move(v)).median; };
    const Quality qo = decoded_quality(old_path, frames), qn = decoded_quality(new_path, frames);
    const double so = double(fs::file_size(old_path)), sn = double(fs::file_size(new_path));
    std::printf(
        "\n| encoder | wall ms (median) | process CPU ms | finish() ms | file | PSNR dB "
        "(worst frame) |\n|---|---|---|---|---|---|\n");
    std::printf("| old | %.1f | %.1f | %.1f | %.2f MB | %.2f (%.2f) |\n", median(old_wall),
                median(old_cpu), median(old_finish), so / 1e6, qo.psnr, qo.worst_frame_psnr);
    std::printf("| new | %.1f | %.1f | %.1f | %.2f MB | %.2f (%.2f) |\n", median(new_wall),
                median(new_cpu), median(new_finish), sn / 1e6, qn.psnr, qn.worst_frame_psnr);
    std::printf("new / old: wall %.3f, CPU %.3f, size %.3f\n", median(new_wall) / median(old_wall),
                median(new_cpu) / median(old_cpu), sn / so);
    if (!keep)
        fs::remove_all(out_dir);
    return 0;
}

}  // namespace

int main(int argc, char** argv) {
    try {
        return run(argc, argv);
    } catch (const std::exception& e) {
        std::fprintf(stderr, "facetween_gif_bench: %s\n", e.what());
        return 1;
    }
}
