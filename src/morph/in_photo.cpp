#include "facetween/morph/in_photo.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include <opencv2/imgproc.hpp>

#include "facetween/core/error.hpp"
#include "facetween/io/cv_image.hpp"
#include "facetween/morph/delaunay.hpp"
#include "facetween/morph/texture_morph.hpp"

namespace facetween::morph {

void InPhotoOptions::validate() const {
    if (!(feather >= 0.0f && feather <= 1.0f))
        fail(ErrorKind::usage, "feather {}: expected 0..1", feather);
    if (!(ring > 1.05f && ring <= 10.0f))
        fail(ErrorKind::usage, "ring {}: expected more than 1.05, at most 10", ring);
    if (outline_points < 8 || outline_points > 4096)
        fail(ErrorKind::usage, "outline_points {}: expected 8..4096", outline_points);
    if (!(interior_spacing >= 0.01f && interior_spacing <= 1.0f))
        fail(ErrorKind::usage, "interior_spacing {}: expected 0.01..1", interior_spacing);
    if (!(change_low >= 0.0f && change_high > change_low && change_high <= 255.0f))
        fail(ErrorKind::usage, "change_low {} / change_high {}: expected 0 <= low < high <= 255",
             change_low, change_high);
    if (!(occlusion_threshold > 0.0f))
        fail(ErrorKind::usage, "occlusion_threshold {}: expected more than 0", occlusion_threshold);
}

namespace {

using Vec2 = Eigen::Vector2f;
using Vec3 = Eigen::Vector3f;

void check_face(const Image& photo, const Image& face, const char* what) {
    if (face.channels != 4 || face.width != photo.width || face.height != photo.height)
        fail(ErrorKind::usage, "in-photo frame: {} is {} x {} x {}, expected {} x {} RGBA", what,
             face.width, face.height, face.channels, photo.width, photo.height);
}

/// The face's coverage: 255 where the render's alpha is at least half.
cv::Mat coverage(const Image& face) {
    cv::Mat alpha;
    cv::extractChannel(io::mat_view(face), alpha, 3);
    cv::Mat mask;
    cv::threshold(alpha, mask, 127, 255, cv::THRESH_BINARY);
    return mask;
}

/// The largest outer contour of `mask`.
std::vector<cv::Point> silhouette(const cv::Mat& mask) {
    std::vector<std::vector<cv::Point>> contours;
    cv::findContours(mask.clone(), contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE);
    std::size_t best = contours.size();
    double best_area = 0;
    for (std::size_t i = 0; i < contours.size(); ++i) {
        const double area = cv::contourArea(contours[i]);
        if (best == contours.size() || area > best_area) {
            best = i;
            best_area = area;
        }
    }
    if (best == contours.size() || best_area < 64)
        fail(ErrorKind::usage, "in-photo frame: the face covers {} pixels of the photo (64 needed)",
             cv::countNonZero(mask));
    return contours[best];
}

int nearest(const std::vector<Vec3>& points, const Vec2& p, float& distance) {
    int best = -1;
    float best_d2 = std::numeric_limits<float>::max();
    for (std::size_t i = 0; i < points.size(); ++i) {
        const float d2 = (points[i].head<2>() - p).squaredNorm();
        if (d2 < best_d2) {
            best_d2 = d2;
            best = int(i);
        }
    }
    distance = std::sqrt(best_d2);
    return best;
}

void check_points(const std::vector<Vec3>& points, std::size_t expected) {
    if (points.empty() || (expected && points.size() != expected))
        fail(ErrorKind::usage, "in-photo frame: {} points, expected {}", points.size(),
             expected ? expected : 1);
    for (const Vec3& p : points)
        if (!p.allFinite())
            fail(ErrorKind::usage, "in-photo frame: a point is not finite");
}

/// The per-channel median of `values` (32-bit float x 3) over the pixels of `mask` in each cell
/// of a grid `cell` pixels wide, smoothly interpolated between the cells' centres; cells with
/// too few such pixels take their neighbours' (or the whole mask's median). Robust to anything
/// covering less than half a cell.
cv::Mat coarse_median(const cv::Mat& values, const cv::Mat& mask, float cell) {
    const int columns = std::max(1, int(std::ceil(float(values.cols) / cell)));
    const int rows = std::max(1, int(std::ceil(float(values.rows) / cell)));
    cv::Mat grid(rows, columns, CV_32FC3, cv::Scalar::all(0));
    cv::Mat known(rows, columns, CV_8U, cv::Scalar(0));
    std::vector<float> samples[3], all[3];
    const auto median = [](std::vector<float>& v) {
        std::nth_element(v.begin(), v.begin() + long(v.size() / 2), v.end());
        return v[v.size() / 2];
    };
    for (int gy = 0; gy < rows; ++gy)
        for (int gx = 0; gx < columns; ++gx) {
            for (auto& v : samples)
                v.clear();
            const int y0 = int(float(gy) * cell),
                      y1 = std::min(values.rows, int(float(gy + 1) * cell));
            const int x0 = int(float(gx) * cell),
                      x1 = std::min(values.cols, int(float(gx + 1) * cell));
            for (int y = y0; y < y1; ++y)
                for (int x = x0; x < x1; ++x)
                    if (mask.at<std::uint8_t>(y, x))
                        for (int c = 0; c < 3; ++c)
                            samples[c].push_back(values.at<cv::Vec3f>(y, x)[c]);
            if (samples[0].size() * 4 < std::size_t((y1 - y0) * (x1 - x0)))
                continue;
            for (int c = 0; c < 3; ++c) {
                all[c].insert(all[c].end(), samples[c].begin(), samples[c].end());
                grid.at<cv::Vec3f>(gy, gx)[c] = median(samples[c]);
            }
            known.at<std::uint8_t>(gy, gx) = 1;
        }
    cv::Vec3f overall(0, 0, 0);
    if (!all[0].empty())
        for (int c = 0; c < 3; ++c)
            overall[c] = median(all[c]);
    // Unknown cells: the mean of their known neighbours, grown outwards, else the overall.
    for (int pass = 0; pass < rows + columns && cv::countNonZero(known) < rows * columns; ++pass) {
        cv::Mat next = known.clone();
        for (int gy = 0; gy < rows; ++gy)
            for (int gx = 0; gx < columns; ++gx) {
                if (known.at<std::uint8_t>(gy, gx))
                    continue;
                cv::Vec3f sum(0, 0, 0);
                int count = 0;
                for (int dy = -1; dy <= 1; ++dy)
                    for (int dx = -1; dx <= 1; ++dx) {
                        const int y = gy + dy, x = gx + dx;
                        if (y >= 0 && x >= 0 && y < rows && x < columns &&
                            known.at<std::uint8_t>(y, x)) {
                            sum += grid.at<cv::Vec3f>(y, x);
                            ++count;
                        }
                    }
                if (count) {
                    grid.at<cv::Vec3f>(gy, gx) = sum / float(count);
                    next.at<std::uint8_t>(gy, gx) = 1;
                }
            }
        if (cv::countNonZero(next) == cv::countNonZero(known))
            break;
        known = next;
    }
    for (int gy = 0; gy < rows; ++gy)
        for (int gx = 0; gx < columns; ++gx)
            if (!known.at<std::uint8_t>(gy, gx))
                grid.at<cv::Vec3f>(gy, gx) = overall;
    // Cell centres to pixels: bilinear between them (the grid's edge cells held outwards).
    cv::Mat out;
    cv::resize(grid, out, values.size(), 0, 0, cv::INTER_LINEAR);
    return out;
}

/// floor / ceil of a pixel coordinate as an int, clamped far outside any picture first (a point
/// projected from behind a pinhole can be anywhere).
int floor_px(float v) {
    return int(std::floor(std::clamp(v, -1e7f, 1e7f)));
}
int ceil_px(float v) {
    return int(std::ceil(std::clamp(v, -1e7f, 1e7f)));
}

/// 0 .. 1 with zero slope at both ends.
float smoothstep(float x) {
    x = std::clamp(x, 0.0f, 1.0f);
    return x * x * (3.0f - 2.0f * x);
}

}  // namespace

struct InPhotoComposite::Impl {
    InPhotoOptions options;
    cv::Mat photo;             // RGB, 8-bit (the caller's copy)
    cv::Mat face;              // RGBA, 8-bit: the face at the base
    cv::Mat keep;              // 8-bit: 255 where the photo is kept over the face
    cv::Mat offset;            // 32-bit float x 3: the smooth difference photo - face at the base
    std::vector<int> control;  // indices into the points: the outline's, then the interior's
    std::vector<Vec2> base;    // control, ring, border at the base
    MatrixX3i triangles;       // over base
    std::vector<bool> moving;  // per triangle: has a control corner
    float feather_px = 1.5f;
    float step_px = 1.0f;  // the silhouette's length between two outline points
    float radius = 1.0f;   // of a disc with the face's area at the base
    Image photo_image;
    Image occlusion;

