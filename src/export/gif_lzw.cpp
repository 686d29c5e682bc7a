#include "gif_lzw.hpp"

#include <algorithm>
#include <bit>
#include <cstring>

namespace facetween::exporter::detail {

namespace {

constexpr int max_bits = 12;
constexpr std::uint32_t no_run = LzwEncoder::State::no_run;
/// The code at which the table is cleared (giflib's LZ_MAX_CODE): codes stay below 4095.
constexpr std::uint32_t last_code = 4095;
constexpr std::uint32_t empty_slot = 0xFFFFFFFFu;
// The strings after a code's first: 8192 slots for at most 3837.
constexpr int table_bits = 13;
constexpr std::uint32_t table_mask = (1u << table_bits) - 1;
// A code's first string in the node table: this flag (bit 20), the last index (bits 12..19)
// and the code (bits 0..11); whether there are more in the hash table. 0: none.
constexpr std::uint32_t first_child = 1u << 20, more_children = 1u << 30;

/// How many of indices[0, count) equal `index`, from the start.
std::size_t run_length(const std::uint8_t* indices, std::size_t count, std::uint8_t index) {
    std::size_t n = 0;
    if constexpr (std::endian::native == std::endian::little) {
        const std::uint64_t pattern = 0x0101010101010101ull * index;
        for (; n + 8 <= count; n += 8) {
            std::uint64_t word;
            std::memcpy(&word, indices + n, 8);
            if (const std::uint64_t diff = word ^ pattern; diff != 0)
                return n + static_cast<std::size_t>(std::countr_zero(diff) / 8);
        }
    }
    while (n < count && indices[n] == index)
        ++n;
    return n;
}

/// One call's encoding: the state in locals (so that the compiler keeps it in registers while
/// bytes are written), the table and the output buffer.
struct Coder {
    LzwEncoder::State s;
    std::uint32_t* nodes;
    std::uint32_t* slots;
    std::array<std::vector<std::uint16_t>, 256>& runs;
    std::vector<std::uint8_t>& bytes;
    std::uint8_t* out;
    std::uint8_t* end;

