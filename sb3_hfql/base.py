"""What every rule-base algorithm shares, as SB3's ``BaseAlgorithm`` does for its own: the logs,
``save``/``load`` with the file checks, ``get_parameters``/``set_parameters`` under the rule-base
lock, and the rule base in and out (``rules``, ``export``/``from_export``, ``from_rules``,
``from_fll``/``from_fis``). :class:`~sb3_hfql.HFQL` is the algorithm built on it.
"""

from __future__ import annotations

import io
import pathlib
import sys
import time
from collections.abc import Iterable, Sequence
from typing import Any, TypeVar

import torch as th
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.type_aliases import GymEnv
from stable_baselines3.common.utils import safe_mean

from sb3_hfql.files import export as serialization
from sb3_hfql.files.sb3_zip import (
    CHECKED_ZIP,
    LOADING,
    RejectedParameters,
    check_hfql_file,
    model_file,
    save_atomically,
)
from sb3_hfql.learning.locking import rule_base_lock
from sb3_hfql.policies import FuzzyQPolicy, kernel_device
from sb3_hfql.rules import spec as rule_spec
from sb3_hfql.rules.extract import RuleList, extract_rules

SelfRuleBase = TypeVar("SelfRuleBase", bound="RuleBaseAlgorithm")


class RuleBaseAlgorithm(BaseAlgorithm):
    """SB3's ``BaseAlgorithm`` for a policy that is a rule base (:class:`~sb3_hfql.FuzzyQPolicy`)."""

    policy: FuzzyQPolicy
    exploration_rate: float
    _episode_num: int
    _n_updates: int
    _clipped_fraction: float

    @property
    def n_rules(self) -> int:
        """Number of rules in the rule base now."""
        return self.policy.n_rules

    def dump_logs(self) -> None:
        """Write the rollout, train and time logs (the keys SB3's DQN writes, plus the rule base)."""
        assert self.ep_info_buffer is not None and self.ep_success_buffer is not None
        time_elapsed = max((time.time_ns() - self.start_time) / 1e9, sys.float_info.epsilon)
        fps = int((self.num_timesteps - self._num_timesteps_at_start) / time_elapsed)
        self.logger.record("time/episodes", self._episode_num, exclude="tensorboard")
        if len(self.ep_info_buffer) > 0 and len(self.ep_info_buffer[0]) > 0:
            self.logger.record("rollout/ep_rew_mean", safe_mean([info["r"] for info in self.ep_info_buffer]))
            self.logger.record("rollout/ep_len_mean", safe_mean([info["l"] for info in self.ep_info_buffer]))
        if len(self.ep_success_buffer) > 0:
            self.logger.record("rollout/success_rate", safe_mean(self.ep_success_buffer))
        self._record_progress()
        self.logger.record("train/td_error", getattr(self, "_td_error", 0.0))
        self.logger.record("train/clipped_fraction", self._clipped_fraction)
        self.logger.record("train/learning_rate", float(self.lr_schedule(self._current_progress_remaining)))
        self.logger.record("time/fps", fps)
        self.logger.record("time/time_elapsed", int(time_elapsed), exclude="tensorboard")
        self.logger.record("time/total_timesteps", self.num_timesteps, exclude="tensorboard")
        self.logger.dump(step=self.num_timesteps)

    def _record_progress(self) -> None:
        """The values DQN keeps recorded between dumps (the exploration rate, the update count),
        and the rule base's size."""
        self.logger.record("rollout/exploration_rate", self.exploration_rate)
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/n_rules", self.n_rules)

    def _get_torch_save_params(self) -> tuple[list[str], list[str]]:
        return ["policy"], []

    def save(
        self,
        path: str | pathlib.Path | io.BufferedIOBase,
        exclude: Iterable[str] | None = None,
        include: Iterable[str] | None = None,
    ) -> None:
        """SB3's ``save``; to a path it writes a temporary file in the same folder and renames it
        over ``path`` (``os.replace``), so an interrupted save leaves the previous file intact.
        Temporaries that killed saves and exports left in that folder are removed first."""
        if not isinstance(path, (str, pathlib.Path)):
            with rule_base_lock(self):
                super().save(path, exclude=exclude, include=include)
            return

        def write(file: Any) -> None:
            with rule_base_lock(self):
                super(RuleBaseAlgorithm, self).save(file, exclude=exclude, include=include)

        save_atomically(path, write)

    @classmethod
    def load(
        cls: type[SelfRuleBase],
        path: str | pathlib.Path | io.BufferedIOBase,
        env: GymEnv | None = None,
        device: th.device | str = "auto",
        custom_objects: dict[str, Any] | None = None,
        print_system_info: bool = False,
        force_reset: bool = True,
        **kwargs,
    ) -> SelfRuleBase:
        """SB3's ``load``, with a clear ValueError when ``path`` is not an HFQL model.

        The model runs on the CPU whatever ``device`` says (one warning where SB3 would have
        chosen another device, as the constructor).

        The settings unpickled from the zip are checked as the constructor checks them
        (``_setup_model`` runs ``_validate`` and the memory cap), and the rule base in
        ``policy.pth`` is proven by :func:`~sb3_hfql.rulebase.validate.validate_rule_base`
        before it is copied into the policy.
        """
        kernel_device(device)
        source = model_file(path)
        checked = check_hfql_file(path, custom_objects, source, FuzzyQPolicy)
        token = LOADING.set(True)
        once = CHECKED_ZIP.set((source, checked))  # SB3's load takes these instead of unpickling again
        try:
            return super().load(
                source,
                env=env,
                device="cpu",
                custom_objects=custom_objects,
                print_system_info=print_system_info,
                force_reset=force_reset,
                **kwargs,
            )
        except RejectedParameters as error:
            raise ValueError(
                f"{path!r} is a corrupted HFQL model: its saved rule base does not fit its saved "
                f"settings: {error.__cause__} (save it again from the original model)"
            ) from error.__cause__
        finally:
            CHECKED_ZIP.reset(once)
            LOADING.reset(token)

    def get_parameters(self) -> dict[str, dict]:
        """SB3's ``get_parameters``, copied under the rule-base lock: consistent while ``learn`` runs
        in another thread."""
        with rule_base_lock(self):
            return {
                name: {
                    key: value.clone() if isinstance(value, th.Tensor) else value
                    for key, value in state.items()
                }
                for name, state in super().get_parameters().items()
            }

    def set_parameters(
        self,
        load_path_or_dict: str | dict[str, th.Tensor],
        exact_match: bool = True,
        device: th.device | str = "auto",
    ) -> None:
        """SB3's ``set_parameters``; the policy validates the rule base before anything is copied. A
        path must be a regular file whose zip sizes pass the checks of ``load``.

        The tensors are read onto the CPU (``device`` is accepted as SB3's, and not used). With
        ``exact_match``, missing or unexpected buffers raise a RuntimeError, as torch's."""
        if isinstance(load_path_or_dict, (str, pathlib.Path)):
            load_path_or_dict = model_file(load_path_or_dict)
        try:
            with rule_base_lock(self):
                super().set_parameters(load_path_or_dict, exact_match=exact_match, device="cpu")
        except ValueError as error:
            if LOADING.get():  # SB3's load catches ValueErrors (its old-DQN patch): carry ours past it
                raise RejectedParameters() from error
            raise

    def rules(
        self,
        input_names: Sequence[str] | None = None,
        action_names: Sequence[str] | None = None,
        labels: dict | None = None,
        sort_by: str = "index",
        min_visits: int = 0,
        top: int | None = None,
        label_style: str = "words",
    ) -> RuleList:
        """The alive rules as a ``sb3_hfql.rules.RuleList`` (prints as text; ``.to_markdown()``)."""
        return extract_rules(self, input_names, action_names, labels, sort_by, min_visits, top, label_style)

    def export(
        self, path: str | pathlib.Path, key: bytes | str | None = None
    ) -> tuple[pathlib.Path, pathlib.Path]:
        """Write ``<path>.json`` + ``<path>.npz`` (no pickle), atomically as a pair; with ``key``,
        signed with HMAC-SHA256. See :mod:`sb3_hfql.files.export`."""
        return serialization.export_model(self, path, key=key)

    @classmethod
    def from_export(
        cls: type[SelfRuleBase],
        path: str | pathlib.Path,
        env: GymEnv | None = None,
        verify_checksum: bool = True,
        key: bytes | str | None = None,
    ) -> SelfRuleBase:
        """Load a model written by ``export``, unpickling nothing; a ValueError if the files are
        damaged, too large or inconsistent, or (given ``key``) unsigned or signed otherwise."""
        return serialization.load_export(cls, path, env=env, verify_checksum=verify_checksum, key=key)

    @classmethod
    def from_rules(cls: type[SelfRuleBase], env: GymEnv | str, spec: Any, **kwargs: Any) -> SelfRuleBase:
        """A model whose initial q makes a hand-written rule base greedy; see :mod:`sb3_hfql.rules.spec`."""
        return rule_spec.rules_from_spec(spec, env, cls, **kwargs)

    @classmethod
    def from_fll(
        cls: type[SelfRuleBase], path: str | pathlib.Path, env: GymEnv | str, **kwargs: Any
    ) -> SelfRuleBase:
        """A model whose greedy policy is a fuzzylite FLL controller; see :mod:`sb3_hfql.deploy.importers`."""
        from sb3_hfql.deploy import importers

        return importers.from_fll(cls, path, env, **kwargs)

    @classmethod
    def from_fis(
        cls: type[SelfRuleBase], path: str | pathlib.Path, env: GymEnv | str, **kwargs: Any
    ) -> SelfRuleBase:
        """A model whose greedy policy is a MATLAB FIS controller; see :mod:`sb3_hfql.deploy.importers`."""
        from sb3_hfql.deploy import importers

        return importers.from_fis(cls, path, env, **kwargs)


__all__ = ["RuleBaseAlgorithm"]