    std::vector<Vec2> placed(const std::vector<Vec3>& points) const {
        std::vector<Vec2> at = base;
        for (std::size_t i = 0; i < control.size(); ++i)
            at[i] = points[std::size_t(control[i])].head<2>();
        return at;
    }

    cv::Rect region(const std::vector<Vec2>& at) const {
        float x0 = std::numeric_limits<float>::max(), y0 = x0, x1 = -x0, y1 = -x0;
        for (Eigen::Index f = 0; f < triangles.rows(); ++f) {
            if (!moving[std::size_t(f)])
                continue;
            for (int k = 0; k < 3; ++k) {
                for (const std::vector<Vec2>* set : {&base, &at}) {
                    const Vec2& p = (*set)[std::size_t(triangles(f, k))];
                    x0 = std::min(x0, p.x());
                    y0 = std::min(y0, p.y());
                    x1 = std::max(x1, p.x());
                    y1 = std::max(y1, p.y());
                }
            }
        }
        if (x0 > x1)
            return {};
        const int left = std::max(0, floor_px(x0) - 1);
        const int top = std::max(0, floor_px(y0) - 1);
        const int right = std::min(photo.cols, ceil_px(x1) + 2);
        const int bottom = std::min(photo.rows, ceil_px(y1) + 2);
        return {left, top, std::max(0, right - left), std::max(0, bottom - top)};
    }

