#pragma once
// The contact sheets: of a morph, the in-between faces side by side, as in the paper's result
// figures (Results: 11 models, t = 0 to 1 by 0.1, a front row and a side row); of any frames, a
// plain grid (the 2D photo morph's sheet).

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "facetween/core/image.hpp"

namespace facetween::exporter {

struct SheetOptions {
    /// cv::putText font scale of the "t = 0.3" labels; 0 picks one from the column width
    /// (about a quarter of the column for the label).
    double label_scale = 0.0;
    /// Pixels around the sheet and between cells.
    int margin = 8;
    /// RGB of the background (also under transparent pixels of RGBA frames) and of the labels.
    std::array<std::uint8_t, 3> background = {255, 255, 255};
    std::array<std::uint8_t, 3> label_colour = {40, 40, 40};
    /// Digits after the decimal point in the labels.
    int label_decimals = 1;
    /// When > 0, every frame is scaled (area averaging, aspect kept) to this height first: a
    /// sheet of 11 x 2 frames at 512 x 512 is 5728 x 1117 pixels and costs about as much to
    /// write as the whole GIF; at 256 it is a quarter of that.
    int cell_height = 0;
};

/// Lays out one column per t: a "t = 0.3" label on top and below it one frame of each row (the
/// views: front, side, the photo). Each column is as wide as its widest frame, each row as high
/// as its highest; frames smaller than their cell are centred in it. Frames may be grey, RGB or
/// RGBA (alpha composited over the background); the sheet is RGB.
/// Throws Error(internal) when t or rows is empty, a row does not hold t.size() frames, or a
/// frame is empty or has 2 or more than 4 channels.
Image make_sheet(const std::vector<std::vector<Image>>& rows, const std::vector<float>& t,
                 const SheetOptions& options = {});

/// A plain contact sheet: `frames` (all the same size, RGB) scaled to `cell_height` pixels high
/// (aspect kept, area averaging), laid out left to right in rows of `columns`, on a white
/// background with a 4-pixel gap; no labels. Throws Error(usage) when frames is empty, sizes
/// differ, or columns / cell_height < 1.
Image contact_sheet(const std::vector<Image>& frames, int columns, int cell_height);

/// A labelled grid: cell i is `labels[i]` over `images[i]` scaled to `cell_width` pixels wide
/// (aspect kept, area averaging; an empty image leaves only the label), in rows of `columns`,
/// each row as high as its highest cell, on a white background with a 6-pixel gap. Images may be
/// grey, RGB or RGBA; the grid is RGB. Throws Error(usage) when there are no cells, the two lists
/// differ in length, or cell_width / columns < 1.
Image labelled_grid(const std::vector<std::string>& labels, const std::vector<Image>& images,
                    int cell_width, int columns);

}  // namespace facetween::exporter
