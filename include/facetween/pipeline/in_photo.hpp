#pragma once
// The photo view: the face at t rendered through one photo's fitted camera, relit with that
// photo's light, into the photo itself (hair, ears, neck and room kept, the surroundings of the
// face warped as its outline moves: morph/in_photo.hpp).

#include <memory>
#include <string>
#include <vector>

#include "facetween/core/camera.hpp"
#include "facetween/core/image.hpp"
#include "facetween/morph/in_photo.hpp"
#include "facetween/pipeline/frame_engine.hpp"
#include "facetween/render/options.hpp"

namespace facetween::pipeline {

struct PairResult;

/// The photo view's options.
struct InPhotoOptions {
    /// Whose photo the frames show: 0 (photo A, whose frame at t = 0 is the photo) or 1 (B, at
    /// t = 1).
    int photo = 0;
    /// The light follows t from the base photo's towards the other's (relit shading); by default
    /// the base photo's light stays.
    bool light_follows = false;
    morph::InPhotoOptions composite;
    /// Throws Error(usage) naming the first field out of range.
    void validate() const;
};

/// "a" / "b" -> 0 / 1; Error(usage) naming the text otherwise.
int parse_photo_choice(const std::string& text);

/// The frames' size of the photo view at `height` pixels (0: the photo's own): the photo's
/// aspect, the width rounded to an even number.
void in_photo_size(const Image& photo, int height, int& width, int& out_height);

/// The photo view of one pair: its own renderer at the photo's aspect, the photo scaled to it,
/// its camera, and the compositor built from the face at the base t. Not copyable.
class InPhotoView {
public:
    /// `engine`: the pair's frame engine (its scene, drawn topology and textures); `render`: the
    /// shading, samples and mipmaps (its size is replaced); `height`: the frames' height (0: the
    /// photo's own); `detail`: the texture detail of the frames it will be given (the base's
    /// render, which the frames' change is measured from, is drawn with it). Throws
    /// Error(usage) for bad options, Error(internal) without OpenGL.
    InPhotoView(const PairResult& pair, const FrameEngine& engine, const InPhotoOptions& options,
                const render::RenderOptions& render, int height,
                TextureDetail detail = TextureDetail::full);
    ~InPhotoView();
    InPhotoView(const InPhotoView&) = delete;
    InPhotoView& operator=(const InPhotoView&) = delete;

    /// The frame of `frame` (the engine's mesh and texture at frame.t) into `out` (RGB,
    /// width() x height()).
    void render(const Frame& frame, Image& out);
    /// The face alone at `frame`, RGBA (alpha its coverage), as it is composited.
    const Image& face(const Frame& frame);

    int width() const noexcept;
    int height() const noexcept;
    /// The base photo at the frames' size, and its camera at that size.
    const Image& photo() const noexcept;
    const PhotoCamera& camera() const noexcept;
    const morph::InPhotoComposite& composite() const noexcept;
    /// Where the skin's vertices of `frame` project (pixels of the frames, and depth).
    void project(const Frame& frame, morph::ProjectedPoints& points) const;

private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

}  // namespace facetween::pipeline