    void choose_outline(const cv::Mat& mask, const std::vector<Vec3>& points, Vec2& centre);
    void choose_interior(const cv::Mat& mask, const std::vector<Vec3>& points);
    void find_occlusion(const cv::Mat& mask);
    void warp_map(const std::vector<Vec2>& at, const cv::Rect& r, cv::Mat& map) const;
    void blend(const cv::Mat& face_t, const cv::Mat& map, cv::Mat& out) const;
};

void InPhotoComposite::Impl::choose_outline(const cv::Mat& mask, const std::vector<Vec3>& points,
                                            Vec2& centre) {
    const std::vector<cv::Point> contour = silhouette(mask);
    const cv::Moments m = cv::moments(contour);
    centre = Vec2(float(m.m10 / m.m00), float(m.m01 / m.m00));
    radius = std::sqrt(float(m.m00) / 3.14159265f);
    feather_px = std::max(1.5f, options.feather * radius);
    // The outline's points: the silhouette every few pixels, each tied to the nearest projected
    // point (the silhouette's vertex) when one is close.
    const std::size_t step =
        std::max<std::size_t>(1, contour.size() / std::size_t(options.outline_points));
    step_px = float(step);
    const float tolerance = 2.0f + 0.03f * radius;
    for (std::size_t k = 0; k < contour.size(); k += step) {
        float distance = 0;
        const int i = nearest(points, Vec2(float(contour[k].x), float(contour[k].y)), distance);
        if (distance <= tolerance && std::find(control.begin(), control.end(), i) == control.end())
            control.push_back(i);
    }
    if (control.size() < 3)
        fail(ErrorKind::usage,
             "in-photo frame: no projected point lies on the face's silhouette (the points and the "
             "render disagree)");
}

void InPhotoComposite::Impl::choose_interior(const cv::Mat& mask, const std::vector<Vec3>& points) {
    // One point per cell of a grid over the face: the nearest to the camera there (the one the
    // photo shows; those behind the nose or inside the mouth are hidden by it), away from the
    // outline so that no triangle is a sliver.
    const float cell = std::max(6.0f, options.interior_spacing * radius);
    cv::Mat distance;
    cv::distanceTransform(mask, distance, cv::DIST_L2, 3);
    const int columns = int(std::ceil(float(mask.cols) / cell));
    const int rows = int(std::ceil(float(mask.rows) / cell));
    std::vector<int> best(std::size_t(columns) * std::size_t(rows), -1);
    for (std::size_t i = 0; i < points.size(); ++i) {
        const Vec3& p = points[i];
        if (!(p.x() > -1.0f && p.y() > -1.0f && p.x() < float(mask.cols) &&
              p.y() < float(mask.rows)))
            continue;
        const int x = int(std::lround(p.x())), y = int(std::lround(p.y()));
        if (x < 0 || y < 0 || x >= mask.cols || y >= mask.rows ||
            distance.at<float>(y, x) < 0.5f * cell)
            continue;
        int& slot = best[std::size_t(int(float(y) / cell)) * std::size_t(columns) +
                         std::size_t(int(float(x) / cell))];
        if (slot < 0 || points[std::size_t(slot)].z() < p.z())
            slot = int(i);
    }
    for (const int i : best)
        if (i >= 0 && std::find(control.begin(), control.end(), i) == control.end())
            control.push_back(i);
}

void InPhotoComposite::Impl::find_occlusion(const cv::Mat& mask) {
    // Where photo and render disagree, inside the silhouette (its antialiased edge left out).
    cv::Mat inner;
    cv::erode(mask, inner, cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(5, 5)));
    cv::Mat face_rgb;
    cv::cvtColor(face, face_rgb, cv::COLOR_RGBA2RGB);
    cv::Mat photo_blur, face_blur;
    cv::GaussianBlur(photo, photo_blur, cv::Size(), 1.5);
    cv::GaussianBlur(face_rgb, face_blur, cv::Size(), 1.5);
    cv::Mat difference;
    cv::subtract(photo_blur, face_blur, difference, cv::noArray(), CV_32FC3);
    // Less the difference of light and exposure (a photo read as linear, a render a little off
    // the photo's light): its robust, coarse part, so that only what is not the face differs.
    difference -= coarse_median(difference, inner, std::max(4.0f, radius / 3.0f));
    std::vector<cv::Mat> channels;
    cv::split(cv::abs(difference), channels);
    cv::Mat largest = cv::max(channels[0], cv::max(channels[1], channels[2]));
    cv::Mat differs;
    cv::threshold(largest, differs, options.occlusion_threshold, 255, cv::THRESH_BINARY);
    differs.convertTo(differs, CV_8U);
    differs &= inner;
    cv::morphologyEx(differs, differs, cv::MORPH_OPEN,
                     cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(3, 3)));
    // Only what reaches the outline is in front of the face: the eyes and the mouth, which may
    // differ inside, are the face's own.
    cv::Mat distance;
    cv::distanceTransform(mask, distance, cv::DIST_L2, 3);
    cv::Mat labels;
    const int count = cv::connectedComponents(differs, labels, 8, CV_32S);
    std::vector<char> reaches(std::size_t(std::max(count, 1)), 0);
    const float band = 2.0f * feather_px + 3.0f;
    for (int y = 0; y < labels.rows; ++y)
        for (int x = 0; x < labels.cols; ++x) {
            const int label = labels.at<int>(y, x);
            if (label > 0 && distance.at<float>(y, x) <= band)
                reaches[std::size_t(label)] = 1;
        }
    keep = cv::Mat::zeros(mask.size(), CV_8U);
    for (int y = 0; y < labels.rows; ++y)
        for (int x = 0; x < labels.cols; ++x)
            if (reaches[std::size_t(labels.at<int>(y, x))] && labels.at<int>(y, x) > 0)
                keep.at<std::uint8_t>(y, x) = 255;
    cv::dilate(keep, keep, cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(5, 5)));
    cv::GaussianBlur(keep, keep, cv::Size(), 1.5);

    // The colour correction: photo - face, averaged broadly (a quarter of the face's radius)
    // over the face where the two agree, so that only the light's and the exposure's difference
    // is corrected, never a detail (the photo's open eyes must not stay on closing lids).
    cv::Mat agree = inner & ~differs;
    cv::Mat weight;
    agree.convertTo(weight, CV_32F, 1.0 / 255);
    cv::Mat kept;
    keep.convertTo(kept, CV_32F, 1.0 / 255);
    weight = weight.mul(1.0f - kept);
    cv::Mat photo_f, face_f;
    photo.convertTo(photo_f, CV_32FC3);
    face_rgb.convertTo(face_f, CV_32FC3);
    cv::Mat weight3;
    cv::merge(std::vector<cv::Mat>{weight, weight, weight}, weight3);
    cv::Mat numerator = (photo_f - face_f).mul(weight3);
    const double sigma = std::max(2.0, 0.25 * double(radius));
    cv::GaussianBlur(numerator, numerator, cv::Size(), sigma);
    cv::GaussianBlur(weight3, weight3, cv::Size(), sigma);
    offset = numerator / cv::max(weight3, 1e-3f);
    // Far from any weight the estimate is noise: fade it towards none.
    cv::Mat confidence = cv::min(weight3 * 4.0f, 1.0f);
    offset = offset.mul(confidence);
}

