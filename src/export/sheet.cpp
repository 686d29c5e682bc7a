#include "facetween/export/sheet.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include <fmt/format.h>
#include <opencv2/imgproc.hpp>

#include "facetween/core/error.hpp"
#include "facetween/io/cv_image.hpp"

namespace facetween::exporter {
namespace {

void check_frames(const std::vector<Image>& frames, const char* row, bool allow_empty = false) {
    for (std::size_t i = 0; i < frames.size(); ++i) {
        const Image& f = frames[i];
        if (allow_empty && f.empty() && f.pixels.empty())
            continue;
        if (f.empty() || f.channels == 2 || f.channels < 1 || f.channels > 4 ||
            f.pixels.size() != static_cast<std::size_t>(f.width) * f.height * f.channels)
            fail(ErrorKind::internal, "make_sheet: {} frame {} is empty or not 1, 3 or 4 channels",
                 row, i);
    }
}

/// Copies `frame` into `sheet` with its top-left corner at (left, top), compositing alpha over
/// `background`.
void paste(const Image& frame, Image& sheet, int left, int top,
           const std::array<std::uint8_t, 3>& background) {
    for (int y = 0; y < frame.height; ++y) {
        const std::uint8_t* src = frame.at(0, y);
        std::uint8_t* dst = sheet.at(left, top + y);
        for (int x = 0; x < frame.width; ++x, src += frame.channels, dst += 3) {
            if (frame.channels == 1) {
                dst[0] = dst[1] = dst[2] = src[0];
            } else if (frame.channels == 3) {
                dst[0] = src[0];
                dst[1] = src[1];
                dst[2] = src[2];
            } else {
                const int a = src[3];
                for (int c = 0; c < 3; ++c)
                    dst[c] = static_cast<std::uint8_t>(
                        (src[c] * a + background[c] * (255 - a) + 127) / 255);
            }
        }
    }
}

/// `frame` scaled to `height` pixels (aspect kept), or `frame` itself when height <= 0 or equal.
const Image& scaled(const Image& frame, int height, Image& storage) {
    if (height <= 0 || height == frame.height)
        return frame;
    const int width =
        std::max(1, static_cast<int>(std::lround(double(frame.width) * height / frame.height)));
    storage = Image(width, height, frame.channels);
    cv::Mat out = io::mat_view(storage);
    cv::resize(io::mat_view(frame), out, out.size(), 0, 0,
               height < frame.height ? cv::INTER_AREA : cv::INTER_LINEAR);
    return storage;
}

}  // namespace

Image make_sheet(const std::vector<std::vector<Image>>& rows, const std::vector<float>& t,
                 const SheetOptions& options) {
    if (t.empty())
        fail(ErrorKind::internal, "make_sheet: no t values");
    if (rows.empty())
        fail(ErrorKind::internal, "make_sheet: no rows");
    for (std::size_t r = 0; r < rows.size(); ++r) {
        if (rows[r].size() != t.size())
            fail(ErrorKind::internal, "make_sheet: {} frames in row {} for {} t values",
                 rows[r].size(), r, t.size());
        check_frames(rows[r], fmt::format("row {}", r).c_str());
    }

    // Frames scaled to the cell height, when asked (pointers into the originals otherwise).
    const std::size_t columns = t.size();
    std::vector<Image> storage(rows.size() * columns);
    std::vector<std::vector<const Image*>> cells(rows.size());
    for (std::size_t r = 0; r < rows.size(); ++r)
        for (std::size_t i = 0; i < columns; ++i)
            cells[r].push_back(&scaled(rows[r][i], options.cell_height, storage[r * columns + i]));

    const int margin = std::max(0, options.margin);
    std::vector<int> column_width(columns, 0), row_height(rows.size(), 0);
    for (std::size_t r = 0; r < rows.size(); ++r)
        for (std::size_t i = 0; i < columns; ++i) {
            column_width[i] = std::max(column_width[i], cells[r][i]->width);
            row_height[r] = std::max(row_height[r], cells[r][i]->height);
        }
    const int narrowest = *std::min_element(column_width.begin(), column_width.end());

    const int font = cv::FONT_HERSHEY_SIMPLEX;
    const std::string widest_label =
        fmt::format("t = {:.{}f}", 0.0, std::max(0, options.label_decimals));
    double scale = options.label_scale;
    if (!(scale > 0)) {
        // Fit the label into about 45% of the narrowest column.
        const cv::Size unit = cv::getTextSize(widest_label, font, 1.0, 1, nullptr);
        scale = std::clamp(0.45 * narrowest / std::max(1, unit.width), 0.3, 4.0);
    }
    const int thickness = std::max(1, static_cast<int>(std::lround(scale * 1.6)));
    int baseline = 0;
    const cv::Size label_size = cv::getTextSize(widest_label, font, scale, thickness, &baseline);
    const int label_height = label_size.height + baseline + margin;

    int width = margin;
    for (int w : column_width)
        width += w + margin;
    int height = margin + label_height;
    for (int h : row_height)
        height += h + margin;
    Image sheet(width, height, 3);
    for (std::size_t i = 0; i < sheet.pixels.size(); i += 3) {
        sheet.pixels[i] = options.background[0];
        sheet.pixels[i + 1] = options.background[1];
        sheet.pixels[i + 2] = options.background[2];
    }

    cv::Mat canvas = io::mat_view(sheet);
    const cv::Scalar ink(options.label_colour[0], options.label_colour[1], options.label_colour[2]);
    int left = margin;
    for (std::size_t i = 0; i < columns; ++i) {
        const int cell = column_width[i];
        const std::string label =
            fmt::format("t = {:.{}f}", t[i], std::max(0, options.label_decimals));
        const cv::Size size = cv::getTextSize(label, font, scale, thickness, nullptr);
        cv::putText(canvas, label,
                    cv::Point(left + (cell - size.width) / 2, margin + label_size.height), font,
                    scale, ink, thickness, cv::LINE_AA);
        int top = margin + label_height;
        for (std::size_t r = 0; r < rows.size(); ++r) {
            const Image& frame = *cells[r][i];
            paste(frame, sheet, left + (cell - frame.width) / 2,
                  top + (row_height[r] - frame.height) / 2, options.background);
            top += row_height[r] + margin;
        }
        left += cell + margin;
    }
    return sheet;
}

Image contact_sheet(const std::vector<Image>& frames, int columns, int cell_height) {
    if (frames.empty())
        fail(ErrorKind::usage, "contact sheet: no frames");
    if (columns < 1 || cell_height < 1)
        fail(ErrorKind::usage, "contact sheet: columns {} and cell height {} must be positive",
             columns, cell_height);
    for (const Image& f : frames)
        if (f.width != frames[0].width || f.height != frames[0].height || f.channels != 3 ||
            f.empty())
            fail(ErrorKind::usage,
                 "contact sheet: frames must be non-empty RGB images of one size");
    constexpr int gap = 4;
    const int cell_width =
        std::max(1, static_cast<int>(std::lround(static_cast<double>(cell_height) *
                                                 frames[0].width / frames[0].height)));
    const int count = static_cast<int>(frames.size());
    const int cols = std::min(columns, count);
    const int rows = (count + cols - 1) / cols;
    Image sheet(gap + cols * (cell_width + gap), gap + rows * (cell_height + gap), 3, 255);
    cv::Mat sheet_mat = io::mat_view(sheet);
    for (int i = 0; i < count; ++i) {
        const int x = gap + (i % cols) * (cell_width + gap),
                  y = gap + (i / cols) * (cell_height + gap);
        cv::Mat cell = sheet_mat(cv::Rect(x, y, cell_width, cell_height));
        cv::resize(io::mat_view(frames[static_cast<std::size_t>(i)]), cell, cell.size(), 0, 0,
                   cv::INTER_AREA);
    }
    return sheet;
}

Image labelled_grid(const std::vector<std::string>& labels, const std::vector<Image>& images,
                    int cell_width, int columns) {
    if (labels.empty() || labels.size() != images.size())
        fail(ErrorKind::usage, "labelled grid: {} labels for {} images", labels.size(),
             images.size());
    if (cell_width < 1 || columns < 1)
        fail(ErrorKind::usage, "labelled grid: cell width {} and columns {} must be positive",
             cell_width, columns);
    check_frames(images, "grid", true);  // an empty image: only the label is drawn
    constexpr int gap = 6;
    const int font = cv::FONT_HERSHEY_SIMPLEX;
    const double scale = std::clamp(cell_width / 700.0, 0.4, 1.0);
    const int thickness = scale > 0.7 ? 2 : 1;
    int baseline = 0;
    const int text_height = cv::getTextSize("Ag", font, scale, thickness, &baseline).height;
    const int label_height = text_height + baseline + gap;

    std::vector<Image> storage(images.size());
    std::vector<const Image*> cells;
    for (std::size_t i = 0; i < images.size(); ++i) {
        const Image& image = images[i];
        if (image.empty()) {
            cells.push_back(&image);
            continue;
        }
        const int height = std::max(
            1, static_cast<int>(std::lround(double(image.height) * cell_width / image.width)));
        cells.push_back(&scaled(image, height, storage[i]));
    }
    const int count = static_cast<int>(cells.size());
    const int cols = std::min(columns, count);
    const int rows = (count + cols - 1) / cols;
    std::vector<int> row_height(static_cast<std::size_t>(rows), 0);
    for (int i = 0; i < count; ++i)
        row_height[static_cast<std::size_t>(i / cols)] =
            std::max(row_height[static_cast<std::size_t>(i / cols)],
                     label_height + cells[static_cast<std::size_t>(i)]->height);
    int height = gap;
    for (int h : row_height)
        height += h + gap;
    Image grid(gap + cols * (cell_width + gap), height, 3, 255);
    cv::Mat canvas = io::mat_view(grid);
    int top = gap;
    for (int r = 0; r < rows; ++r) {
        for (int c = 0; c < cols && r * cols + c < count; ++c) {
            const auto i = static_cast<std::size_t>(r * cols + c);
            const int left = gap + c * (cell_width + gap);
            // The label cut to the cell's width, so that no label runs into its neighbour.
            std::string label = labels[i];
            while (label.size() > 1 &&
                   cv::getTextSize(label, font, scale, thickness, nullptr).width > cell_width)
                label.pop_back();
            cv::putText(canvas, label, cv::Point(left, top + text_height), font, scale,
                        cv::Scalar(40, 40, 40), thickness, cv::LINE_AA);
            if (!cells[i]->empty())
                paste(*cells[i], grid, left + (cell_width - cells[i]->width) / 2,
                      top + label_height, {255, 255, 255});
        }
        top += row_height[static_cast<std::size_t>(r)] + gap;
    }
    return grid;
}

}  // namespace facetween::exporter
