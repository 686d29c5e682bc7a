#include "memory.hpp"

#include <sys/auxv.h>
#include <unistd.h>

#include <cstdlib>
#include <cstring>
#include <fstream>
#include <string>
#include <string_view>

#if defined(__GLIBC__)
#include <malloc.h>
#endif

namespace facetween::cli {
namespace {

// The second execution and what -v says of it: glibc's, and not under AddressSanitizer.
#if defined(__GLIBC__) && !defined(__SANITIZE_ADDRESS__)
constexpr const char* tunable = "glibc.malloc.hugetlb=1";

/// Whether the kernel gives huge pages to a mapping that asks for them.
bool transparent_huge_pages() {
    std::ifstream in("/sys/kernel/mm/transparent_hugepage/enabled");
    std::string modes;
    std::getline(in, modes);
    return modes.find("[always]") != std::string::npos ||
           modes.find("[madvise]") != std::string::npos;
}

bool huge_pages_chosen() {
    const char* choice = std::getenv("FACETWEEN_HUGE_PAGES");
    return !(choice && std::string_view(choice) == "0");
}

/// Whether the subcommand (the first word after the global flags -q, -v and --threads N) runs
/// jobs.
bool runs_jobs(int argc, char** argv) {
    for (int i = 1; i < argc; ++i) {
        const std::string_view word = argv[i];
        if (word == "--threads") {
            ++i;
            continue;
        }
        if (word.empty() || word[0] == '-')
            continue;
        return word == "morph" || word == "batch" || word == "bench";
    }
    return false;
}

/// Why the second execution does not apply to this process (a subcommand that runs jobs
/// aside), or nullptr where it does.
const char* reason_against() {
    if (!huge_pages_chosen())
        return "FACETWEEN_HUGE_PAGES=0";
    // Valgrind runs a program's exec'd image natively unless told to follow children.
    if (const char* preload = std::getenv("LD_PRELOAD");
        preload && std::strstr(preload, "vgpreload"))
        return "under Valgrind";
    // Started as `ld.so facetween ...`, /proc/self/exe is the loader (the kernel then loaded no
    // interpreter, so AT_BASE is 0), which would take the subcommand for the program.
    if (::getauxval(AT_BASE) == 0)
        return "started through the dynamic loader";
    if (!transparent_huge_pages())
        return "the system has no transparent huge pages";
    return nullptr;
}

/// Executes this program again with the huge-page tunable; returns only where it does not.
void execute_with_huge_pages(int argc, char** argv) {
    if (!runs_jobs(argc, argv))
        return;
    const char* tunables = std::getenv("GLIBC_TUNABLES");
    if (tunables && std::strstr(tunables, "glibc.malloc.hugetlb"))
        return;  // this process is the second execution, or the user chose
    if (reason_against())
        return;
    const std::string before = tunables ? tunables : "";
    const std::string value = before.empty() ? tunable : before + ":" + tunable;
    if (::setenv("GLIBC_TUNABLES", value.c_str(), 1) != 0)
        return;
    ::execv("/proc/self/exe", argv);
    // Not executed (no /proc, say): on as before.
    if (tunables)
        ::setenv("GLIBC_TUNABLES", before.c_str(), 1);
    else
        ::unsetenv("GLIBC_TUNABLES");
}
#else
void execute_with_huge_pages(int, char**) {}
#endif

}  // namespace

void configure_memory(int argc, char** argv) {
    execute_with_huge_pages(argc, argv);
#if defined(__GLIBC__)
    // glibc gives each thread that allocates an arena of its own (up to 8 per core) and keeps
    // what they free: with the job's worker, encoder and GL threads that held 45-60 MB of
    // freed memory at the peak. Two arenas measured as fast (docs/BENCHMARKS.md).
    mallopt(M_ARENA_MAX, 2);
    // Blocks of 16 MiB and more (the sheet and its filtered rows, 19 MB each) from mappings of
    // their own, given back when freed: glibc's threshold otherwise rises to the largest block
    // freed so far, and in about one job in four the sheet's buffers came from the heap and
    // stayed resident (a peak of 406-408 MB instead of 363-377). A quarter more page faults at
    // the same wall time (docs/BENCHMARKS.md).
    mallopt(M_MMAP_THRESHOLD, 16 << 20);
#endif
}

std::string describe_memory() {
#if defined(__SANITIZE_ADDRESS__)
    return "memory: AddressSanitizer's allocator";
#elif !defined(__GLIBC__)
    return "memory: the system's allocator";
#else
    const char* tunables = std::getenv("GLIBC_TUNABLES");
    if (tunables && std::strstr(tunables, tunable))
        return std::string("memory: glibc's heaps on huge pages (GLIBC_TUNABLES=") + tunables + ")";
    if (const char* reason = reason_against())
        return std::string("memory: glibc's heaps on 4 KiB pages (") + reason + ")";
    return "memory: glibc's heaps on 4 KiB pages";
#endif
}

}  // namespace facetween::cli