void InPhotoComposite::Impl::warp_map(const std::vector<Vec2>& at, const cv::Rect& r,
                                      cv::Mat& map) const {
    map.create(r.height, r.width, CV_32FC2);
    // Bands of rows in parallel: each starts as the identity, then every moving triangle at t
    // maps its pixels in the band to where they were at the base.
    cv::parallel_for_(cv::Range(0, r.height), [&](const cv::Range& rows) {
        for (int y = rows.start; y < rows.end; ++y) {
            auto* row = map.ptr<cv::Vec2f>(y);
            for (int x = 0; x < r.width; ++x)
                row[x] = cv::Vec2f(float(r.x + x), float(r.y + y));
        }
        const int band_top = r.y + rows.start, band_bottom = r.y + rows.end - 1;
        for (Eigen::Index f = 0; f < triangles.rows(); ++f) {
            if (!moving[std::size_t(f)])
                continue;
            const Vec2 q[3] = {at[std::size_t(triangles(f, 0))], at[std::size_t(triangles(f, 1))],
                               at[std::size_t(triangles(f, 2))]};
            const int y0 = std::max(band_top, floor_px(std::min({q[0].y(), q[1].y(), q[2].y()})));
            const int y1 = std::min(band_bottom, ceil_px(std::max({q[0].y(), q[1].y(), q[2].y()})));
            if (y0 > y1)
                continue;
            const Vec2 e1 = q[1] - q[0], e2 = q[2] - q[0];
            const float det = e1.x() * e2.y() - e1.y() * e2.x();
            if (std::abs(det) < 1e-6f)
                continue;
            const float inverse = 1.0f / det;
            const Vec2 p[3] = {base[std::size_t(triangles(f, 0))],
                               base[std::size_t(triangles(f, 1))],
                               base[std::size_t(triangles(f, 2))]};
            const int x0 = std::max(r.x, floor_px(std::min({q[0].x(), q[1].x(), q[2].x()})));
            const int x1 =
                std::min(r.x + r.width - 1, ceil_px(std::max({q[0].x(), q[1].x(), q[2].x()})));
            const float tolerance = -1e-4f;
            for (int y = y0; y <= y1; ++y) {
                auto* row = map.ptr<cv::Vec2f>(y - r.y);
                for (int x = x0; x <= x1; ++x) {
                    const Vec2 d = Vec2(float(x), float(y)) - q[0];
                    const float b1 = (d.x() * e2.y() - d.y() * e2.x()) * inverse;
                    const float b2 = (e1.x() * d.y() - e1.y() * d.x()) * inverse;
                    const float b0 = 1.0f - b1 - b2;
                    if (b0 < tolerance || b1 < tolerance || b2 < tolerance)
                        continue;
                    const Vec2 s = b0 * p[0] + b1 * p[1] + b2 * p[2];
                    row[x - r.x] = cv::Vec2f(s.x(), s.y());
                }
            }
        }
    });
}

