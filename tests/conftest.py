"""Shared fixtures: a headless GL backend, and fleets built straight from the models."""
import os

os.environ.setdefault("MUJOCO_GL", "egl")
