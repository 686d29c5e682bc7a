// read_manifest: a batch's CSV or JSON Lines manifest, read and checked whole before any work.

#include <algorithm>
#include <charconv>
#include <cmath>
#include <optional>
#include <set>
#include <string_view>

#include <unistd.h>

#include <fmt/ranges.h>
#include <nlohmann/json.hpp>

#include "facetween/io/files.hpp"
#include "facetween/pipeline/batch.hpp"
#include "facetween/pipeline/in_photo.hpp"
#include "facetween/render/framing.hpp"

namespace facetween::pipeline {
namespace fs = std::filesystem;

namespace {

/// A row as read: its line and its cells by column.
struct RawRow {
    int line = 0;
    std::vector<std::pair<std::string, std::string>> cells;
};

/// The problems found, each "line N: ...", reported together at the end.
struct Problems {
    std::vector<std::string> list;
    template <typename... Args>
    void add(int line, fmt::format_string<Args...> format, Args&&... args) {
        list.push_back(
            fmt::format("line {}: {}", line, fmt::format(format, std::forward<Args>(args)...)));
    }
};

bool known_column(const std::string& column) {
    return column == "name" || column == "a" || column == "b" ||
           std::find_if(manifest_option_columns.begin(), manifest_option_columns.end(),
                        [&](const char* known) { return column == known; }) !=
               manifest_option_columns.end();
}

// --- CSV (RFC 4180: quoted fields, "" inside quotes, CRLF or LF) -----------------------------

/// The records of a CSV text, each with the line it starts on.
std::vector<std::pair<int, std::vector<std::string>>> csv_records(std::string_view text,
                                                                  const fs::path& path) {
    std::vector<std::pair<int, std::vector<std::string>>> records;
    std::vector<std::string> fields;
    std::string field;
    bool quoted = false, any = false;
    int line = 1, record_line = 1;
    auto end_record = [&] {
        fields.push_back(std::move(field));
        field.clear();
        const bool blank = fields.size() == 1 && fields[0].empty() && !any;
        if (!blank)
            records.emplace_back(record_line, std::move(fields));
        fields.clear();
        any = false;
        record_line = line;
    };
    for (std::size_t i = 0; i < text.size(); ++i) {
        const char c = text[i];
        if (quoted) {
            if (c == '"' && i + 1 < text.size() && text[i + 1] == '"') {
                field += '"';
                ++i;
            } else if (c == '"') {
                quoted = false;
            } else {
                if (c == '\n')
                    ++line;
                field += c;
            }
        } else if (c == '"' && field.empty()) {
            quoted = any = true;
        } else if (c == ',') {
            fields.push_back(std::move(field));
            field.clear();
            any = true;
        } else if (c == '\n' || c == '\r') {
            if (c == '\r' && i + 1 < text.size() && text[i + 1] == '\n')
                ++i;
            ++line;
            end_record();
        } else {
            field += c;
            any = true;
        }
    }
    if (quoted)
        fail(ErrorKind::usage, "{}: line {}: a quoted field is not closed", path.string(),
             record_line);
    if (!field.empty() || !fields.empty() || any)
        end_record();
    return records;
}

std::vector<RawRow> read_csv(std::string_view text, const fs::path& path, Problems& problems) {
    const auto records = csv_records(text, path);
    if (records.empty())
        fail(ErrorKind::usage, "{}: the manifest is empty (expected a header row name,a,b)",
             path.string());
    const auto& [header_line, header] = records.front();
    // The header is checked first: a bad column would otherwise be reported on every row.
    Problems header_problems;
    std::set<std::string> seen;
    for (const std::string& column : header) {
        if (!seen.insert(column).second)
            header_problems.add(header_line, "column '{}' appears twice", column);
        else if (!known_column(column))
            header_problems.add(header_line, "unknown column '{}' (expected name, a, b or {})",
                                column, fmt::join(manifest_option_columns, ", "));
    }
    for (const char* column : {"name", "a", "b"}) {
        if (!seen.count(column))
            header_problems.add(header_line, "no '{}' column", column);
    }
    if (!header_problems.list.empty())
        fail(ErrorKind::usage, "{}: {}", path.string(), fmt::join(header_problems.list, "; "));
    std::vector<RawRow> rows;
    for (std::size_t r = 1; r < records.size(); ++r) {
        const auto& [line, fields] = records[r];
        if (fields.size() != header.size()) {
            problems.add(line, "{} fields where the header has {}", fields.size(), header.size());
            continue;
        }
        RawRow row{line, {}};
        for (std::size_t c = 0; c < fields.size(); ++c)
            row.cells.emplace_back(header[c], fields[c]);
        rows.push_back(std::move(row));
    }
    return rows;
}

// --- JSON Lines -------------------------------------------------------------------------------

std::vector<RawRow> read_json_lines(std::string_view text, Problems& problems) {
    std::vector<RawRow> rows;
    int line = 0;
    std::size_t begin = 0;
    while (begin < text.size()) {
        std::size_t end = text.find('\n', begin);
        if (end == std::string_view::npos)
            end = text.size();
        std::string_view content = text.substr(begin, end - begin);
        begin = end + 1;
        ++line;
        if (content.find_first_not_of(" \t\r") == std::string_view::npos)
            continue;
        const nlohmann::json object = nlohmann::json::parse(content, nullptr, false);
        if (object.is_discarded() || !object.is_object()) {
            problems.add(line, "not a JSON object");
            continue;
        }
        RawRow row{line, {}};
        bool scalars = true;
        for (const auto& [key, value] : object.items()) {
            if (value.is_string()) {
                row.cells.emplace_back(key, value.get<std::string>());
            } else if (value.is_number() || value.is_boolean()) {
                row.cells.emplace_back(key, value.dump());
            } else {
                problems.add(line, "{}: expected a string, number or true/false", key);
                scalars = false;
            }
        }
        if (scalars)
            rows.push_back(std::move(row));
    }
    return rows;
}

// --- Values -----------------------------------------------------------------------------------

bool parse_bool(const std::string& text) {
    if (text == "true" || text == "1" || text == "yes")
        return true;
    if (text == "false" || text == "0" || text == "no")
        return false;
    fail(ErrorKind::usage, "'{}' is not true or false", text);
}

double parse_number(const std::string& text) {
    double value = 0;
    const auto [end, error] = std::from_chars(text.data(), text.data() + text.size(), value);
    if (error != std::errc() || end != text.data() + text.size() || text.empty() ||
        !std::isfinite(value))
        fail(ErrorKind::usage, "'{}' is not a number", text);
    return value;
}

/// Applies one option column (a manifest_option_columns name) to `options`.
void apply_setting(MorphOptions& options, const std::string& column, const std::string& text) {
    if (column == "identity")
        options.identity = parse_identity_mode(text);
    else if (column == "frames")
        options.frames = parse_whole_number(text);
    else if (column == "fps")
        options.fps = parse_whole_number(text);
    else if (column == "size")
        options.size = parse_whole_number(text);
    else if (column == "texture_size")
        options.texture_size = parse_whole_number(text);
    else if (column == "views")
        options.views = render::parse_views(text);
    else if (column == "easing")
        options.easing = animate::parse_easing(text);
    else if (column == "ping_pong")
        options.ping_pong = parse_bool(text);
    else if (column == "refine")
        options.fit.refine = parse_bool(text);
    else if (column == "identity_prior")
        options.fit.identity_prior_weight = parse_number(text);
    else if (column == "camera")
        options.fit.camera = fit::parse_camera_choice(text);
    else if (column == "focal_mm")
        options.fit.focal_35mm = parse_number(text);
    else if (column == "outputs")
        select_outputs(options, text);
    else if (column == "shading")
        options.render.shading = render::parse_shading(text);
    else if (column == "light")
        options.light.enabled = parse_bool(text);
    else if (column == "transfer")
        options.light.transfer = texture::parse_transfer(text);
    else if (column == "eyes")
        options.eyes = parse_bool(text);
    else if (column == "mouth")
        options.mouth = parse_bool(text);
    else if (column == "photo")
        options.in_photo.photo = parse_photo_choice(text);
    else if (column == "photo_light_follows")
        options.in_photo.light_follows = parse_bool(text);
    else
        fail(ErrorKind::internal, "manifest column '{}' has no setting", column);
}

bool valid_name(const std::string& name) {
    return !name.empty() && name.size() <= 128 && name[0] != '.' &&
           std::all_of(name.begin(), name.end(), [](char c) {
               return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
                      c == '.' || c == '_' || c == '-';
           });
}

/// The photo of column `column` resolved against the manifest's folder; a problem when it is
/// not a readable regular file.
fs::path photo_path(const std::string& text, const fs::path& base, const char* column, int line,
                    Problems& problems) {
    if (text.empty()) {
        problems.add(line, "{}: no photo given", column);
        return {};
    }
    fs::path path = fs::path(text).is_absolute() ? fs::path(text) : base / text;
    path = path.lexically_normal();
    std::error_code ec;
    const fs::file_status status = fs::status(path, ec);
    if (!fs::exists(status))
        problems.add(line, "{}: {} does not exist", column, path.string());
    else if (!fs::is_regular_file(status))
        problems.add(line, "{}: {} is not a regular file", column, path.string());
    else if (::access(path.c_str(), R_OK) != 0)
        problems.add(line, "{}: {} cannot be read", column, path.string());
    return path;
}

/// One row made into an item, or its problems added.
std::optional<BatchItem> make_item(const RawRow& row, const fs::path& base,
                                   const MorphOptions& defaults, std::set<std::string>& names,
                                   Problems& problems) {
    BatchItem item;
    item.line = row.line;
    item.options = defaults;
    std::string a, b;
    bool have_name = false, have_a = false, have_b = false;
    const std::size_t before = problems.list.size();
    for (const auto& [column, text] : row.cells) {
        if (column == "name") {
            item.name = text, have_name = true;
        } else if (column == "a") {
            a = text, have_a = true;
        } else if (column == "b") {
            b = text, have_b = true;
        } else if (!known_column(column)) {
            problems.add(row.line, "unknown column '{}' (expected name, a, b or {})", column,
                         fmt::join(manifest_option_columns, ", "));
        } else if (!text.empty()) {
            try {
                apply_setting(item.options, column, text);
                item.settings.emplace_back(column, text);
            } catch (const Error& e) {
                problems.add(row.line, "{}: {}", column, e.what());
            }
        }
    }
    // As on the command line: without the light stage the shading is photo unless the row says.
    const bool shading_given = std::any_of(item.settings.begin(), item.settings.end(),
                                           [](const auto& s) { return s.first == "shading"; });
    if (!shading_given)
        item.options.render.shading = default_shading(item.options.light.enabled);
    for (const auto& [present, column] :
         {std::pair{have_name, "name"}, std::pair{have_a, "a"}, std::pair{have_b, "b"}}) {
        if (!present)
            problems.add(row.line, "no '{}' column", column);
    }
    if (have_name && !valid_name(item.name))
        problems.add(row.line,
                     "name '{}' is not a folder name (letters, digits, '.', '_', '-'; not "
                     "starting with '.'; at most 128)",
                     item.name);
    else if (have_name && (item.name == "index.jsonl" || item.name == "overview.png"))
        problems.add(row.line, "name '{}' is the batch's own file in OUT", item.name);
    else if (have_name && !names.insert(item.name).second)
        problems.add(row.line, "name '{}' is used by an earlier row", item.name);
    if (have_a)
        item.a = photo_path(a, base, "a", row.line, problems);
    if (have_b)
        item.b = photo_path(b, base, "b", row.line, problems);
    if (problems.list.size() == before) {
        try {
            item.options.validate();
        } catch (const Error& e) {
            problems.add(row.line, "{}", e.what());
        }
    }
    if (problems.list.size() != before)
        return std::nullopt;
    return item;
}

bool is_json_lines(const fs::path& path, std::string_view text) {
    const std::string ext = path.extension().string();
    if (ext == ".jsonl" || ext == ".ndjson")
        return true;
    if (ext == ".csv")
        return false;
    const std::size_t first = text.find_first_not_of(" \t\r\n");
    return first != std::string_view::npos && text[first] == '{';
}

}  // namespace

Manifest read_manifest(const fs::path& path, const MorphOptions& defaults) {
    const std::vector<std::uint8_t> bytes = io::read_file(path, std::uintmax_t(256) << 20);
    std::string_view text(reinterpret_cast<const char*>(bytes.data()), bytes.size());
    if (text.substr(0, 3) == "\xEF\xBB\xBF")  // a byte order mark, as spreadsheets write
        text.remove_prefix(3);
    if (text.find('\0') != std::string_view::npos)
        fail(ErrorKind::usage, "{}: not a text file (expected CSV or JSON Lines)", path.string());

    Problems problems;
    const std::vector<RawRow> rows = is_json_lines(path, text) ? read_json_lines(text, problems)
                                                               : read_csv(text, path, problems);
    const fs::path base = fs::absolute(path).parent_path();
    Manifest manifest{path, {}};
    std::set<std::string> names;
    for (const RawRow& row : rows) {
        if (std::optional<BatchItem> item = make_item(row, base, defaults, names, problems))
            manifest.items.push_back(std::move(*item));
    }
    if (!problems.list.empty()) {
        const std::size_t shown = std::min<std::size_t>(problems.list.size(), 20);
        fail(ErrorKind::usage, "{}: {} problem{} (nothing was run): {}{}", path.string(),
             problems.list.size(), problems.list.size() == 1 ? "" : "s",
             fmt::join(problems.list.begin(), problems.list.begin() + long(shown), "; "),
             shown < problems.list.size() ? "; ..." : "");
    }
    if (manifest.items.empty())
        fail(ErrorKind::usage, "{}: the manifest has no items", path.string());
    return manifest;
}

int parse_whole_number(const std::string& text) {
    const char* first = text.data() + (text.starts_with('+') ? 1 : 0);
    int value = 0;
    const auto [end, error] = std::from_chars(first, text.data() + text.size(), value);
    if (error != std::errc() || end != text.data() + text.size() || first == end)
        fail(ErrorKind::usage, "'{}' is not a whole number", text);
    return value;
}

}  // namespace facetween::pipeline