void InPhotoComposite::Impl::blend(const cv::Mat& face_t, const cv::Mat& map, cv::Mat& out) const {
    // What the photo, the face at the base, the occlusions and the colour correction hold at
    // each pixel of the frame (the photo's warp is already in `out`).
    cv::Mat face_base, kept, shift;
    cv::remap(face, face_base, map, cv::noArray(), cv::INTER_LINEAR, cv::BORDER_CONSTANT);
    cv::remap(keep, kept, map, cv::noArray(), cv::INTER_LINEAR, cv::BORDER_CONSTANT);
    cv::remap(offset, shift, map, cv::noArray(), cv::INTER_LINEAR, cv::BORDER_CONSTANT);
    cv::Mat mask;
    cv::extractChannel(face_t, mask, 3);
    cv::threshold(mask, mask, 127, 255, cv::THRESH_BINARY);
    cv::Mat distance;
    cv::distanceTransform(mask, distance, cv::DIST_L2, 3);
    // How much the face's look changed from the base at each pixel (teeth showing, lids
    // closing), slightly blurred: where it changed little the photo carries the change (its own
    // detail), where it changed much the render is drawn.
    cv::Mat change(out.rows, out.cols, CV_32F);
    for (int y = 0; y < out.rows; ++y) {
        const cv::Vec4b* f = face_t.ptr<cv::Vec4b>(y);
        const cv::Vec4b* b = face_base.ptr<cv::Vec4b>(y);
        float* c = change.ptr<float>(y);
        for (int x = 0; x < out.cols; ++x) {
            float largest = b[x][3] < 128 ? 255.0f : 0.0f;
            for (int k = 0; k < 3; ++k)
                largest = std::max(largest, std::abs(float(f[x][k]) - float(b[x][k])));
            c[x] = largest;
        }
    }
    cv::GaussianBlur(change, change, cv::Size(), std::max(1.0, 0.01 * double(radius)));
    const float low = options.change_low, high = options.change_high;
    const float inverse_feather = 1.0f / feather_px;
    cv::parallel_for_(cv::Range(0, out.rows), [&](const cv::Range& rows) {
        for (int y = rows.start; y < rows.end; ++y) {
            const float* d = distance.ptr<float>(y);
            const float* c = change.ptr<float>(y);
            const std::uint8_t* k = kept.ptr<std::uint8_t>(y);
            const cv::Vec3f* o = shift.ptr<cv::Vec3f>(y);
            const cv::Vec4b* f = face_t.ptr<cv::Vec4b>(y);
            const cv::Vec4b* b = face_base.ptr<cv::Vec4b>(y);
            cv::Vec3b* px = out.ptr<cv::Vec3b>(y);
            for (int x = 0; x < out.cols; ++x) {
                if (d[x] <= 0.0f)
                    continue;
                const float matte =
                    smoothstep(d[x] * inverse_feather) * (1.0f - float(k[x]) / 255.0f);
                const float drawn = smoothstep((c[x] - low) / (high - low));
                for (int ch = 0; ch < 3; ++ch) {
                    const float photo_value = float(px[x][ch]);
                    const float carried = photo_value + float(f[x][ch]) - float(b[x][ch]);
                    const float rendered = float(f[x][ch]) + o[x][ch];
                    const float face_value =
                        std::clamp(carried + drawn * (rendered - carried), 0.0f, 255.0f);
                    px[x][ch] = static_cast<std::uint8_t>(
                        photo_value + matte * (face_value - photo_value) + 0.5f);
                }
            }
        }
    });
}

