"""Shared fixtures: a headless GL backend, and fleets built straight from the models."""
import os

# numpy picks its float64 sin/cos/exp kernels by CPU (X86_V4 = AVX-512 has its own): the digests
# (tests/data/digests.json) are recorded with numpy's X86_V3 (AVX2) kernels, so machines with and
# without AVX-512 run the same ones. Must be set before numpy is imported.
os.environ.setdefault("NPY_DISABLE_CPU_FEATURES", "X86_V4 AVX512_ICL AVX512_SPR")

os.environ.setdefault("MUJOCO_GL", "egl")
