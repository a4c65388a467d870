"""Go2Env's step: action check, physics, task code, and the step + auto-reset the learners call.

A mixin of Go2Env (envs/go2_env.py), kept apart to hold that file to one subject.
"""

from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase

from ampbench.envs.errors import NonFiniteActionError
from ampbench.envs.go2 import robot

DONE_KEYS = ("done", "terminated", "truncated")


def env_tensordict(source: dict, batch_size: torch.Size, device: torch.device) -> TensorDict:
    """A TensorDict of tensors the env made itself, with the env's batch shape, on its device.

    TensorDict's public constructor validates every value (shape, device: ~3 us each); a step builds
    three of ~15 entries, which at 16-64 CPU worlds cost a sixth of the physics (issue 30). These
    values are the env's own outputs, of known shape and device, so the check is skipped.
    """
    return TensorDict._new_unsafe(source, batch_size=batch_size, device=device)


class StepLoop:
    """Go2Env's ``_step`` and the ``step_and_maybe_reset`` the learners, evaluation and bench call."""

    def _check_action(self, action: torch.Tensor) -> torch.Tensor:
        """The action as the env's float32 tensor, its shape checked."""
        if action.shape != (self.n, robot.NUM_JOINTS):
            raise ValueError(
                f"action must have shape {(self.n, robot.NUM_JOINTS)}, got {tuple(action.shape)}"
            )
        return action.to(self.device, torch.float32)

    def _set_targets(self, action: torch.Tensor) -> torch.Tensor:
        """Clamp ``action`` to [-1, 1] into ``_action`` and its joint targets into ``ctrl``; whether it was
        finite. On CUDA NaNs are zeroed, the flag read back once the physics is queued; on the CPU a
        non-finite action changes nothing (the step raises). No host read: compiled whole on the CPU."""
        finite = torch.isfinite(action).all()
        if self.device.type == "cuda":
            # Reading the flag right away would stall the GPU queue each step; copy it to pinned memory and
            # check it once the physics is launched (the NaNs themselves are zeroed, never simulated).
            self._finite_host.copy_(finite, non_blocking=True)
            self._finite_event.record()
            action = torch.nan_to_num(action, nan=0.0, posinf=1.0, neginf=-1.0)
        action = action.clamp(-1.0, 1.0)
        targets = self.default_pose + self.action_scale * action
        if self.device.type != "cuda":  # refused: the last targets stay (the physics may be on a GPU)
            action = torch.where(finite, action, self._action)
            targets = torch.where(finite, targets, self.physics.ctrl.to(self.device))
        self._action.copy_(action)
        self.physics.ctrl.copy_(targets)
        return finite

    def _raise_if_not_finite(self) -> None:
        if self.device.type == "cuda":
            self._finite_event.synchronize()
            if not bool(self._finite_host):
                raise NonFiniteActionError("action contains NaN or inf")

    def _advance(self, action: torch.Tensor) -> None:
        """The joint targets of ``action``, the surface planes, the physics step."""
        finite = self._set_targets_fn(self._check_action(action))
        if self.device.type == "cpu" and not bool(finite):
            raise NonFiniteActionError("action contains NaN or inf")
        if self._place_fn is not None:  # under the geoms of the state this step starts from (resets too)
            self._place_fn(self.physics.qpos, self.physics.mocap_pos, self.physics.mocap_quat)
        self.physics.step()

    def _step(self, tensordict: TensorDictBase) -> TensorDict:
        self._advance(tensordict.get("action"))
        out = self._post_step_fn() if self._step_graph is None else self._step_graph()
        self._raise_if_not_finite()
        if self._step_graph is not None:  # graph outputs are overwritten by the next replay
            terms = {k: v.clone() for k, v in out["reward_terms"].items()}
            out = {k: v.clone() for k, v in out.items() if k != "reward_terms"} | {"reward_terms": terms}
        return self._pack(out)

    def _pack(self, out: dict) -> TensorDict:
        out = dict(out, reward_terms=env_tensordict(out["reward_terms"], self.batch_size, self.device))
        return env_tensordict(out, self.batch_size, self.device)

    def step_and_maybe_reset(self, tensordict: TensorDictBase) -> tuple[TensorDictBase, TensorDict]:
        """TorchRL's ``step`` + ``step_mdp`` + auto-reset, for a root tensordict (no ``"next"`` entry).

        The same tensordicts as ``EnvBase.step`` then ``step_mdp(keep_other=True,
        exclude_action=False)`` (tests/envs/test_go2_step.py checks it), built directly: TorchRL's
        generic versions check and copy key by key, ~0.4 ms a step whatever the world count, a quarter
        of the physics at 16 CPU worlds (issue 30). Then the auto-reset, without TorchRL's host-side
        ``done.any()`` check: that sync drains the GPU queue (with 4096 worlds some world is done
        almost every step anyway). The masked reset has fixed shapes (one graph replay on CUDA) and
        leaves worlds that are not done untouched; done worlds get the reset's observations and
        cleared done flags, as TorchRL's reset gives.
        """
        if tensordict.device != self.device:
            tensordict = tensordict.to(self.device)
        if tensordict.batch_size != self.batch_size or "next" in tensordict.keys():
            raise ValueError(
                f"step_and_maybe_reset takes a root tensordict of batch size {tuple(self.batch_size)} "
                f"and no 'next' entry, got batch size {tuple(tensordict.batch_size)} and keys "
                f"{sorted(tensordict.keys())}"
            )
        if self._tail_fn is not None:
            return self._step_with_tail(tensordict)
        nxt = self._step(tensordict)
        tensordict.set("next", nxt)
        return tensordict, self._auto_reset(self._next_root(tensordict, nxt))

    def _step_tail(self, flat_draws: torch.Tensor) -> tuple[dict, dict]:
        """The post-step, then the masked reset of the worlds it ended, from the reset's draws:
        (the step's outputs, the next root's entries the reset changes: its readout, cleared done flags).

        backend.compile makes it one package (envs/go2_env.py): the same numbers as the post-step
        then the auto-reset, one call where those were a dozen torch ops, each ~3 x slower right after
        the physics than alone (issue 30). Where no world is done the masked writes change nothing.
        """
        out = self._post_step()
        done = out["done"]
        self._reset_mask.copy_(done.reshape(self.n))
        if self.terrain is not None:
            self._update_curriculum(self._where_reset)
        root = {k: torch.where(done, v, out[k]) for k, v in self._reset_writes(flat_draws).items()}
        return out, root | {k: torch.zeros_like(out[k]) for k in DONE_KEYS}

    def _step_with_tail(self, tensordict: TensorDictBase) -> tuple[TensorDictBase, TensorDict]:
        """step_and_maybe_reset through the one-package tail (:meth:`_step_tail`); the resets' model
        fields are set on the host after it."""
        # The draws before the physics, which leaves the caches cold (16 worlds: 23 against 34 us a
        # draw); the same stream, as nothing in the step draws from self.rng (no tail for options that do)
        draws = self._reset_draws()
        self._advance(tensordict.get("action"))
        out, reset = self._tail_fn(draws)
        if self._reset_flags.any():  # the tail's mask, read through its numpy view (no torch op)
            self._reset_host_work()
        nxt = self._pack(out)
        tensordict.set("next", nxt)
        root = self._next_root(tensordict, out)  # the dict nxt was packed from: no tensordict reads
        root.update(reset)
        return tensordict, env_tensordict(root, self.batch_size, self.device)

    def _next_root(self, tensordict: TensorDictBase, nxt: TensorDict | dict) -> dict:
        """``step_mdp``'s next root: the input's own entries (action, policy outputs), then ``next``'s
        (the step's tensordict, or the dict of outputs it is packed from); no reward."""
        root = {k: v for k, v in tensordict.items() if k not in ("next", "reward")}
        root.update((k, v) for k, v in nxt.items() if k != "reward")
        for k, v in root.items():  # nested tables are new, as step_mdp's, not shared with the input
            if isinstance(v, TensorDictBase):
                root[k] = env_tensordict(dict(v.items()), v.batch_size, v.device)
            elif isinstance(v, dict):  # the step's own tables (reward terms): the env's batch and device
                root[k] = env_tensordict(v, self.batch_size, self.device)
        return root

    def _auto_reset(self, root: dict) -> TensorDict:
        """Reset the done worlds of ``root`` (the next root's entries) and clear its done flags."""
        done = root["done"]
        self._reset_mask.copy_(done.reshape(self.n))
        if self._reset_graph is None and self.device.type == "cpu" and not bool(done.any()):
            # On the CPU the host check costs nothing, and most steps reset no world: only the reset's
            # draws from self.rng are made (its random stream stays that of the masked reset)
            self._reset_draws()
        else:
            for key, value in self._replay_reset().items():  # torch.where copies the replay's outputs
                root[key] = torch.where(done, value, root[key])
        for key in DONE_KEYS:
            root[key] = torch.zeros_like(root[key])
        return env_tensordict(root, self.batch_size, self.device)