InPhotoComposite::InPhotoComposite(const Image& photo, const Image& face,
                                   const std::vector<Vec3>& points, const InPhotoOptions& options)
    : impl_(std::make_unique<Impl>()) {
    options.validate();
    if (photo.empty() || photo.channels != 3)
        fail(ErrorKind::usage, "in-photo frame: the photo must be RGB and not empty");
    check_face(photo, face, "the face at the base");
    check_points(points, 0);
    Impl& s = *impl_;
    s.options = options;
    s.photo_image = photo;
    s.photo = io::mat_view(s.photo_image);
    s.face = io::mat_view(face).clone();

    const cv::Mat mask = coverage(face);
    Vec2 centre;
    s.choose_outline(mask, points, centre);
    const std::size_t outline_count = s.control.size();
    s.choose_interior(mask, points);
    s.find_occlusion(mask);
    s.occlusion = io::image_from_mat(s.keep);

    // The ring: the outline pushed out from the centre, fixed; the image border, fixed.
    const float w = float(photo.width - 1), h = float(photo.height - 1);
    for (const int i : s.control)
        s.base.push_back(points[std::size_t(i)].head<2>());
    std::vector<Vec2> fixed = border_points(photo.width, photo.height, 1);
    for (std::size_t i = 0; i < outline_count; ++i) {
        Vec2 q = centre + s.options.ring * (s.base[i] - centre);
        q = Vec2(std::clamp(q.x(), 0.0f, w), std::clamp(q.y(), 0.0f, h));
        const bool crowded = std::any_of(fixed.begin(), fixed.end(), [&](const Vec2& f) {
            return (f - q).norm() < std::max(2.0f, 0.5f * s.options.ring * s.step_px);
        });
        if (!crowded)
            fixed.push_back(q);
    }
    s.base.insert(s.base.end(), fixed.begin(), fixed.end());
    s.triangles = delaunay_triangulation(s.base);
    s.moving.resize(std::size_t(s.triangles.rows()));
    const int n = int(s.control.size());
    for (Eigen::Index f = 0; f < s.triangles.rows(); ++f)
        s.moving[std::size_t(f)] = (s.triangles.row(f).array() < n).any();
}

