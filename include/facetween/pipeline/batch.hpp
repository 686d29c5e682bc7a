#pragma once
// The batch runner of `facetween batch`: many pairs from a manifest, one model load, J workers,
// each item its own output folder written atomically, resumable after any kind of stop, and
// sharded for cluster job arrays (Slurm, Kubernetes Indexed Jobs). docs/BATCH.md has the user's
// side: the manifest format, the folder layout, resume and failures.

#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "facetween/core/cancel.hpp"
#include "facetween/core/error.hpp"
#include "facetween/pipeline/morph_job.hpp"
#include "facetween/pipeline/resources.hpp"

namespace facetween::pipeline {

/// One pair of the manifest: its name (the folder OUT/NAME), its photos and its job's options.
struct BatchItem {
    std::string name;
    std::filesystem::path a, b;  ///< absolute (relative paths are the manifest folder's)
    int line = 0;                ///< the manifest line it came from (1-based)
    /// The option columns the row set, as given (column, text): they are recorded in the index.
    std::vector<std::pair<std::string, std::string>> settings;
    MorphOptions options;  ///< the defaults with the row's settings applied
};

/// A manifest, read and validated whole.
struct Manifest {
    std::filesystem::path path;
    std::vector<BatchItem> items;
};

/// The option columns a manifest row may set, besides name, a and b. Each takes the value the
/// `facetween morph` flag of the same name takes (identity_prior: --identity-prior; refine:
/// true/false, the opposite of --no-refine; outputs: the batch's --outputs list for this row).
inline constexpr std::array<const char*, 20> manifest_option_columns = {
    "identity", "frames",   "fps",       "size",    "texture_size",
    "views",    "easing",   "ping_pong", "refine",  "identity_prior",
    "camera",   "focal_mm", "outputs",   "shading", "light",
    "transfer", "eyes",     "mouth",     "photo",   "photo_light_follows"};

/// Reads and checks the whole manifest at `path` before any work: CSV with a header row that
/// names the columns (name, a, b and any of manifest_option_columns; RFC 4180 quoting), or JSON
/// Lines (one object per line with the same keys; a .jsonl / .ndjson name, or a first character
/// '{'). Every row starts from `defaults`. Names are folder names: letters, digits, '.', '_' and
/// '-', not starting with '.', at most 128 characters, each once. Throws Error(input) when the
/// file cannot be read, Error(usage) listing every bad row with its line number (a missing or
/// unreadable photo, an unknown column, a bad value, a duplicate or bad name, no rows).
Manifest read_manifest(const std::filesystem::path& path, const MorphOptions& defaults = {});

/// A part of the manifest for one task of a cluster array: item i belongs to shard i mod count,
/// so the shards 0..count-1 cover the manifest exactly once whatever the count.
struct Shard {
    int index = 0;  ///< 0-based
    int count = 1;
    bool holds(std::size_t item) const noexcept { return int(item % std::size_t(count)) == index; }
    /// How many of `total` items this shard holds.
    std::size_t size(std::size_t total) const noexcept {
        return (total + std::size_t(count - 1 - index)) / std::size_t(count);
    }
    /// "K/N", 1-based as the user writes it.
    std::string name() const;
};

/// A whole number written exactly (digits, an optional sign), else Error(usage) quoting the text.
int parse_whole_number(const std::string& text);

/// "K/N" with 1 <= K <= N <= 100000, else Error(usage) naming the text.
Shard parse_shard(const std::string& text);

/// The shard the environment gives a task of a job array: Slurm's SLURM_ARRAY_TASK_ID (minus
/// SLURM_ARRAY_TASK_MIN) of SLURM_ARRAY_TASK_COUNT, or Kubernetes' JOB_COMPLETION_INDEX of
/// `count` (the Indexed Job's completions, which the pod cannot see). nullopt when neither is
/// set; Error(usage) when they are set but do not make a shard. `get` reads a variable
/// (std::getenv by default; tests give their own).
std::optional<Shard> shard_from_environment(
    std::optional<int> count = std::nullopt,
    const std::function<const char*(const char*)>& get = nullptr);

/// How a batch runs.
struct BatchOptions {
    int jobs = 0;  ///< pairs in flight at once, each with its own renderer; 0: the cores
    Shard shard;
};

/// What became of one item, as OUT/index.jsonl records it.
struct ItemRecord {
    enum class Status { done, failed, pending };
    std::string name;
    Status status = Status::pending;
    bool skipped = false;  ///< done by an earlier run (its folder was there)
    ErrorKind error_kind = ErrorKind::internal;
    int exit_code = 0;    ///< the exit code `facetween morph` would give (failed items)
    std::string message;  ///< the error (failed items)
    double seconds = 0;   ///< wall time of this item's job
    std::vector<std::string> outputs;  ///< files written, relative to OUT/NAME
};

const char* status_name(ItemRecord::Status status) noexcept;

/// A batch run's tally over its shard.
struct BatchSummary {
    int items = 0;  ///< in this shard
    int done = 0, skipped = 0, failed = 0;
    bool index_written = false;  ///< every item of the manifest has an outcome: index written
    double seconds = 0;
};

/// Called after each item, from the worker that ran it (calls are serialised).
using ItemCallback = std::function<void(const BatchItem&, const ItemRecord&)>;

/// Runs the shard's items of `manifest` into `out` (made if missing; an existing folder must be
/// empty or a batch folder: it holds .facetween-batch/). Each item runs prepare() and
/// write_outputs() into OUT/NAME, staged and renamed into place (io::StagedDirectory: a killed
/// run's temporary folder is removed when the item runs again); an item whose folder holds
/// report.json is finished and skipped; a failing item (Error of any kind, out of memory) is
/// recorded and the others go on. The record of each item goes to
/// OUT/.facetween-batch/items/NAME.json; once every item of the manifest has an outcome, whichever
/// shard sees it writes OUT/index.jsonl and OUT/overview.png (merge_batch()). Throws Error(output)
/// when OUT cannot be used, Cancelled when `cancel` was cancelled (the items in flight leave
/// nothing behind; the finished ones stay).
BatchSummary run_batch(Resources& resources, const Manifest& manifest,
                       const std::filesystem::path& out, const BatchOptions& options = {},
                       const CancelToken& cancel = {}, const ItemCallback& on_item = nullptr);

/// What merge_batch() found.
struct MergeSummary {
    int items = 0, done = 0, failed = 0, pending = 0;
};

/// Writes OUT/index.jsonl (one JSON object per manifest item, in manifest order: name, photos,
/// line, settings, status done / failed / pending, error, seconds, outputs) and OUT/overview.png
/// (the finished items' sheets, labelled with their names) from what the shards recorded in the
/// batch folder `out`. Throws Error(output) when `out` is not a batch folder.
MergeSummary merge_batch(const std::filesystem::path& out);

}  // namespace facetween::pipeline
