#include "facetween/pipeline/in_photo.hpp"

#include <algorithm>
#include <cmath>
#include <optional>
#include <string>

#include <opencv2/imgproc.hpp>

#include "facetween/core/error.hpp"
#include "facetween/io/cv_image.hpp"
#include "facetween/pipeline/frame_engine.hpp"
#include "facetween/pipeline/prepare.hpp"
#include "facetween/render/renderer.hpp"

namespace facetween::pipeline {

void InPhotoOptions::validate() const {
    if (photo != 0 && photo != 1)
        fail(ErrorKind::usage, "in_photo.photo {}: expected 0 (A) or 1 (B)", photo);
    composite.validate();
}

int parse_photo_choice(const std::string& text) {
    if (text == "a" || text == "A")
        return 0;
    if (text == "b" || text == "B")
        return 1;
    fail(ErrorKind::usage, "'{}' is not a photo: expected a or b", text);
}

void in_photo_size(const Image& photo, int height, int& width, int& out_height) {
    if (photo.empty())
        fail(ErrorKind::usage, "photo view: the photo is empty");
    out_height = height > 0 ? height : photo.height;
    const double aspect = double(photo.width) / double(photo.height);
    width = std::max(2, 2 * int(std::lround(0.5 * aspect * out_height)));
}

namespace {

render::RenderOptions view_render_options(render::RenderOptions r, const cv::Rect& box) {
    r.width = box.width;
    r.height = box.height;
    r.transparent = true;
    return r;
}

/// The box the face can cover in a width x height picture through `camera`: the projections of
/// both end meshes (every frame's vertices lie between them), with a margin for what lies
/// between, in whole pixels inside the picture.
cv::Rect face_box(const io::Scene& scene, const PhotoCamera& camera, int width, int height) {
    float x0 = float(width), y0 = float(height), x1 = 0, y1 = 0;
    for (const MatrixX3f* mesh : {&scene.a, &scene.b})
        for (Eigen::Index i = 0; i < mesh->rows(); ++i) {
            const Eigen::Vector3f p = camera.project(mesh->row(i).transpose());
            x0 = std::min(x0, p.x());
            y0 = std::min(y0, p.y());
            x1 = std::max(x1, p.x());
            y1 = std::max(y1, p.y());
        }
    // Far outside the picture (a vertex behind a pinhole) is the picture's edge.
    x0 = std::clamp(x0, 0.0f, float(width));
    y0 = std::clamp(y0, 0.0f, float(height));
    x1 = std::clamp(x1, 0.0f, float(width));
    y1 = std::clamp(y1, 0.0f, float(height));
    const float margin = 4.0f + 0.05f * std::max(x1 - x0, y1 - y0);
    const int left = std::clamp(int(std::floor(x0 - margin)), 0, width - 1);
    const int top = std::clamp(int(std::floor(y0 - margin)), 0, height - 1);
    const int right = std::clamp(int(std::ceil(x1 + margin)) + 1, left + 1, width);
    const int bottom = std::clamp(int(std::ceil(y1 + margin)) + 1, top + 1, height);
    return {left, top, right - left, bottom - top};
}

/// The camera of the box's pixels.
PhotoCamera shifted(PhotoCamera camera, const cv::Rect& box) {
    const Eigen::Vector2f origin(float(box.x), float(box.y));
    camera.translation -= origin;
    camera.principal_point -= origin;
    return camera;
}

}  // namespace

struct InPhotoView::Impl {
    const FrameEngine& engine;
    InPhotoOptions options;
    Image photo;
    PhotoCamera camera;      // of the photo at the frames' size
    cv::Rect box;            // what the renderer draws: the face's box in the frames
    PhotoCamera box_camera;  // of the box's pixels
    Eigen::Index skin = 0;   // the skin's rows (the parts follow them)
    render::Renderer renderer;
    std::optional<morph::InPhotoComposite> composite;
    Image drawn;  // the box, RGBA
    Image face;   // the frames' size, RGBA: the box pasted, clear elsewhere
    morph::ProjectedPoints points;

    Impl(const FrameEngine& e, const InPhotoOptions& o, Image p, const PhotoCamera& c,
         const cv::Rect& b, const render::RenderOptions& r)
        : engine(e),
          options(o),
          photo(std::move(p)),
          camera(c),
          box(b),
          box_camera(shifted(c, b)),
          renderer(view_render_options(r, b)),
          face(photo.width, photo.height, 4, 0) {}
};

InPhotoView::InPhotoView(const PairResult& pair, const FrameEngine& engine,
                         const InPhotoOptions& options, const render::RenderOptions& render,
                         int height, TextureDetail detail) {
    options.validate();
    const PhotoResult& base = pair.photos[std::size_t(options.photo)];
    int width = 0, h = 0;
    in_photo_size(base.photo, height, width, h);
    Image photo = base.photo;
    if (width != photo.width || h != photo.height) {
        photo = Image(width, h, 3);
        cv::Mat target = io::mat_view(photo);
        cv::resize(io::mat_view(base.photo), target, target.size(), 0, 0, cv::INTER_AREA);
    }
    const PhotoCamera camera = base.fit.camera.resized(float(h) / float(base.photo.height));
    const io::Scene& scene = engine.scene();
    impl_ = std::make_unique<Impl>(engine, options, std::move(photo), camera,
                                   face_box(scene, camera, width, h), render);
    Impl& s = *impl_;
    engine.set_topology(s.renderer);
    s.skin = scene.a.rows();
    for (const io::ScenePart& part : scene.parts)
        s.skin = std::min(s.skin, part.first_vertex);

    Frame at_base;
    engine.frame(float(options.photo), at_base, detail);
    this->face(at_base);
    project(at_base, s.points);
    s.composite.emplace(s.photo, s.face, s.points, options.composite);
}

InPhotoView::~InPhotoView() = default;

const Image& InPhotoView::face(const Frame& frame) {
    Impl& s = *impl_;
    const float mix = s.options.light_follows ? frame.t : float(s.options.photo);
    s.engine.render(s.renderer, frame, s.box_camera, mix, s.drawn);
    cv::Mat target = io::mat_view(s.face)(s.box);
    io::mat_view(s.drawn).copyTo(target);
    return s.face;
}

void InPhotoView::project(const Frame& frame, morph::ProjectedPoints& points) const {
    const Impl& s = *impl_;
    const Eigen::Index n = std::min(s.skin, frame.vertices.rows());
    points.resize(std::size_t(n));
    for (Eigen::Index i = 0; i < n; ++i)
        points[std::size_t(i)] = s.camera.project(frame.vertices.row(i).transpose());
}

void InPhotoView::render(const Frame& frame, Image& out) {
    Impl& s = *impl_;
    face(frame);
    project(frame, s.points);
    s.composite->frame(s.face, s.points, out);
}

int InPhotoView::width() const noexcept {
    return impl_->photo.width;
}
int InPhotoView::height() const noexcept {
    return impl_->photo.height;
}
const Image& InPhotoView::photo() const noexcept {
    return impl_->photo;
}
const PhotoCamera& InPhotoView::camera() const noexcept {
    return impl_->camera;
}
const morph::InPhotoComposite& InPhotoView::composite() const noexcept {
    return *impl_->composite;
}

}  // namespace facetween::pipeline