InPhotoComposite::~InPhotoComposite() = default;
InPhotoComposite::InPhotoComposite(InPhotoComposite&&) noexcept = default;
InPhotoComposite& InPhotoComposite::operator=(InPhotoComposite&&) noexcept = default;

const std::vector<int>& InPhotoComposite::control() const noexcept {
    return impl_->control;
}
const Image& InPhotoComposite::occlusion() const noexcept {
    return impl_->occlusion;
}

Rect InPhotoComposite::changed_region(const std::vector<Vec3>& points) const {
    check_points(points, 0);
    const cv::Rect r = impl_->region(impl_->placed(points));
    return {float(r.x), float(r.y), float(r.width), float(r.height)};
}

void InPhotoComposite::frame(const Image& face, const std::vector<Vec3>& points, Image& out) const {
    const Impl& s = *impl_;
    check_face(s.photo_image, face, "the face at t");
    const std::size_t needed =
        std::size_t(*std::max_element(s.control.begin(), s.control.end())) + 1;
    if (points.size() < needed)
        fail(ErrorKind::usage, "in-photo frame: {} points, at least {} expected", points.size(),
             needed);
    check_points(points, 0);
    if (out.width != s.photo.cols || out.height != s.photo.rows || out.channels != 3 ||
        out.pixels.size() != s.photo_image.pixels.size())
        out = Image(s.photo.cols, s.photo.rows, 3);
    std::copy(s.photo_image.pixels.begin(), s.photo_image.pixels.end(), out.pixels.begin());

    const std::vector<Vec2> at = s.placed(points);
    const cv::Rect r = s.region(at);
    if (r.width <= 0 || r.height <= 0)
        return;
    cv::Mat map;
    s.warp_map(at, r, map);
    cv::Mat region = io::mat_view(out)(r);
    cv::remap(s.photo, region, map, cv::noArray(), cv::INTER_LINEAR, cv::BORDER_REPLICATE);
    // The face itself lies within its points' box (a few pixels more for the render's edge).
    float x0 = float(out.width), y0 = float(out.height), x1 = 0, y1 = 0;
    for (const Vec3& p : points) {
        x0 = std::min(x0, p.x());
        y0 = std::min(y0, p.y());
        x1 = std::max(x1, p.x());
        y1 = std::max(y1, p.y());
    }
    const cv::Rect face_rect = cv::Rect(cv::Point(floor_px(x0) - 3, floor_px(y0) - 3),
                                        cv::Point(ceil_px(x1) + 4, ceil_px(y1) + 4)) &
                               r;
    if (face_rect.empty())
        return;
    const cv::Rect inside(face_rect.tl() - r.tl(), face_rect.size());
    cv::Mat face_region = region(inside);
    s.blend(io::mat_view(face)(face_rect), map(inside), face_region);
}

}  // namespace facetween::morph
