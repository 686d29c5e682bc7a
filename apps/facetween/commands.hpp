#pragma once
// The subcommands of facetween; each is a thin function over the library.

#include <vector>

#include "cli.hpp"

namespace facetween::cli {

std::function<int()> setup_landmarks(CLI::App& app, const GlobalOptions& global);
std::function<int()> setup_fit(CLI::App& app, const GlobalOptions& global);
std::function<int()> setup_morph(CLI::App& app, const GlobalOptions& global);
std::function<int()> setup_morph2d(CLI::App& app, const GlobalOptions& global);
std::function<int()> setup_batch(CLI::App& app, const GlobalOptions& global);
std::function<int()> setup_bench(CLI::App& app, const GlobalOptions& global);
#ifdef FACETWEEN_HAS_VIEWER
std::function<int()> setup_view(CLI::App& app, const GlobalOptions& global);
#endif

/// The table of subcommands, in the order --help lists them.
inline std::vector<Command> command_table() {
    return {
        {"morph", "the main job: two photos -> a textured 3D face morph in OUT", setup_morph},
        {"landmarks", "detect faces and their 68 landmarks in a photo", setup_landmarks},
        {"fit", "fit the 3D face model to photos of one person (shared identity)", setup_fit},
        {"batch", "many pairs from a manifest into one folder: resumable, sharded for clusters",
         setup_batch},
        {"morph2d", "the 2D photo morph: Delaunay warp and blend of two photos", setup_morph2d},
        {"bench", "per-frame cost at 3448 / 16759 / 29587 vertices (paper's Table 1), stages",
         setup_bench},
#ifdef FACETWEEN_HAS_VIEWER
        {"view", "the interactive viewer: a t slider over OUT (or photos A B)", setup_view},
#endif
    };
}

}  // namespace facetween::cli
