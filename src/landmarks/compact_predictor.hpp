#pragma once
// dlib's 68-point shape predictor held in our own object, so that it can be used straight from
// a compact binary cache, memory-mapped, instead of dlib's own format (about a second: every
// float of the 99 MB file is decoded from a variable-length mantissa and exponent). The trees'
// splits and leaf values stay in the cache's bytes (a detection touches the one leaf per tree
// it reaches: about 4 of the 65 MB); the initial shape, the anchors and the deltas are dlib's
// types. Placing the points calls dlib's own functions (impl::extract_feature_pixel_values,
// impl::unnormalizing_tform) and walks each tree as dlib's regression_tree does, adding the
// leaves in dlib's order, so the points are bit for bit dlib's. Private to the landmarks module.

#include <cstdint>
#include <cstring>
#include <filesystem>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include <dlib/image_processing/frontal_face_detector.h>
#include <dlib/image_processing/shape_predictor.h>

#include "facetween/io/files.hpp"

namespace facetween::landmarks::detail {

class CompactPredictor {
public:
    /// The predictor whose payload (the cache's format, after its header) is `payload`, which
    /// `storage` keeps alive (a mapped file, a buffer); nullptr when the payload is not a
    /// consistent predictor (counts that overrun it, a leaf count that is not the splits' + 1, a
    /// split or anchor that reads a feature or part that does not exist).
    static std::unique_ptr<CompactPredictor> parse(std::shared_ptr<const void> storage,
                                                   std::span<const std::uint8_t> payload);

    /// The same, the payload inside the mapped `file`: release_pages() can then drop it.
    static std::unique_ptr<CompactPredictor> parse(std::shared_ptr<const io::MappedFile> file,
                                                   std::span<const std::uint8_t> payload);

    /// Drops the mapped payload's pages from the process's memory (io::MappedFile::
    /// release_pages); nothing for a payload in a buffer.
    void release_pages() const noexcept {
        if (mapped_)
            mapped_->release_pages();
    }

    unsigned long num_parts() const {
        return static_cast<unsigned long>(initial_shape_.size() / 2);
    }

    /// The points in `rect` of `image` (a dlib generic image), as dlib::shape_predictor places
    /// them.
    template <typename ImageType>
    dlib::full_object_detection operator()(const ImageType& image,
                                           const dlib::rectangle& rect) const {
        dlib::matrix<float, 0, 1> shape = initial_shape_;
        std::vector<float> features;
        for (std::size_t level = 0; level < forests_.size(); ++level) {
            dlib::impl::extract_feature_pixel_values(image, rect, shape, initial_shape_,
                                                     anchor_idx_[level], deltas_[level], features);
            for (const Tree& tree : forests_[level])
                add_leaf(tree, features, shape);
        }
        const dlib::point_transform_affine to_image = dlib::impl::unnormalizing_tform(rect);
        std::vector<dlib::point> parts(num_parts());
        for (unsigned long i = 0; i < parts.size(); ++i)
            parts[i] = to_image(dlib::impl::location(shape, i));
        return dlib::full_object_detection(rect, parts);
    }

private:
    /// One tree in the payload: `split_count` splits of 12 bytes (idx1, idx2 as 32-bit
    /// integers, thresh as a float) at `splits`, then split_count + 1 leaves of the shape's
    /// size in floats at `leaves`.
    struct Tree {
        const std::uint8_t* splits;
        std::uint32_t split_count;
        const std::uint8_t* leaves;
    };

    /// dlib's regression_tree::operator(): the leaf the features reach, added to `shape`.
    static void add_leaf(const Tree& tree, const std::vector<float>& features,
                         dlib::matrix<float, 0, 1>& shape) {
        std::uint32_t i = 0;
        while (i < tree.split_count) {
            const std::uint8_t* split = tree.splits + 12 * std::size_t(i);
            std::uint32_t idx1, idx2;
            float thresh;
            std::memcpy(&idx1, split, 4);
            std::memcpy(&idx2, split + 4, 4);
            std::memcpy(&thresh, split + 8, 4);
            i = features[idx1] - features[idx2] > thresh ? 2 * i + 1 : 2 * i + 2;
        }
        const long dims = shape.size();
        const std::uint8_t* leaf = tree.leaves + 4 * std::size_t(dims) * (i - tree.split_count);
        float* out = &shape(0);
        for (long k = 0; k < dims; ++k) {
            float v;
            std::memcpy(&v, leaf + 4 * k, 4);
            out[k] += v;
        }
    }

    std::shared_ptr<const void> storage_;
    std::shared_ptr<const io::MappedFile> mapped_;  // storage_, when it is a mapped file
    dlib::matrix<float, 0, 1> initial_shape_;
    std::vector<std::vector<Tree>> forests_;
    std::vector<std::vector<unsigned long>> anchor_idx_;
    std::vector<std::vector<dlib::vector<float, 2>>> deltas_;
};

/// Where the compact copy of `source` is kept: $FACETWEEN_PREDICTOR_CACHE if set (a folder; "0"
/// turns the cache off: empty path), else ${XDG_CACHE_HOME:-~/.cache}/facetween/predictor; the
/// file name holds a hash of the source's absolute path.
std::filesystem::path cache_path(const std::filesystem::path& source);

/// How load_predictor() got the predictor, for -v.
struct LoadNote {
    std::string how;  ///< e.g. "from the cache /root/.cache/facetween/predictor/..."
};

/// The predictor of dlib file `source`: from its compact cache, mapped, when that exists, belongs
/// to this source (its size, modification time and inode) and is intact (a hash over its
/// contents); otherwise read with dlib's deserializer (Error(model) when that fails) and the
/// cache written (atomically; a cache that cannot be written is only a slower next start).
/// `note` says which.
std::unique_ptr<CompactPredictor> load_predictor(const std::filesystem::path& source,
                                                 LoadNote* note = nullptr);

/// dlib's HOG face detector. dlib builds it from a compressed text in its library (0.4 s of
/// entropy decoding at every start); the decoded detector is kept in the same cache folder as
/// the predictor (a file per dlib version, with a hash over its contents) and read from there
/// in milliseconds. Without a usable cache it is built the slow way and the cache written.
dlib::frontal_face_detector load_face_detector();

}  // namespace facetween::landmarks::detail
