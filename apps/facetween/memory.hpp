#pragma once
// The command's allocator settings: glibc's arenas, its mmap threshold and huge pages.

#include <string>

namespace facetween::cli {

/// First thing in main, before any thread exists. For the subcommands that run jobs (morph,
/// batch, bench) where the system has transparent huge pages (`madvise` or `always`), the process
/// first executes itself again with glibc's `glibc.malloc.hugetlb=1` tunable added to
/// GLIBC_TUNABLES, which glibc reads only at start: its heaps then grow in 2 MiB pages, a London
/// job takes about a third of the page faults and 0.85 x the wall time (docs/BENCHMARKS.md,
/// "Huge pages for glibc's heaps"). Not where GLIBC_TUNABLES already names the tunable, where
/// FACETWEEN_HUGE_PAGES=0, under Valgrind or AddressSanitizer; where the execution fails the
/// process goes on as it is. Then M_ARENA_MAX and M_MMAP_THRESHOLD (memory.cpp says why).
void configure_memory(int argc, char** argv);

/// What -v says of it: "glibc's heaps on huge pages (GLIBC_TUNABLES=...)", or why not.
std::string describe_memory();

}  // namespace facetween::cli
