// facetween batch MANIFEST -o OUT [--jobs J] [--shard K/N] [--outputs LIST]: many pairs, one
// model load; facetween batch --merge OUT: the index and overview of a sharded batch.

#include <memory>
#include <mutex>
#include <optional>

#include "commands.hpp"
#include "facetween/core/error.hpp"
#include "facetween/model/checksums.hpp"
#include "facetween/pipeline/batch.hpp"
#include "signals.hpp"

namespace facetween::cli {
namespace {

struct BatchArgs {
    std::string manifest, out, merge, model_dir, shard, outputs = "all";
    int jobs = 0;
    std::optional<int> shard_count;
};

/// The exit code of a batch that ran: 0 when every item is done, 7 when some failed (each is
/// recorded in the index), with the error line that says so.
int batch_exit(int failed, int total, const std::string& what) {
    if (failed == 0)
        return 0;
    fmt::print(stderr, "facetween: error: {} of {} items {}\n", failed, total, what);
    return 7;
}

int run_merge(const BatchArgs& args, const GlobalOptions& global) {
    if (!args.manifest.empty() || !args.out.empty())
        fail(ErrorKind::usage, "--merge OUT takes no MANIFEST and no -o");
    const pipeline::MergeSummary s = pipeline::merge_batch(args.merge);
    note(global, "wrote {}/index.jsonl and overview.png: {} items, {} done, {} failed, {} pending",
         args.merge, s.items, s.done, s.failed, s.pending);
    return batch_exit(s.failed + s.pending, s.items,
                      fmt::format("are not done ({} failed, {} pending): see {}/index.jsonl",
                                  s.failed, s.pending, args.merge));
}

int run_batch(const BatchArgs& args, const GlobalOptions& global) {
    if (!args.merge.empty())
        return run_merge(args, global);
    if (args.manifest.empty() || args.out.empty())
        fail(ErrorKind::usage, "batch needs MANIFEST and -o OUT (or --merge OUT)");
    pipeline::MorphOptions defaults;
    try {
        pipeline::select_outputs(defaults, args.outputs);
    } catch (const Error& e) {
        fail(ErrorKind::usage, "--outputs {}: {}", args.outputs, e.what());
    }
    pipeline::BatchOptions options;
    options.jobs = args.jobs;
    if (!args.shard.empty()) {
        if (args.shard_count)
            fail(ErrorKind::usage, "give --shard K/N or --shard-count N, not both");
        options.shard = pipeline::parse_shard(args.shard);
    } else if (auto shard = pipeline::shard_from_environment(args.shard_count)) {
        options.shard = *shard;
    }
    // The whole manifest is checked before the models load.
    const pipeline::Manifest manifest = pipeline::read_manifest(args.manifest, defaults);

    pipeline::Resources resources(args.model_dir, defaults.fit);
    detail(global, "{}", model::describe(resources.face_model().integrity));
    std::mutex mutex;
    int seen = 0;
    const std::size_t mine = options.shard.size(manifest.items.size());
    auto on_item = [&](const pipeline::BatchItem& item, const pipeline::ItemRecord& record) {
        std::lock_guard lock(mutex);
        ++seen;
        if (record.skipped)
            detail(global, "[{}/{}] {}: finished by an earlier run, skipped", seen, mine,
                   item.name);
        else if (record.status == pipeline::ItemRecord::Status::done)
            note(global, "[{}/{}] {}: done in {:.1f} s", seen, mine, item.name, record.seconds);
        else
            note(global, "warning: [{}/{}] {} (line {}) failed: {}", seen, mine, item.name,
                 item.line, record.message);
    };
    const pipeline::BatchSummary s =
        pipeline::run_batch(resources, manifest, args.out, options, interruption_token(), on_item);
    note(global,
         "shard {} of {}: {} items, {} done, {} skipped (done before), {} failed, {:.1f} s{}",
         options.shard.name(), args.manifest, s.items, s.done, s.skipped, s.failed, s.seconds,
         s.index_written ? fmt::format("; wrote {}/index.jsonl", args.out)
                         : fmt::format("; other shards still have items: run facetween batch "
                                       "--merge {} when they are done",
                                       args.out));
    return batch_exit(s.failed, s.items,
                      fmt::format("failed: see {}/.facetween-batch/items/ {}", args.out,
                                  s.index_written ? "and index.jsonl" : "(and the merged index)"));
}

}  // namespace

std::function<int()> setup_batch(CLI::App& app, const GlobalOptions& global) {
    auto args = std::make_shared<BatchArgs>();
    app.add_option("MANIFEST", args->manifest,
                   "CSV (header name,a,b and option columns) or JSON Lines: docs/BATCH.md");
    app.add_option("-o,--output", args->out,
                   "the batch folder: one folder per item (made if missing; an existing one "
                   "resumes)");
    app.add_option("--jobs", args->jobs, "pairs in flight at once (default: the cores)")
        ->check(CLI::Range(0, 256));
    app.add_option("--shard", args->shard,
                   "K/N: run only the items of shard K of N (item i is in shard i mod N + 1); "
                   "default from SLURM_ARRAY_TASK_ID / SLURM_ARRAY_TASK_COUNT");
    app.add_option("--shard-count", args->shard_count,
                   "N shards, the index from JOB_COMPLETION_INDEX (a Kubernetes Indexed Job)")
        ->check(CLI::Range(1, 100000));
    app.add_option("--outputs", args->outputs,
                   "what each item writes: all (default) or some of "
                   "report,sheet,overlays,mp4,gif,glb,meshes,viewer (report.json always)");
    app.add_option("--merge", args->merge,
                   "OUT: write OUT/index.jsonl and overview.png from every shard's records");
    app.add_option("--model", args->model_dir,
                   "folder with the Surrey Face Model files (default: the lookup in README)");
    app.footer(
        "Each item is OUT/NAME/, as `facetween morph` writes it; a rerun skips finished items "
        "and redoes those a killed run left unfinished. OUT/index.jsonl records every item.\n"
        "Exit codes: 0 every item done, 7 some items failed (the index says which), 2 usage or "
        "a bad manifest (nothing run), 5 model missing, 6 OUT not usable, 130 / 143 stopped by "
        "SIGINT / SIGTERM (finished items kept, unfinished ones removed).");
    return [args, &global] { return run_batch(*args, global); };
}

}  // namespace facetween::cli
