"""The package's version, in one place (read by the package, the studies' manifests and the benchmarks)."""

__version__ = "0.1.0"
