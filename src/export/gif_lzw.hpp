#pragma once
// GIF's variable-length LZW (GIF89a, appendix F), private to the export module: the one
// compressor of exporter::GifWriter's frames.

#include <array>
#include <cstddef>
#include <cstdint>
#include <vector>

namespace facetween::exporter::detail {

/// The image data of one GIF image, made from its colour indices as they come (row after row,
/// every index below 1 << min_code_size): the code stream (clear code first, end of
/// information last, codes of min_code_size + 1 .. 12 bits packed least significant bit
/// first, the table cleared when it is full, as giflib does) cut into sub-blocks of at most
/// 255 bytes, each after its length byte, and the empty block that ends them. The LZW minimum
/// code size byte that goes before the data in the file is not included.
///
/// Greedy longest match: the first string that extends a code is found by the code alone, the
/// others through a hash table. Runs of one index (a GIF frame's
/// transparent background) take one step per code instead of one per pixel: the codes of the
/// run's strings (i, ii, iii, ...) are kept in order of length, so a run is matched by
/// arithmetic on their count.
class LzwEncoder {
public:
    /// `min_code_size` 2..8.
    explicit LzwEncoder(int min_code_size);
    /// The next `count` indices.
    void put(const std::uint8_t* indices, std::size_t count);
    /// `count` copies of `index`.
    void put_run(std::uint8_t index, std::size_t count);
    /// Ends the stream and appends the sub-blocks to `out`; the encoder is done after that.
    void finish(std::vector<std::uint8_t>& out);

    /// What a call works on (in gif_lzw.cpp): the encoder's state, copied in and out.
    struct State {
        std::uint32_t clear_code;
        int min_code_size;
        int code_bits;
        std::uint32_t next_code;
        bool started = false;
        std::uint32_t prefix = 0;  // the code of the string matched so far
        // When that string is a run of one index: the index (run_length long); else no_run.
        static constexpr std::uint32_t no_run = 0x100;
        std::uint32_t run_key = no_run;
        std::size_t run_length = 0;
        std::uint64_t bit_buffer = 0;
        int bit_count = 0;
    };

private:
    template <typename Body>
    void run(Body&& body);

    State state_;
    // For each index i, the codes of i^2, i^3, ... in the table.
    std::array<std::vector<std::uint16_t>, 256> runs_;
    // Per code, the first string that extends it: flag bits, the index (8 bits) and the code
    // (12 bits); 0 for none.
    std::vector<std::uint32_t> nodes_;
    // The others: (prefix code << 8 | index) << 12 | code, all ones for an empty slot (the key
    // 0xFFFFF, prefix 4095, never occurs).
    std::vector<std::uint32_t> slots_;
    std::vector<std::uint8_t> bytes_;  // the packed codes
    std::size_t size_ = 0;             // bytes of bytes_ written
};

}  // namespace facetween::exporter::detail
