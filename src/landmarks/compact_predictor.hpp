#pragma once
// dlib's 68-point shape predictor held in our own object, so that it can be read from a compact
// binary cache in tens of milliseconds instead of dlib's own format (about a second: every float
// of the 99 MB file is decoded from a variable-length mantissa and exponent). The trees, the
// leaf values, the anchors and the deltas are dlib's own types and values, and placing the
// points calls dlib's own functions (impl::extract_feature_pixel_values, the trees'
// operator(), impl::unnormalizing_tform) in dlib's order, so the points are bit for bit dlib's.
// Private to the landmarks module.

#include <filesystem>
#include <string>
#include <vector>

#include <dlib/image_processing/frontal_face_detector.h>
#include <dlib/image_processing/shape_predictor.h>

namespace facetween::landmarks::detail {

struct CompactPredictor {
    dlib::matrix<float, 0, 1> initial_shape;
    std::vector<std::vector<dlib::impl::regression_tree>> forests;
    std::vector<std::vector<unsigned long>> anchor_idx;
    std::vector<std::vector<dlib::vector<float, 2>>> deltas;

    unsigned long num_parts() const { return static_cast<unsigned long>(initial_shape.size() / 2); }

    /// The points in `rect` of `image` (a dlib generic image), as dlib::shape_predictor places
    /// them.
    template <typename ImageType>
    dlib::full_object_detection operator()(const ImageType& image,
                                           const dlib::rectangle& rect) const {
        dlib::matrix<float, 0, 1> shape = initial_shape;
        std::vector<float> features;
        for (std::size_t level = 0; level < forests.size(); ++level) {
            dlib::impl::extract_feature_pixel_values(image, rect, shape, initial_shape,
                                                     anchor_idx[level], deltas[level], features);
            unsigned long leaf = 0;
            for (const dlib::impl::regression_tree& tree : forests[level])
                shape += tree(features, leaf);
        }
        const dlib::point_transform_affine to_image = dlib::impl::unnormalizing_tform(rect);
        std::vector<dlib::point> parts(num_parts());
        for (unsigned long i = 0; i < parts.size(); ++i)
            parts[i] = to_image(dlib::impl::location(shape, i));
        return dlib::full_object_detection(rect, parts);
    }
};

/// Where the compact copy of `source` is kept: $FACETWEEN_PREDICTOR_CACHE if set (a folder; "0"
/// turns the cache off: empty path), else ${XDG_CACHE_HOME:-~/.cache}/facetween/predictor; the
/// file name holds a hash of the source's absolute path.
std::filesystem::path cache_path(const std::filesystem::path& source);

/// How load_predictor() got the predictor, for -v.
struct LoadNote {
    std::string how;  ///< e.g. "from the cache /root/.cache/facetween/predictor/..."
};

/// The predictor of dlib file `source`: from its compact cache when that exists, belongs to this
/// source (its size, modification time and inode) and is intact (a hash over its contents);
/// otherwise read with dlib's deserializer (Error(model) when that fails) and the cache written
/// (atomically; a cache that cannot be written is only a slower next start). `note` says which.
CompactPredictor load_predictor(const std::filesystem::path& source, LoadNote* note = nullptr);

/// The same, always through dlib's deserializer (no cache read or written): the reference the
/// tests compare the cache with.
CompactPredictor read_dlib_predictor(const std::filesystem::path& source);

/// dlib's HOG face detector. dlib builds it from a compressed text in its library (0.4 s of
/// entropy decoding at every start); the decoded detector is kept in the same cache folder as
/// the predictor (a file per dlib version, with a hash over its contents) and read from there
/// in milliseconds. Without a usable cache it is built the slow way and the cache written.
dlib::frontal_face_detector load_face_detector();

}  // namespace facetween::landmarks::detail
