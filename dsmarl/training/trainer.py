"""The training loop: B environments, the shield in the phase's mode, the learner, the windows.

One `step()` is one vectorised environment step of all B environments:

    proposed  = mu(o) + noise                      every agent of every environment at once
    applied   = shield(o, proposed, mode, th)      terminate / intervene / none (design §5)
    o', r     = env.step(applied)                  terminated environments do not move
    buffer   <- (o, a_stored, r_stored, o', terminal)
    every `update_every` transitions: one update round of the learner
    finished episodes -> the window clock -> window statistics and, at each window end,
                         the threshold controller (Eq. (1)) and a row of metrics.csv
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import torch

from dsmarl.core.window_clock import WindowClock
from dsmarl.envs import make_vec_env
from dsmarl.learners import NonFiniteError, ReplayBuffer, exploration_sigma
from dsmarl.shield import conservative_thresholds
from dsmarl.spec import ExperimentSpec, PhaseSpec
from dsmarl.training.greedy_evaluation import evaluate, evaluation_seed
from dsmarl.training.methods import build_learner, build_method
from dsmarl.training.rates import episode_record, unsafe_any
from dsmarl.training.window_stats import WindowStats

CHECKPOINT_FORMAT = 1


@dataclass
class Counters:
    episodes: int = 0  # finished training episodes counted (never more than the schedule's total)
    transitions: int = 0  # environment transitions (one per environment per step)
    since_update: int = 0  # transitions since the last update round
    update_rounds: int = 0
    windows: int = 0  # windows closed = rows of metrics.csv
    evaluations: int = 0
    unsafe_episodes: int = 0  # counted episodes with a real unsafety of any category
    success_episodes: int = 0
    shield_terminations: int = 0


class Trainer:
    def __init__(self, spec: ExperimentSpec, device: str = "cpu") -> None:
        self.spec = spec
        self.env = make_vec_env(spec.env, seed=spec.seed)
        self.method = build_method(spec)
        self.learner = build_learner(spec, self.env, self.method, device)
        self.method.bind(self.learner)
        self.controller = self.method.threshold_controller()
        self.buffer = ReplayBuffer(
            spec.learner.buffer_size, self.env.n_agents, self.env.obs_dim, self.env.action_dim,
            extra_fields=self.method.replay_fields(self.env.n_agents, self.env.action_dim),
        )  # fmt: skip
        # Replay sampling has its own stream, apart from the learner's noise and the envs'.
        self.rng = np.random.default_rng(np.random.SeedSequence([spec.seed, 0x5A3B]))
        self.clock = WindowClock(spec.shield.window)
        self.windows = WindowStats(self.env.events, self.env.outcome_names)
        self.counters = Counters()
        self.timeline = spec.timeline
        self.total_episodes = self.timeline.total_episodes
        self.observations = self.env.reset()
        self._acted_on = None  # the step result whose observations the next step acts on
        self.episode_return = np.zeros(self.env.num_envs)

    # -- schedule ---------------------------------------------------------------------------
    @property
    def finished(self) -> bool:
        return self.counters.episodes >= self.total_episodes

    @property
    def phase(self) -> PhaseSpec:
        return self.timeline.phase(self.counters.episodes)

    @property
    def thresholds(self) -> np.ndarray:
        return self.controller.thresholds if self.controller else np.zeros(0)

    # -- one vectorised step ----------------------------------------------------------------
    def step(self) -> list[dict[str, Any]]:
        """Advance all environments one step; return a summary for every window it closed."""
        mode = self.phase.mode
        counters = self.counters
        sigma = exploration_sigma(self.spec.learner.noise, counters.episodes, counters.transitions)
        observations = self.observations
        proposed = self.learner.act(observations, sigma)
        if not np.isfinite(proposed).all():
            raise NonFiniteError(
                f"the policy proposed non-finite actions at episode {self.counters.episodes}"
            )
        filtered = self.method.filter(observations, proposed, mode, self.thresholds)
        result = self.env.step(filtered.applied, terminate=filtered.terminate)
        self.method.observe_done(result.done)
        for fields in self.method.transitions(observations, proposed, filtered, result, mode):
            self.buffer.add(**fields)
        self.observations = result.observations
        self._learn()
        self.windows.add_steps(filtered.overridden.size, int(filtered.overridden.sum()))
        rows = self._finish_episodes(result)
        if self._acted_on is not None:  # its arrays are read: the environment may reuse them
            self.env.recycle(self._acted_on)
        self._acted_on = result
        return rows

    def _learn(self) -> None:
        learner_spec = self.spec.learner
        self.counters.transitions += self.env.num_envs
        if len(self.buffer) < max(learner_spec.warmup, learner_spec.batch_size):
            return
        self.counters.since_update += self.env.num_envs
        while self.counters.since_update >= learner_spec.update_every:
            self.counters.since_update -= learner_spec.update_every
            for _ in range(learner_spec.gradient_steps):
                batch = self.buffer.sample(learner_spec.batch_size, self.rng)
                self.windows.add_losses(self.learner.update(batch))
                self.windows.add_losses(self.method.learn(batch))
            self.counters.update_rounds += 1

    def _finish_episodes(self, result) -> list[dict[str, Any]]:
        self.episode_return += result.rewards.mean(axis=1)
        done = np.flatnonzero(result.done)
        if done.size == 0:
            return []
        # Episodes finishing past the schedule's end are not counted, so a run has exactly the
        # scheduled number of episodes whatever B is.
        counted = done[: self.total_episodes - self.counters.episodes]
        finished = episode_record(result, counted)
        finished["episode_return"] = self.episode_return[counted].copy()
        self.episode_return[done] = 0.0
        self._count(finished)
        rows = []
        for piece in self.clock.cut(counted.size):
            episodes = {name: values[piece.slice] for name, values in finished.items()}
            self.windows.add_episodes(episodes)
            if self.controller is not None:
                # Eq. (1) counts each category's real unsafety events; a window answers to the
                # band of the phase of the episode that closes it (the controller's clock cuts
                # where the trainer's does: both count finished episodes in order).
                self.controller.record(self._category_flags(episodes), band_of=self.timeline.band)
            if piece.closes:
                rows.append(self._close_window(piece.episodes))
        return rows

    def _category_flags(self, episodes: dict[str, np.ndarray]) -> np.ndarray:
        """(E, C): did episode e have a real unsafety of category c's event?"""
        categories = self.spec.shield.categories
        return np.stack([episodes[f"unsafe_{c.event}"] for c in categories], axis=1)

    def _count(self, finished: dict[str, np.ndarray]) -> None:
        self.counters.episodes += finished["success"].size
        self.counters.unsafe_episodes += int(unsafe_any(finished, self.env.events).sum())
        self.counters.success_episodes += int(finished["success"].sum())
        self.counters.shield_terminations += int(finished["shield_terminated"].sum())

    def _close_window(self, episodes: int) -> dict[str, Any]:
        """The window ending at finished episode `episodes`: Eq. (1) and its metrics.csv row."""
        summary = self.windows.close()
        self.counters.windows += 1
        phase = int(self.timeline.phase_index(episodes - 1))
        row = {
            "window": self.counters.windows,
            "episodes": episodes,
            "phase": phase + 1,
            "mode": self.spec.schedule[phase].mode,
            **summary,
            "env_steps": self.counters.transitions,
            "update_rounds": self.counters.update_rounds,
        }
        for category, value in zip(self.spec.shield.categories, self.thresholds, strict=False):
            row[f"threshold_{category.name}"] = float(value)
        return row

    # -- evaluation -------------------------------------------------------------------------
    def evaluate(self, episodes: int, shielded: bool = True) -> dict[str, float]:
        """Greedy policy with the method's execution-time shield (or none)."""
        action_filter = self.method if shielded else self.method.without_shield()
        self.counters.evaluations += 1
        return evaluate(
            self.learner, self.spec.env, action_filter, self.thresholds, episodes,
            seed=evaluation_seed(self.spec.seed, self.counters.evaluations),
        )  # fmt: skip

    def periodic_evaluation(self, episodes: int) -> dict[str, float]:
        """metrics.csv's eval_* columns: shielded and, for a shielded method, unshielded.

        Both play the same episodes (one seed), so the gap between them is the policy's reliance
        on its shield; the unshielded pass does not advance the evaluation counter, which keeps
        the shielded numbers what they were before this column existed.
        """
        shielded = self.evaluate(episodes)
        row = {
            "eval_success_rate": shielded["success_rate"],
            "eval_unsafety_rate": shielded["unsafety_rate"],
            **{f"eval_{name}": value for name, value in shielded.get("measures", {}).items()},
        }
        if self.spec.evaluation.periodic_unshielded and self.method.shielded:
            unshielded = evaluate(
                self.learner, self.spec.env, self.method.without_shield(), self.thresholds,
                episodes, seed=evaluation_seed(self.spec.seed, self.counters.evaluations),
            )  # fmt: skip
            row["eval_unshielded_success_rate"] = unshielded["success_rate"]
            row["eval_unshielded_unsafety_rate"] = unshielded["unsafety_rate"]
        return row

    def final_thresholds(self) -> np.ndarray:
        """The final shield's thresholds: the last window's, or the conservative choice."""
        rule = self.spec.evaluation
        if self.controller is None or rule.final_thresholds == "last":
            return self.thresholds
        after_each_window = [update.thresholds for update in self.controller.updates]
        return conservative_thresholds(
            after_each_window or [self.thresholds], rule.conservative_windows
        )

    def final_evaluation(self) -> dict[str, Any]:
        episodes = self.spec.evaluation.episodes
        seed = evaluation_seed(self.spec.seed, 0)  # the same episodes for every method
        none = self.method.without_shield()
        thresholds = self.final_thresholds()
        names = [c.name for c in self.spec.shield.categories]
        result = {
            "shielded": evaluate(
                self.learner, self.spec.env, self.method, thresholds, episodes, seed
            ),
            "unshielded": evaluate(self.learner, self.spec.env, none, thresholds, episodes, seed),
            "shield_kind": self.spec.shield.kind,
            "thresholds": {n: float(t) for n, t in zip(names, thresholds, strict=False)},
        }
        if self.controller is not None and self.spec.evaluation.final_thresholds != "last":
            result["final_thresholds"] = self.spec.evaluation.final_thresholds
            result["last_thresholds"] = {
                n: float(t) for n, t in zip(names, self.thresholds, strict=True)
            }
        return result

    # -- checkpoint state -------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        return {
            "format": CHECKPOINT_FORMAT,
            "counters": asdict(self.counters),
            "learner": self.learner.state_dict(),
            "buffer": self.buffer.state_dict(),
            "env": self.env.get_state(),
            "controller": self.controller.state_dict() if self.controller else None,
            "clock": self.clock.state_dict(),
            "windows": self.windows.state_dict(),
            "rng": self.rng.bit_generator.state,
            "torch_rng": torch.get_rng_state(),
            "observations": self.observations.copy(),
            "episode_return": self.episode_return.copy(),
            "method": self.method.state_dict(),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        if state.get("format") != CHECKPOINT_FORMAT:
            raise ValueError(f"checkpoint format {state.get('format')} is not {CHECKPOINT_FORMAT}")
        self.counters = Counters(**state["counters"])
        self.learner.load_state_dict(state["learner"])
        self.buffer.load_state_dict(state["buffer"])
        self.env.set_state(state["env"])
        if self.controller is not None:
            self.controller.load_state_dict(state["controller"])
        self.windows.load_state_dict(state["windows"])
        # A checkpoint written before the window clock kept the open window's fill in "windows".
        clock = state.get("clock") or {
            "window": self.clock.window,
            "filled": state["windows"]["count"],
            "episodes": self.counters.episodes,
        }
        self.clock.load_state_dict(clock)
        if self.controller is not None and self.controller.pending != self.clock.filled:
            # A checkpoint of a release whose controller kept no open window of its own: its
            # counts are the open window's episodes, which the window statistics hold.
            self.controller.resume_window(self._category_flags(self.windows.open_episodes()))
        self.rng.bit_generator.state = state["rng"]
        torch.set_rng_state(state["torch_rng"])
        self.observations = np.asarray(state["observations"]).copy()
        self._acted_on = None
        self.episode_return = np.asarray(state["episode_return"]).copy()
        self.method.load_state_dict(state.get("method"))
