// Many morphs in one process through the library API (pipeline::run_morph), printing the
// resident set size and the heap in use after each: memory must not grow from run to run
// (docs/HARDENING.md has the figures).
//
//   facetween_morph_soak [--runs 50] [--frames 5] [--size 256] [--texture-size 512]
//                        [--model DIR] [--faces DIR] [--out DIR] [--max-growth-mib M]
//                        [--max-heap-growth-mib H] [--settle-runs K]
//
// The runs cycle through the London pairs of FACETWEEN_SHARED/faces/pairs (or --faces) into one
// OUT, replaced each time (--force). With --max-growth-mib the exit status is 1 when the
// resident set after the last run exceeds the one after run K (--settle-runs, default 2: the
// allocator's arenas fill over the first runs, as the worker threads of each run allocate from
// their own) by more than M MiB; with --max-heap-growth-mib, the same for the bytes malloc has
// handed out and not got back after run 1 (the sharper leak test: the resident set also holds
// the allocator's free lists).

#include <malloc.h>
#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <utility>
#include <vector>

#include <fmt/format.h>

#include "facetween/core/error.hpp"
#include "facetween/pipeline/morph_job.hpp"

namespace {
namespace fs = std::filesystem;
using namespace facetween;

/// VmRSS of this process in MiB, from /proc/self/status.
double resident_mib() {
    std::ifstream status("/proc/self/status");
    std::string line;
    while (std::getline(status, line)) {
        if (line.rfind("VmRSS:", 0) == 0)
            return std::stod(line.substr(6)) / 1024.0;  // kB
    }
    return 0.0;
}

/// Bytes handed out by malloc and not freed (all arenas), in MiB.
double heap_in_use_mib() {
    const struct mallinfo2 info = ::mallinfo2();
    return double(info.uordblks + info.hblkhd) / (1024.0 * 1024.0);
}

double cpu_seconds() {
    struct rusage usage {};
    ::getrusage(RUSAGE_SELF, &usage);
    return double(usage.ru_utime.tv_sec + usage.ru_stime.tv_sec) +
           1e-6 * double(usage.ru_utime.tv_usec + usage.ru_stime.tv_usec);
}

struct Args {
    int runs = 50;
    pipeline::MorphOptions options;
    fs::path model, faces, out;
    double max_growth_mib = -1;
    double max_heap_growth_mib = -1;
    int settle_runs = 2;
};

[[noreturn]] void usage(const std::string& problem) {
    fmt::print(stderr,
               "facetween_morph_soak: {}\nusage: facetween_morph_soak [--runs N] [--frames F] "
               "[--size S] [--texture-size T] [--model DIR] [--faces DIR] [--out DIR] "
               "[--max-growth-mib M] [--max-heap-growth-mib H] [--settle-runs K]\n",
               problem);
    std::exit(2);
}

Args parse(int argc, char** argv) {
    Args args;
    args.options.frames = 5;
    args.options.size = 256;
    args.options.texture_size = 512;
    args.options.force = true;
    const char* shared = std::getenv("FACETWEEN_SHARED");
    const fs::path shared_dir =
        shared && *shared ? fs::path(shared) : fs::path(FACETWEEN_SHARED_DIR);
    args.model = shared_dir / "models" / "sfm";
    args.faces = shared_dir / "faces" / "pairs";
    args.out = fs::temp_directory_path() / fmt::format("facetween-soak-{}", ::getpid());
    for (int i = 1; i < argc; ++i) {
        const std::string flag = argv[i];
        if (i + 1 >= argc)
            usage(flag + " needs a value");
        const std::string value = argv[++i];
        try {
            if (flag == "--runs")
                args.runs = std::stoi(value);
            else if (flag == "--frames")
                args.options.frames = std::stoi(value);
            else if (flag == "--size")
                args.options.size = std::stoi(value);
            else if (flag == "--texture-size")
                args.options.texture_size = std::stoi(value);
            else if (flag == "--model")
                args.model = value;
            else if (flag == "--faces")
                args.faces = value;
            else if (flag == "--out")
                args.out = value;
            else if (flag == "--max-growth-mib")
                args.max_growth_mib = std::stod(value);
            else if (flag == "--max-heap-growth-mib")
                args.max_heap_growth_mib = std::stod(value);
            else if (flag == "--settle-runs")
                args.settle_runs = std::stoi(value);
            else
                usage("unknown option " + flag);
        } catch (const std::logic_error&) {
            usage(fmt::format("{} {}: not a number", flag, value));
        }
    }
    if (args.runs < 1)
        usage("--runs must be at least 1");
    if (args.settle_runs < 1)
        usage("--settle-runs must be at least 1");
    args.settle_runs = std::min(args.settle_runs, args.runs);
    return args;
}

}  // namespace

