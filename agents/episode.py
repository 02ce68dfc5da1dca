"""What one training episode reports, whichever engine ran it, and the error a diverging
training raises. Both engines (agents/loop.py, agents/graph_engine.py) and their callers
import these from here, so neither engine depends on the other."""

from __future__ import annotations

from dataclasses import dataclass


class TrainingDiverged(RuntimeError):
    """The losses became NaN or infinite."""


@dataclass
class EpisodeResult:
    episode: int
    ret: float
    steps: int
    terminated: bool
    critic_loss: float  # mean over the episode's gradient steps (nan if none)
    actor_loss: float
    wall_s: float
