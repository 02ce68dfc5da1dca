"""Test-wide settings: headless pygame, quiet TensorFlow, the repo root importable."""

import os

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")

import agents  # noqa: F401,E402  (TensorFlow environment defaults before TF loads)
