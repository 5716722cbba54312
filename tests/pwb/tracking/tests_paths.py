"""Where the benchmarks live, for tests that reuse a benchmark's measuring functions."""

from pathlib import Path

BENCH_DIR = Path(__file__).resolve().parents[3] / "benchmarks"
