"""Running the scripted demonstrator for one episode, optionally recording it for a dataset or a GIF.

It was ``progport.tasks.oracle_run`` (``run_oracle``), a deprecated alias now.
"""

from __future__ import annotations

from dataclasses import dataclass

from progport.tasks.dataset import Episode, EpisodeRecorder
from progport.tasks.env import TabletopEnv

SUCCESS_THRESHOLD = 0.99  # CLIPort keeps demonstrations whose total reward exceeds this


@dataclass(frozen=True)
class RolloutResult:
    """Outcome of one demonstrator episode: total reward, steps, and the recording (if asked for)."""

    seed: int
    total_reward: float
    steps: int
    episode: Episode | None

    @property
    def success(self) -> bool:
        """Whether the episode would be kept as a demonstration (total reward > 0.99)."""
        return self.total_reward > SUCCESS_THRESHOLD


def run_demonstrator(env: TabletopEnv, seed: int, record: bool = False) -> RolloutResult:
    """Reset ``env`` to ``seed`` and let the demonstrator act until the episode ends (or it has no action)."""
    state = env.begin(seed)
    recorder = (
        EpisodeRecorder(env.task.id, env.config.split_name, seed, env.config.renderer) if record else None
    )
    if recorder is not None:
        recorder.observe((state.observation, state.privileged))
    total, steps = 0.0, 0
    while True:
        action = env.demonstrator_action()
        if action is None:
            break
        state = env.act(action)
        total += state.reward
        steps += 1
        if recorder is not None:
            recorder.act(action, state.reward)
            recorder.observe((state.observation, state.privileged))
        if state.terminated or state.truncated:
            break
    return RolloutResult(seed, total, steps, recorder.episode() if recorder is not None else None)
