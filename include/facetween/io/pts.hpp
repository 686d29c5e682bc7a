#pragma once
// ibug .pts landmark files:
//   version: 1
//   n_points: 68
//   {
//   x y        (one line per point, 1-based pixel coordinates)
//   }
// In memory, points are 0-based (the centre of the top-left pixel is (0, 0)): reading subtracts 1
// and writing adds 1, as ibug's annotations and eos do.

#include <filesystem>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace facetween::io {

/// Parses .pts text into 0-based points (1 is subtracted from each coordinate). Blank lines and
/// CR LF endings are accepted. `name` is used in messages. Throws Error(input) "name:line: what"
/// on any malformed content (bad header, wrong count, a non-number or non-finite coordinate,
/// missing braces, content after '}').
std::vector<Eigen::Vector2f> parse_pts(const std::string& text, const std::string& name);

/// Reads a .pts file of at most 16 MiB (Error(input) when missing, unreadable or malformed).
std::vector<Eigen::Vector2f> read_pts(const std::filesystem::path& path);

/// Formats points (0-based) as .pts text (1-based, 3 decimals). Throws Error(internal) for a
/// non-finite point (it could not be read back).
std::string format_pts(const std::vector<Eigen::Vector2f>& points);

/// Writes a .pts file atomically (Error(output) on failure).
void write_pts(const std::filesystem::path& path, const std::vector<Eigen::Vector2f>& points);

}  // namespace facetween::io
