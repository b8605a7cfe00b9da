"""Parallel building blocks shared by the kernels: prefix scans, lane spreading, host I/O."""
