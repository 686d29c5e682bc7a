#include "facetween/io/pts.hpp"

#include <charconv>
#include <cmath>

#include "facetween/core/error.hpp"
#include "facetween/io/files.hpp"

namespace facetween::io {
namespace {

std::string_view trim(std::string_view s) {
    const auto is_space = [](char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\n'; };
    while (!s.empty() && is_space(s.front()))
        s.remove_prefix(1);
    while (!s.empty() && is_space(s.back()))
        s.remove_suffix(1);
    return s;
}

bool parse_float(std::string_view token, float& value) {
    const auto [end, ec] = std::from_chars(token.data(), token.data() + token.size(), value);
    return ec == std::errc() && end == token.data() + token.size() && std::isfinite(value);
}

}  // namespace

std::vector<Eigen::Vector2f> parse_pts(const std::string& text, const std::string& name) {
    std::vector<std::string_view> lines;
    std::vector<int> numbers;  // 1-based line number of each kept line
    std::string_view rest = text;
    int line_number = 0;
    while (!rest.empty()) {
        const std::size_t end = rest.find('\n');
        const std::string_view line = trim(rest.substr(0, end));
        ++line_number;
        if (!line.empty()) {
            lines.push_back(line);
            numbers.push_back(line_number);
        }
        if (end == std::string_view::npos)
            break;
        rest.remove_prefix(end + 1);
    }
    const auto error = [&](std::size_t index, const char* what) {
        const int line = index < numbers.size() ? numbers[index] : line_number + 1;
        fail(ErrorKind::input, "{}:{}: {}", name, line, what);
    };
    std::size_t i = 0;
    if (i >= lines.size() || lines[i].substr(0, 8) != "version:")
        error(i, "expected 'version: 1'");
    if (trim(lines[i].substr(8)) != "1")
        error(i, "unsupported version (expected 'version: 1')");
    ++i;
    if (i >= lines.size() || lines[i].substr(0, 9) != "n_points:")
        error(i, "expected 'n_points: N'");
    int count = -1;
    {
        const std::string_view value = trim(lines[i].substr(9));
        const auto [end, ec] = std::from_chars(value.data(), value.data() + value.size(), count);
        if (ec != std::errc() || end != value.data() + value.size() || count < 0 || count > 100000)
            error(i, "bad point count");
    }
    ++i;
    if (i >= lines.size() || lines[i] != "{")
        error(i, "expected '{'");
    ++i;
    std::vector<Eigen::Vector2f> points;
    points.reserve(static_cast<std::size_t>(count));
    for (int k = 0; k < count; ++k, ++i) {
        if (i >= lines.size() || lines[i] == "}")
            error(i, "fewer points than n_points says");
        const std::string_view line = lines[i];
        const std::size_t space = line.find_first_of(" \t");
        if (space == std::string_view::npos)
            error(i, "expected two coordinates 'x y'");
        const std::string_view xs = trim(line.substr(0, space)), ys = trim(line.substr(space));
        float x = 0, y = 0;
        if (!parse_float(xs, x) || !parse_float(ys, y))
            error(i, "expected two finite numbers 'x y'");
        points.emplace_back(x - 1.0f, y - 1.0f);
    }
    if (i >= lines.size() || lines[i] != "}")
        error(i, "expected '}' after the points");
    ++i;
    if (i < lines.size())
        error(i, "unexpected content after '}'");
    return points;
}

std::vector<Eigen::Vector2f> read_pts(const std::filesystem::path& path) {
    const std::vector<std::uint8_t> bytes = read_file(path, 1 << 24);
    return parse_pts(std::string(bytes.begin(), bytes.end()), path.string());
}

std::string format_pts(const std::vector<Eigen::Vector2f>& points) {
    std::string out = fmt::format("version: 1\nn_points: {}\n{{\n", points.size());
    for (const auto& p : points) {
        if (!std::isfinite(p.x()) || !std::isfinite(p.y()))
            fail(ErrorKind::internal, "cannot write a non-finite landmark ({}, {})", p.x(), p.y());
        out += fmt::format("{:.3f} {:.3f}\n", p.x() + 1.0f, p.y() + 1.0f);
    }
    out += "}\n";
    return out;
}

void write_pts(const std::filesystem::path& path, const std::vector<Eigen::Vector2f>& points) {
    write_text_atomic(path, format_pts(points));
}

}  // namespace facetween::io