int main(int argc, char** argv) {
    const Args args = parse(argc, argv);
    std::vector<std::pair<fs::path, fs::path>> pairs;
    for (const char* id : {"001", "005", "006", "021", "025", "042"}) {
        const fs::path a = args.faces / fmt::format("london_{}_neutral.jpg", id);
        const fs::path b = args.faces / fmt::format("london_{}_smile.jpg", id);
        if (fs::exists(a) && fs::exists(b))
            pairs.emplace_back(a, b);
    }
    if (pairs.empty()) {
        fmt::print(stderr, "facetween_morph_soak: no London pairs in {}\n", args.faces.string());
        return 2;
    }
    try {
        const double rss_start = resident_mib();
        pipeline::Resources resources(args.model, args.options.fit);
        fmt::print("# {} runs, --frames {} --size {} --texture-size {}, {} pairs, OUT {}\n",
                   args.runs, args.options.frames, args.options.size, args.options.texture_size,
                   pairs.size(), args.out.string());
        fmt::print("# resident set at start {:.1f} MiB, after loading the resources {:.1f} MiB\n",
                   rss_start, resident_mib());
        fmt::print("run\tpair\trss_mib\theap_in_use_mib\twall_ms\tcpu_ms\n");
        double rss_settled = 0, rss_last = 0, heap_first = 0, heap_last = 0;
        for (int run = 1; run <= args.runs; ++run) {
            const auto& [a, b] = pairs[std::size_t(run - 1) % pairs.size()];
            const auto start = std::chrono::steady_clock::now();
            const double cpu_start = cpu_seconds();
            pipeline::run_morph(resources, a, b, args.out, args.options);
            const double wall_ms =
                std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start)
                    .count();
            rss_last = resident_mib();
            heap_last = heap_in_use_mib();
            if (run == 1)
                heap_first = heap_last;
            if (run == args.settle_runs)
                rss_settled = rss_last;
            fmt::print("{}\t{}\t{:.1f}\t{:.1f}\t{:.0f}\t{:.0f}\n", run,
                       a.filename().string().substr(0, 10), rss_last, heap_last, wall_ms,
                       1000.0 * (cpu_seconds() - cpu_start));
            std::fflush(stdout);
        }
        std::error_code ec;
        fs::remove_all(args.out, ec);
        const double growth = rss_last - rss_settled;
        const double heap_growth = heap_last - heap_first;
        fmt::print("# resident set after run {} {:.1f} MiB, after run {} {:.1f} MiB: {:+.1f} MiB\n",
                   args.settle_runs, rss_settled, args.runs, rss_last, growth);
        fmt::print("# heap in use after run 1 {:.1f} MiB, after run {} {:.1f} MiB: {:+.2f} MiB\n",
                   heap_first, args.runs, heap_last, heap_growth);
        if (args.max_heap_growth_mib >= 0 && heap_growth > args.max_heap_growth_mib) {
            fmt::print(stderr,
                       "facetween_morph_soak: the heap in use grew by {:.2f} MiB after run 1 "
                       "(limit {:.2f} MiB)\n",
                       heap_growth, args.max_heap_growth_mib);
            return 1;
        }
        if (args.max_growth_mib >= 0 && growth > args.max_growth_mib) {
            fmt::print(stderr,
                       "facetween_morph_soak: the resident set grew by {:.1f} MiB after run {} "
                       "(limit {:.1f} MiB)\n",
                       growth, args.settle_runs, args.max_growth_mib);
            return 1;
        }
    } catch (const Error& e) {
        fmt::print(stderr, "facetween_morph_soak: {}\n", e.what());
        return e.exit_code();
    }
    return 0;
}
