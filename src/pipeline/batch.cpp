// run_batch and merge_batch: the items of a manifest on J workers into one batch folder, and the
// index and overview over what every shard recorded there.
//
// The batch folder OUT:
//   NAME/                      one finished item: a morph output folder with its report.json
//   .NAME.partial-XXXXXXXXXXXX an item being written (or left by a killed run: removed when the
//                              item runs again, see io::StagedDirectory)
//   .facetween-batch/plan.json the manifest as validated (written by every run, the same text)
//   .facetween-batch/items/NAME.json  each item's last outcome
//   index.jsonl, overview.png  written by merge_batch()

#include "facetween/pipeline/batch.hpp"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <ctime>
#include <exception>
#include <mutex>
#include <thread>

#include <unistd.h>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "facetween/export/png.hpp"
#include "facetween/export/sheet.hpp"
#include "facetween/io/files.hpp"
#include "facetween/io/image_io.hpp"

namespace facetween::pipeline {
namespace fs = std::filesystem;
using json = nlohmann::ordered_json;

namespace {

constexpr const char* batch_dir_name = ".facetween-batch";

fs::path batch_dir(const fs::path& out) {
    return out / batch_dir_name;
}
fs::path record_path(const fs::path& out, const std::string& name) {
    return batch_dir(out) / "items" / (name + ".json");
}

/// A finished item: its folder holds report.json (written last, inside the staged folder).
bool finished(const fs::path& folder) {
    std::error_code ec;
    return fs::is_regular_file(folder / "report.json", ec);
}

/// The files of a finished item's folder, relative to it, sorted (the marker left out).
std::vector<std::string> listing(const fs::path& folder) {
    std::vector<std::string> files;
    std::error_code ec;
    for (fs::recursive_directory_iterator it(folder, ec), end; !ec && it != end; it.increment(ec)) {
        if (it->is_regular_file(ec) && it->path().filename() != io::output_marker_name)
            files.push_back(fs::relative(it->path(), folder, ec).string());
    }
    std::sort(files.begin(), files.end());
    return files;
}

int parse_positive(const std::string& text, const char* what) {
    int value = -1;
    try {
        value = parse_whole_number(text);
    } catch (const Error&) {
        value = -1;
    }
    if (value < 0 || value > 100000)
        fail(ErrorKind::usage, "{} '{}' is not a number from 0 to 100000", what, text);
    return value;
}

std::string now_utc() {
    const std::time_t now = std::time(nullptr);
    std::tm utc{};
    gmtime_r(&now, &utc);
    char text[32];
    std::strftime(text, sizeof text, "%Y-%m-%dT%H:%M:%SZ", &utc);
    return text;
}

std::string host_name() {
    char name[256] = {};
    return ::gethostname(name, sizeof name - 1) == 0 ? std::string(name) : std::string();
}

json record_json(const ItemRecord& record, const Shard& shard) {
    json j;
    j["name"] = record.name;
    j["status"] = status_name(record.status);
    j["skipped"] = record.skipped;
    j["error"] = record.status == ItemRecord::Status::failed
                     ? json{{"kind", error_kind_name(record.error_kind)},
                            {"exit_code", record.exit_code},
                            {"message", record.message}}
                     : json(nullptr);
    j["seconds"] = std::round(record.seconds * 1000) / 1000;
    j["outputs"] = record.outputs;
    j["shard"] = shard.name();
    j["host"] = host_name();
    j["pid"] = ::getpid();
    j["finished_at"] = now_utc();
    return j;
}

json plan_json(const Manifest& manifest) {
    json items = json::array();
    for (const BatchItem& item : manifest.items) {
        json settings = json::object();
        for (const auto& [column, text] : item.settings)
            settings[column] = text;
        items.push_back({{"name", item.name},
                         {"a", item.a.string()},
                         {"b", item.b.string()},
                         {"line", item.line},
                         {"settings", settings}});
    }
    return {{"format", 1},
            {"manifest", fs::absolute(manifest.path).lexically_normal().string()},
            {"items", items}};
}

/// Reads a JSON file of the batch folder; null when it is missing or unreadable (a record being
/// replaced is renamed into place, so a reader sees the old or the new one, never a part).
json read_json(const fs::path& path) {
    std::error_code ec;
    if (!fs::is_regular_file(path, ec))
        return nullptr;
    try {
        const std::vector<std::uint8_t> bytes = io::read_file(path, std::uintmax_t(64) << 20);
        json j = json::parse(bytes.begin(), bytes.end(), nullptr, false);
        return j.is_discarded() ? json(nullptr) : j;
    } catch (const Error&) {
        return nullptr;
    }
}

/// Makes `out` a batch folder (or checks that it is one): missing, empty, or holding
/// .facetween-batch/. Anything else is refused, so a batch never writes into a folder of the
/// user's.
void open_batch_folder(const fs::path& out) {
    std::error_code ec;
    const fs::file_status status = fs::symlink_status(out, ec);
    if (fs::exists(status)) {
        if (!fs::is_directory(fs::status(out, ec)))
            fail(ErrorKind::output, "{} exists and is not a folder", out.string());
        const bool empty = fs::is_empty(out, ec);
        if (!empty && !fs::is_directory(batch_dir(out), ec))
            fail(ErrorKind::output,
                 "{} holds files and is not a batch folder (no {}): choose a new folder for the "
                 "batch",
                 out.string(), batch_dir_name);
    }
    fs::create_directories(batch_dir(out) / "items", ec);
    if (ec)
        fail(ErrorKind::output, "cannot create {}: {}", (batch_dir(out) / "items").string(),
             ec.message());
}

/// Runs one item into OUT/NAME: skipped when finished, else prepare + write_outputs staged and
/// committed. Every failure but a cancellation becomes the record's.
ItemRecord run_item(Resources& resources, const BatchItem& item, const fs::path& out,
                    const CancelToken& cancel) {
    ItemRecord record;
    record.name = item.name;
    const fs::path folder = out / item.name;
    if (finished(folder)) {
        io::remove_stale_output(folder);  // a run killed between its commit and its unlock
        record.status = ItemRecord::Status::done;
        record.skipped = true;
        record.outputs = listing(folder);
        return record;
    }
    const auto start = std::chrono::steady_clock::now();
    auto fail_with = [&](ErrorKind kind, const std::string& message) {
        record.status = ItemRecord::Status::failed;
        record.error_kind = kind;
        record.exit_code = static_cast<int>(kind);
        record.message = message;
    };
    try {
        cancel.check();
        io::StagedDirectory staged(folder, {false, {item.a, item.b, resources.face_model().dir}});
        PairResult pair = prepare(resources, {item.a, item.b}, item.options, cancel);
        release_stage_buffers(pair);
        MorphResult result =
            write_outputs(pair, item.options, staged, resources.face_model(), cancel);
        cancel.check();
        staged.commit();
        record.status = ItemRecord::Status::done;
        record.outputs = std::move(result.files);
        std::erase(record.outputs, std::string(io::output_marker_name));
    } catch (const Cancelled&) {
        throw;
    } catch (const Error& e) {
        fail_with(e.kind(), e.what());
    } catch (const std::bad_alloc&) {
        fail_with(ErrorKind::internal, "out of memory");
    } catch (const std::exception& e) {
        fail_with(ErrorKind::internal, fmt::format("unexpected failure: {}", e.what()));
    }
    record.seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    return record;
}

/// The overview's cell width and columns for `count` sheets of about `aspect` (height / width):
/// cells as wide as legible (up to 1100 px) while the whole picture stays under about 40
/// megapixels, laid out about as wide as high.
std::pair<int, int> overview_layout(std::size_t count, double aspect) {
    const double n = double(std::max<std::size_t>(count, 1));
    const int width =
        int(std::clamp(std::sqrt(40e6 / (n * std::max(aspect, 0.05) * 1.3)), 160.0, 1100.0));
    const int columns =
        std::clamp(int(std::lround(std::sqrt(n * aspect * 1.3))), 1, int(std::min(n, 16.0)));
    return {width, columns};
}

void write_overview(const fs::path& out, const json& plan, const std::vector<json>& lines) {
    std::vector<std::string> labels;
    std::vector<Image> sheets;
    for (std::size_t i = 0; i < lines.size(); ++i) {
        const std::string name = plan["items"][i]["name"];
        const std::string status = lines[i]["status"];
        Image sheet;
        if (status == "done" && fs::is_regular_file(out / name / "sheet.png")) {
            try {
                sheet = io::load_image(out / name / "sheet.png");
            } catch (const Error&) {
                sheet = Image();  // a damaged sheet: the cell says so
            }
        }
        labels.push_back(sheet.empty() && status == "done" ? fmt::format("{} (no sheet)", name)
                         : status == "done"                ? name
                                                           : fmt::format("{}: {}", name, status));
        sheets.push_back(std::move(sheet));
    }
    double aspect = 0.2;
    for (const Image& s : sheets) {
        if (!s.empty()) {
            aspect = double(s.height) / s.width;
            break;
        }
    }
    const auto [width, columns] = overview_layout(sheets.size(), aspect);
    exporter::write_png(out / "overview.png",
                        exporter::labelled_grid(labels, sheets, width, columns));
}

/// One index line per item of `plan`, from what the batch folder says of it: done (its folder
/// holds report.json), failed (its record says so) or pending; counted into `summary`.
std::vector<json> index_lines(const fs::path& out, const json& plan, MergeSummary& summary) {
    std::vector<json> lines;
    for (const json& item : plan["items"]) {
        const std::string name = item.value("name", "");
        json line = item;
        const json record = read_json(record_path(out, name));
        const std::string said = record.is_object() ? record.value("status", "") : "";
        const bool done = finished(out / name);
        const bool failed = !done && said == "failed";
        line["status"] = done ? "done" : failed ? "failed" : "pending";
        line["error"] = failed ? record.value("error", json(nullptr)) : json(nullptr);
        // A finished item whose record is missing (the run was killed between the commit and
        // the record) is listed from its folder.
        const bool recorded = (done && said == "done") || failed;
        line["outputs"] = !done      ? json::array()
                          : recorded ? record.value("outputs", json::array())
                                     : json(listing(out / name));
        line["seconds"] = recorded ? record.value("seconds", 0.0) : 0.0;
        for (const char* key : {"shard", "host", "finished_at"})
            line[key] = recorded ? record.value(key, json(nullptr)) : nullptr;
        summary.items++;
        summary.done += done;
        summary.failed += failed;
        summary.pending += !done && !failed;
        lines.push_back(std::move(line));
    }
    return lines;
}

void write_index(const fs::path& out, const json& plan, const std::vector<json>& lines) {
    std::string index;
    for (const json& line : lines)
        index += line.dump() + "\n";
    io::write_text_atomic(out / "index.jsonl", index);
    write_overview(out, plan, lines);
}

}  // namespace

const char* status_name(ItemRecord::Status status) noexcept {
    switch (status) {
        case ItemRecord::Status::done:
            return "done";
        case ItemRecord::Status::failed:
            return "failed";
        case ItemRecord::Status::pending:
            break;
    }
    return "pending";
}

std::string Shard::name() const {
    return fmt::format("{}/{}", index + 1, count);
}

Shard parse_shard(const std::string& text) {
    const std::size_t slash = text.find('/');
    if (slash == std::string::npos)
        fail(ErrorKind::usage, "shard '{}': expected K/N, e.g. 2/8", text);
    const int k = parse_positive(text.substr(0, slash), "shard");
    const int n = parse_positive(text.substr(slash + 1), "shard count");
    if (n < 1 || k < 1 || k > n)
        fail(ErrorKind::usage, "shard '{}': expected K/N with 1 <= K <= N", text);
    return {k - 1, n};
}

std::optional<Shard> shard_from_environment(std::optional<int> count,
                                            const std::function<const char*(const char*)>& get) {
    auto variable = [&](const char* name) -> const char* {
        const char* value = get ? get(name) : std::getenv(name);
        return value && *value ? value : nullptr;
    };
    if (const char* id = variable("SLURM_ARRAY_TASK_ID")) {
        const char* total = variable("SLURM_ARRAY_TASK_COUNT");
        if (!total)
            fail(ErrorKind::usage, "SLURM_ARRAY_TASK_ID is set but SLURM_ARRAY_TASK_COUNT is not");
        const char* min = variable("SLURM_ARRAY_TASK_MIN");
        const int first = min ? parse_positive(min, "SLURM_ARRAY_TASK_MIN") : 0;
        const int n = count ? *count : parse_positive(total, "SLURM_ARRAY_TASK_COUNT");
        const int index = parse_positive(id, "SLURM_ARRAY_TASK_ID") - first;
        if (n < 1 || index < 0 || index >= n)
            fail(ErrorKind::usage,
                 "SLURM_ARRAY_TASK_ID {} (SLURM_ARRAY_TASK_MIN {}) is not one of {} shards: give "
                 "the array as one contiguous range, --array=0-{}",
                 id, first, n, n - 1);
        return Shard{index, n};
    }
    if (const char* id = variable("JOB_COMPLETION_INDEX")) {
        if (!count)
            fail(ErrorKind::usage,
                 "JOB_COMPLETION_INDEX is set: give --shard-count N (the Indexed Job's "
                 "completions)");
        const int index = parse_positive(id, "JOB_COMPLETION_INDEX");
        if (*count < 1 || index >= *count)
            fail(ErrorKind::usage, "JOB_COMPLETION_INDEX {} is not below --shard-count {}", id,
                 *count);
        return Shard{index, *count};
    }
    if (count)
        fail(ErrorKind::usage,
             "--shard-count needs the shard index from JOB_COMPLETION_INDEX or "
             "SLURM_ARRAY_TASK_ID (neither is set): give --shard K/N instead");
    return std::nullopt;
}

BatchSummary run_batch(Resources& resources, const Manifest& manifest, const fs::path& out,
                       const BatchOptions& options, const CancelToken& cancel,
                       const ItemCallback& on_item) {
    const auto start = std::chrono::steady_clock::now();
    open_batch_folder(out);
    const json plan = plan_json(manifest);
    io::write_text_atomic(batch_dir(out) / "plan.json", plan.dump(1) + "\n");

    std::vector<const BatchItem*> mine;
    mine.reserve(options.shard.size(manifest.items.size()));
    for (std::size_t i = 0; i < manifest.items.size(); ++i) {
        if (options.shard.holds(i))
            mine.push_back(&manifest.items[i]);
    }
    BatchSummary summary;
    summary.items = int(mine.size());
    const int cores = int(std::max(1u, std::thread::hardware_concurrency()));
    const int jobs =
        std::clamp(options.jobs > 0 ? options.jobs : cores, 1, std::max(1, summary.items));

    std::atomic<std::size_t> next{0};
    std::atomic<bool> stop{false};
    std::mutex mutex;  // the summary, the callback and the first fatal exception
    std::exception_ptr fatal;
    auto worker = [&] {
        while (!stop) {
            const std::size_t i = next++;
            if (i >= mine.size())
                return;
            try {
                const ItemRecord record = run_item(resources, *mine[i], out, cancel);
                // A skipped item keeps the record of the run that made it, where there is one.
                const fs::path path = record_path(out, record.name);
                if (!record.skipped || read_json(path).value("status", "") != "done")
                    io::write_text_atomic(path, record_json(record, options.shard).dump(1) + "\n");
                std::lock_guard lock(mutex);
                summary.done += record.status == ItemRecord::Status::done && !record.skipped;
                summary.skipped += record.skipped;
                summary.failed += record.status == ItemRecord::Status::failed;
                if (on_item)
                    on_item(*mine[i], record);
            } catch (...) {  // cancelled, or the batch folder itself cannot be written
                std::lock_guard lock(mutex);
                if (!fatal)
                    fatal = std::current_exception();
                stop = true;
            }
        }
    };
    std::vector<std::thread> workers;
    for (int j = 1; j < jobs; ++j)
        workers.emplace_back(worker);
    worker();
    for (std::thread& t : workers)
        t.join();
    if (fatal)
        std::rethrow_exception(fatal);

    MergeSummary outcomes;
    std::vector<json> lines = index_lines(out, plan, outcomes);
    if (outcomes.pending == 0) {
        write_index(out, plan, lines);
        summary.index_written = true;
    }
    summary.seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    return summary;
}

MergeSummary merge_batch(const fs::path& out) {
    const json plan = read_json(batch_dir(out) / "plan.json");
    if (!plan.is_object() || !plan.contains("items") || !plan["items"].is_array())
        fail(ErrorKind::output, "{} is not a batch folder (no readable {}/plan.json)", out.string(),
             batch_dir_name);
    MergeSummary summary;
    write_index(out, plan, index_lines(out, plan, summary));
    return summary;
}

}  // namespace facetween::pipeline
