# Google Benchmark programs (see docs/BENCHMARKS.md).
