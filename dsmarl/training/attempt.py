"""One attempt at a run: from the start (or the last checkpoint) to the end, and its manifest.

A run may take several attempts (killed, resumed); each appends an entry to the manifest with
where it started, its threads, commit and machine, and the run's wall time adds up over them.
"""

from __future__ import annotations

import io
import time
import warnings
from typing import Any

import numba
import torch

from dsmarl import __version__
from dsmarl.common.files import MachineFault, naming_machine_faults
from dsmarl.learners import NonFiniteError
from dsmarl.training.manifest import git_commit, machine, new_manifest, now
from dsmarl.training.metrics_log import MetricsLog, columns_for
from dsmarl.training.progress import Reporter
from dsmarl.training.run_dir import RunDir
from dsmarl.training.stop_signals import RunInterrupted, StopRequested, StopSignals, signal_name
from dsmarl.training.trainer import Trainer


class RunFailed(RuntimeError):
    """The run started and failed (exit code 1); the manifest says why."""


class Attempt:
    def __init__(
        self,
        trainer: Trainer,
        run: RunDir,
        spec_text: str,
        threads: int,
        plugins: dict[str, str],
        device: str = "cpu",
    ) -> None:
        self.trainer, self.run, self.spec = trainer, run, trainer.spec
        existing = run.manifest()
        self.manifest = existing or new_manifest(spec_text, self.spec.seed, threads, device)
        self.wall_before = float(self.manifest.get("wall_time_s", 0.0))
        self.started = time.perf_counter()
        self.last_checkpoint = self.started
        used = {"torch": threads, "numba": numba.get_num_threads()}
        self.manifest.update(status="running", error=None, threads=used, plugins=plugins)
        self.manifest.pop("interrupted", None)  # an earlier attempt's; its entry keeps it
        self.manifest["attempts"].append({
            "started": now(), "from_episode": trainer.counters.episodes, "threads": used,
            "git_commit": git_commit(), "dsmarl": __version__, "machine": machine(),
            "device": device,
        })  # fmt: skip
        run.write_manifest(self.manifest)

    def wall_time(self) -> float:
        return self.wall_before + time.perf_counter() - self.started

    def fail(self, message: str) -> str:
        """Mark the manifest failed; return `message`, and whether the manifest could say it."""
        self.manifest.update(status="failed", error=message, wall_time_s=self.wall_time())
        try:
            self.run.write_manifest(self.manifest)
        except OSError as error:
            return f"{message} (the manifest could not be updated to say so: {error})"
        return message

    def run_to_the_end(self, reporter: Reporter) -> dict[str, Any]:
        """Train the remaining windows, evaluate, write eval.json and policy.pt; return eval.json.

        SIGTERM or SIGINT saves the run and raises RunInterrupted (design §9).
        """
        trainer, spec = self.trainer, self.spec
        measures = spec.env.measure_function()
        env = trainer.env
        metrics = self.run.metrics_log(
            columns_for(
                env.events, env.outcome_names, [c.name for c in spec.shield.categories],
                tuple(measures.aggregates) if measures is not None else (),
            )
        )  # fmt: skip
        metrics.start(keep_rows=trainer.counters.windows)
        writer = _tensorboard(spec, self.run)
        reporter.start(spec.name, trainer.total_episodes, trainer.counters.episodes)
        checkpointed = False  # the end of training is saved; from here a signal saves nothing
        with StopSignals() as stop:
            try:
                self._windows(metrics, reporter, writer, stop)
                stop.interrupt_at_once()
                if stop.received is not None:
                    raise StopRequested(stop.received)
                self.run.checkpoints.save(trainer.state_dict())
                checkpointed = True
                result = self._finish()
            except StopRequested as request:
                raise self._interrupted(request.signum, save=not checkpointed) from None
            except NonFiniteError as error:
                self.fail(f"non-finite values: {error}")
                raise RunFailed(
                    f"{spec.name}: {error}; the last good checkpoint is kept in {self.run.checkpoints.latest}"
                ) from None
            except MachineFault as fault:
                raise self._faulted(fault) from None
            except BaseException as error:
                self.fail(f"{type(error).__name__}: {error}")
                raise
            finally:
                reporter.stop()
                if writer is not None:
                    writer.close()
        self.manifest.update(status="finished", finished=now(), wall_time_s=self.wall_time())
        self.run.write_manifest(self.manifest)
        if not spec.logging.keep_final_checkpoint:
            # Only after the manifest says finished: until then a killed run resumes from it.
            self.run.checkpoints.remove()
        return result

    def _faulted(self, fault: MachineFault) -> MachineFault:
        """The manifest says failed with the fault's text; the error adds if it could not."""
        return MachineFault(fault.errno or 0, self.fail(str(fault)), fault.filename)

    def _interrupted(self, signum: int, save: bool) -> BaseException:
        """Save the run as a signal found it (between two steps) and mark it interrupted.

        A second signal meanwhile ends the process at once (stop_signals.py), leaving the last
        complete checkpoint and a manifest that says running, as a SIGKILL would.
        """
        counters = self.trainer.counters
        try:
            if save:
                self.run.checkpoints.save(self.trainer.state_dict())
            reached = {"signal": signal_name(signum), "episodes": counters.episodes, "at": now()}
            self.manifest.update(status="interrupted", interrupted=reached)
            self.manifest.update(wall_time_s=self.wall_time())
            self.manifest["attempts"][-1]["interrupted"] = reached
            self.run.write_manifest(self.manifest)
        except MachineFault as fault:
            return self._faulted(fault)
        return RunInterrupted(
            signum, counters.episodes, self.trainer.total_episodes, str(self.run.checkpoints.latest)
        )

    def _windows(self, metrics: MetricsLog, reporter: Reporter, writer, stop: StopSignals) -> None:
        trainer, spec = self.trainer, self.spec
        every_eval = spec.evaluation.every_windows
        steps = 0
        while not trainer.finished and stop.received is None:
            rows = trainer.step()
            steps += 1
            if not rows:
                if steps % 64 == 0:
                    reporter.advance(trainer.counters.episodes)
                continue
            for row in rows:
                if every_eval and row["window"] % every_eval == 0:
                    row.update(trainer.periodic_evaluation(spec.evaluation.periodic_episodes))
                row["wall_time_s"] = self.wall_time()
                reporter.window(row)
                if writer is not None:
                    for key, value in row.items():
                        if isinstance(value, float | int) and key not in ("window", "episodes"):
                            writer.add_scalar(key, value, row["episodes"])
            with naming_machine_faults(self.run.metrics_file, "append a row to"):
                metrics.append(rows)
            if self._checkpoint_due([row["window"] for row in rows]):
                self._checkpoint()

    def _checkpoint_due(self, windows: list[int]) -> bool:
        """Every checkpoint_every_minutes of wall time (and every checkpoint_every_windows).

        When a checkpoint comes changes no number: saving reads the state and changes none.
        """
        logging = self.spec.logging
        every = logging.checkpoint_every_windows
        if every and any(window % every == 0 for window in windows):
            return True
        return time.perf_counter() - self.last_checkpoint >= 60 * logging.checkpoint_every_minutes

    def _checkpoint(self) -> None:
        self.run.checkpoints.save(self.trainer.state_dict())
        self.last_checkpoint = time.perf_counter()
        # The wall time up to this checkpoint, so that a killed attempt still counts (up to
        # here, where its successor resumes) in the run's total.
        self.manifest["wall_time_s"] = self.wall_time()
        self.run.write_manifest(self.manifest)

    def _finish(self) -> dict[str, Any]:
        trainer = self.trainer
        result = trainer.final_evaluation()
        counters = trainer.counters
        episodes = max(counters.episodes, 1)
        result["training"] = {
            "episodes": counters.episodes,
            "total_unsafety_rate": counters.unsafe_episodes / episodes,
            "total_success_rate": counters.success_episodes / episodes,
            "shield_termination_rate": counters.shield_terminations / episodes,
            "env_steps": counters.transitions,
            "update_rounds": counters.update_rounds,
        }
        if trainer.controller is not None:
            names = trainer.controller.names
            result["threshold_history"] = [
                {"episodes": episode, **dict(zip(names, map(float, values), strict=True))}
                for episode, values in trainer.controller.history
            ]
        policy = io.BytesIO()
        saved = {"learner": trainer.learner.state_dict(), "thresholds": result["thresholds"]}
        method_state = trainer.method.policy_state()
        if method_state is not None:
            saved["method"] = method_state  # SAILR's cost critic, which its shield needs
        torch.save(saved, policy)
        self.run.write_policy(policy.getvalue())
        self.run.write_evaluation(result)
        return result


def _tensorboard(spec, run: RunDir):
    if not spec.logging.tensorboard:
        return None
    try:
        from torch.utils.tensorboard import SummaryWriter
    except ImportError:
        warnings.warn(
            "logging.tensorboard is set but tensorboard is not installed; skipping", stacklevel=2
        )
        return None
    return SummaryWriter(log_dir=str(run.tensorboard_dir))
