#pragma once
// Face detection and 68-point landmarks with dlib [paper: Implementation Details]:
// dlib's HOG frontal face detector finds the faces, its ibug-68 shape predictor
// (shape_predictor_68_face_landmarks.dat, Debian package libdlib-data) places the points.

#include <filesystem>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "facetween/core/image.hpp"
#include "facetween/core/landmarks.hpp"

namespace facetween::landmarks {

/// Where the 68-point model is looked for: $FACETWEEN_DLIB_MODEL if set, else
/// /usr/share/dlib/shape_predictor_68_face_landmarks.dat.
std::filesystem::path default_predictor_path();

struct DetectOptions {
    /// The detector runs on a copy downscaled to at most this many pixels (boxes are mapped back
    /// to the photo); the 68 points are always placed on the full-resolution photo. 0 = never
    /// downscale.
    long detect_max_pixels = 320'000;
    /// Upsample the detection image this many times (x2 each) before detecting, to find faces
    /// smaller than the detector's 80-pixel window (group photos).
    int upsample = 0;
    /// When nothing is found, retry with one more upsampling, up to this many extra times, as
    /// long as the detection image stays within `retry_max_pixels`.
    int retry_upsample = 2;
    long retry_max_pixels = 4'000'000;
    /// Detections scoring below this are dropped (dlib's default threshold is 0).
    double min_score = 0.0;
};

/// One face found in a photo: its box, points and detector score.
struct DetectedFace {
    FaceLandmarks landmarks;
    double score = 0.0;
};

/// The face a single-face job uses (the largest) and how many faces the photo shows.
struct LargestFace {
    FaceLandmarks landmarks;
    std::size_t faces_found = 0;
};

/// Throws Error(no_face) "no face found in NAME" when `faces_found` is 0: the one place where an
/// empty detection becomes the documented error (exit 4).
void require_face(std::size_t faces_found, const std::string& name);

/// Detects faces and places their landmarks. Loading the 99 MB predictor takes about a second:
/// construct one LandmarkDetector per process and reuse it. detect() is safe to call from several
/// threads at once.
class LandmarkDetector {
public:
    /// Loads the predictor. Throws Error(model) when the file is missing or not a dlib shape
    /// predictor, with a message saying how to get it.
    explicit LandmarkDetector(
        const std::filesystem::path& predictor_path = default_predictor_path());
    /// How the predictor was loaded, for -v: from its compact cache (written beside the user's
    /// other caches the first time the file is read, ${XDG_CACHE_HOME:-~/.cache}/facetween/
    /// predictor, or $FACETWEEN_PREDICTOR_CACHE; "0" turns it off), or from the dlib file.
    const std::string& load_note() const;
    ~LandmarkDetector();
    LandmarkDetector(LandmarkDetector&&) noexcept;
    LandmarkDetector& operator=(LandmarkDetector&&) noexcept;

    /// All faces in `image` (8-bit RGB), largest box first, with their 68 points. Empty when
    /// there is none. Same as detect_boxes() followed by place_landmarks() for each box.
    std::vector<DetectedFace> detect(const Image& image, const DetectOptions& options = {}) const;

    /// The largest face with its 68 points (placed for that face only), and the number of faces
    /// found; Error(no_face) naming `name` (the photo's path, for the message) when there is
    /// none.
    LargestFace detect_largest(const Image& image, const std::string& name,
                               const DetectOptions& options = {}) const;

    /// Face boxes only (full-resolution pixels) with their detector scores, largest first.
    std::vector<std::pair<Rect, double>> detect_boxes(const Image& image,
                                                      const DetectOptions& options = {}) const;

    /// The 68 points for a given face box (full-resolution pixels), without detection.
    FaceLandmarks place_landmarks(const Image& image, const Rect& box) const;

    /// Drops the pages of the predictor's mapped cache from this process's memory (about 65
    /// MB once the landmarks of a photo are placed: each tree's splits and leaves lie on pages
    /// of their own). They stay in the system's page cache, and the next placement maps back
    /// the ones it reads (about 20 ms): for a process that has placed its last landmarks, or
    /// will not for a while. Nothing when the predictor was read from the dlib file.
    void release_pages() const noexcept;

private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

}  // namespace facetween::landmarks