    /// Doubles the output buffer; returns where `out` is in it now.
    [[gnu::noinline]] static std::uint8_t* grow(std::vector<std::uint8_t>& bytes,
                                                const std::uint8_t* out) {
        const auto size = static_cast<std::size_t>(out - bytes.data());
        bytes.resize(2 * bytes.size());
        return bytes.data() + size;
    }
    void make_room() {
        if (end - out < 8) {
            out = grow(bytes, out);
            end = bytes.data() + bytes.size();
        }
    }
    void write_bits(std::uint32_t code, int bits) {
        s.bit_buffer |= std::uint64_t{code} << s.bit_count;
        s.bit_count += bits;
        if (s.bit_count >= 32) {
            make_room();
            const auto word = static_cast<std::uint32_t>(s.bit_buffer);
            const std::uint8_t bytes[4] = {
                static_cast<std::uint8_t>(word), static_cast<std::uint8_t>(word >> 8),
                static_cast<std::uint8_t>(word >> 16), static_cast<std::uint8_t>(word >> 24)};
            std::memcpy(out, bytes, 4);
            out += 4;
            s.bit_buffer >>= 32;
            s.bit_count -= 32;
        }
    }
    void emit(std::uint32_t code) {
        write_bits(code, s.code_bits);
        if (s.next_code >= (1u << s.code_bits) && s.code_bits < max_bits)
            ++s.code_bits;
    }
    /// The next code for a new string, or false when the table was full and is cleared.
    bool take_code(std::uint32_t& code) {
        if (s.next_code >= last_code) {
            write_bits(s.clear_code, s.code_bits);
            std::fill(nodes, nodes + 4096, 0u);
            std::fill(slots, slots + (1u << table_bits), empty_slot);
            for (auto& run : runs)
                run.clear();
            s.code_bits = s.min_code_size + 1;
            s.next_code = s.clear_code + 2;
            return false;
        }
        code = s.next_code++;
        return true;
    }
    void start(std::uint8_t index) {
        s.prefix = index;
        s.run_key = index;
        s.run_length = 1;
    }
    /// One index after the string so far (not a run's next index: consume_run does those).
    void step(std::uint8_t index) {
        const std::uint32_t node = nodes[s.prefix];
        if (((node >> 12) & 0x1FF) == (0x100u | index)) {  // the first child
            s.prefix = node & 0xFFF;
            s.run_key = no_run;
            return;
        }
        const std::uint32_t key = s.prefix << 8 | index;
        std::uint32_t slot = (key * 2654435761u) >> (32 - table_bits);
        if (node & more_children) {
            for (std::uint32_t entry; (entry = slots[slot]) != empty_slot;
                 slot = (slot + 1) & table_mask) {
                if ((entry >> 12) == key) {
                    s.prefix = entry & 0xFFF;
                    s.run_key = no_run;
                    return;
                }
            }
        }
        emit(s.prefix);
        if (std::uint32_t code; take_code(code)) {
            if (node == 0) {
                nodes[s.prefix] = first_child | std::uint32_t{index} << 12 | code;
            } else {
                nodes[s.prefix] = node | more_children;
                while (slots[slot] != empty_slot)
                    slot = (slot + 1) & table_mask;
                slots[slot] = key << 12 | code;
            }
        }
        start(index);
    }
    /// `count` more of the run's index after a string that is a run of it.
    void consume_run(std::size_t count) {
        const auto run_index = static_cast<std::uint8_t>(s.run_key);
        std::vector<std::uint16_t>& run = runs[run_index];
        while (count > 0) {
            const std::size_t longest = run.size() + 1;  // the longest run string in the table
            if (s.run_length + count <= longest) {
                s.run_length += count;
                break;
            }
            // Match up to the longest; the next index makes a string the table lacks.
            count -= longest - s.run_length + 1;
            emit(longest == 1 ? run_index : run[longest - 2]);
            if (std::uint32_t code; take_code(code))
                run.push_back(static_cast<std::uint16_t>(code));
            s.run_length = 1;
        }
        s.prefix = s.run_length == 1 ? run_index : run[s.run_length - 2];
    }
};

}  // namespace

LzwEncoder::LzwEncoder(int min_code_size)
    : nodes_(4096, 0), slots_(std::size_t{1} << table_bits, empty_slot), bytes_(4096) {
    state_.clear_code = 1u << min_code_size;
    state_.min_code_size = min_code_size;
    state_.code_bits = min_code_size + 1;
    state_.next_code = state_.clear_code + 2;
    run([](Coder& c) { c.write_bits(c.s.clear_code, c.s.code_bits); });
}

template <typename Body>
void LzwEncoder::run(Body&& body) {
    Coder c{state_,
            nodes_.data(),
            slots_.data(),
            runs_,
            bytes_,
            bytes_.data() + size_,
            bytes_.data() + bytes_.size()};
    body(c);
    state_ = c.s;
    size_ = static_cast<std::size_t>(c.out - bytes_.data());
}

void LzwEncoder::put(const std::uint8_t* indices, std::size_t count) {
    run([&](Coder& c) {
        std::size_t i = 0;
        if (!c.s.started && count > 0) {
            c.start(indices[0]);
            c.s.started = true;
            i = 1;
        }
        while (i < count) {
            const std::uint8_t index = indices[i];
            if (index == c.s.run_key) {
                const std::size_t n = run_length(indices + i, count - i, index);
                c.consume_run(n);
                i += n;
            } else {
                c.step(index);
                ++i;
            }
        }
    });
}

void LzwEncoder::put_run(std::uint8_t index, std::size_t count) {
    run([&](Coder& c) {
        if (!c.s.started && count > 0) {
            c.start(index);
            c.s.started = true;
            --count;
        }
        for (; count > 0 && c.s.run_key != index; --count)
            c.step(index);
        if (count > 0)
            c.consume_run(count);
    });
}

void LzwEncoder::finish(std::vector<std::uint8_t>& out) {
    run([](Coder& c) {
        c.emit(c.s.prefix);
        c.emit(c.s.clear_code + 1);  // end of information
        c.make_room();
        for (; c.s.bit_count > 0; c.s.bit_count -= 8, c.s.bit_buffer >>= 8)
            *c.out++ = static_cast<std::uint8_t>(c.s.bit_buffer);
        c.s.bit_count = 0;
    });
    out.reserve(out.size() + size_ + size_ / 255 + 2);
    for (std::size_t begin = 0; begin < size_; begin += 255) {
        const std::size_t n = std::min<std::size_t>(255, size_ - begin);
        out.push_back(static_cast<std::uint8_t>(n));
        out.insert(out.end(), bytes_.begin() + begin, bytes_.begin() + begin + n);
    }
    out.push_back(0);
}

}  // namespace facetween::exporter::detail
