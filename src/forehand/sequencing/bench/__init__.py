"""Benchmark protocols behind ``forehand bench``: static TSPTW sets and the paper's Table 2."""
