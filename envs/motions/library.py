"""Motion library: Go2 clips on the device, time-continuous sampling, expert AMP transitions."""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np
import torch
from scipy.spatial.transform import Rotation

from ampbench.envs.features import AMP_LAYOUT
from ampbench.envs.motions.amp_hardware import SUFFIXES, read_amp_hardware
from ampbench.envs.motions.clip import MotionClip
from ampbench.envs.rotations import quat_mul, slerp

CLIP_DIR = Path(__file__).resolve().parent / "clips"


def clip_path(name: str) -> Path:
    """Path of a shipped clip name (``walk``) or of a clip file (``.npz``, ``.json``/``.txt``) by path."""
    if name.endswith((".npz", *SUFFIXES)) or "/" in name:
        return Path(name)
    return CLIP_DIR / f"{name}.npz"


def load_clip(name: str) -> MotionClip:
    """Load a shipped clip by name, a Go2 clip ``.npz`` or an AMP_for_hardware JSON motion file."""
    path = clip_path(name)
    if not path.is_file():
        shipped = sorted(p.stem for p in CLIP_DIR.glob("*.npz"))
        raise ValueError(
            f"{path}: no motion clip {name!r} (shipped clips: {shipped}; run `ampbench motions build`)"
        )
    if path.suffix.lower() in SUFFIXES:
        clip, check = read_amp_hardware(path)
        if not check.ok:
            warnings.warn(check.warning(str(path)), stacklevel=2)
        return clip
    return MotionClip.load(path)


def cycle_heading(clip: MotionClip) -> float:
    """Heading (yaw, rad) the root turns by from the first to the last frame."""
    q = clip.root_quat
    turn = Rotation.from_quat(q[-1], scalar_first=True) * Rotation.from_quat(q[0], scalar_first=True).inv()
    x = turn.apply([1.0, 0.0, 0.0])
    return float(np.arctan2(x[1], x[0]))


@dataclass
class MotionState:
    """Reference states, batched over the first dim (base-frame quantities as in AMP_LAYOUT)."""

    root_pos: torch.Tensor  # [n, 3] world
    root_quat: torch.Tensor  # [n, 4] wxyz
    base_lin_vel: torch.Tensor  # [n, 3] base frame
    base_ang_vel: torch.Tensor  # [n, 3] base frame
    joint_pos: torch.Tensor  # [n, 12]
    joint_vel: torch.Tensor  # [n, 12]
    foot_pos: torch.Tensor  # [n, 12] base frame, FL FR RL RR x xyz
    clip: torch.Tensor  # [n] long
    phase: torch.Tensor  # [n] in [0, 1): time / clip duration


_LERP_FIELDS = ("base_lin_vel", "base_ang_vel", "joint_pos", "joint_vel", "foot_pos")


class MotionLibrary:
    """Clips concatenated frame-wise on the device; clip weights pick which clip a sample uses."""

    def __init__(
        self, clips: Sequence[MotionClip], weights: Sequence[float] | None, device, transition_dt: float
    ):
        if not clips:
            raise ValueError("motion library: no clips given")
        if not weights:  # none given: each clip's own weight (an AMP_for_hardware file's MotionWeight)
            weights = [c.weight for c in clips]
        if len(weights) != len(clips):
            raise ValueError(f"motion library: {len(clips)} clips but {len(weights)} weights")
        w = np.asarray(weights, dtype=np.float64)
        if not np.all(np.isfinite(w)) or np.any(w < 0) or w.sum() <= 0:
            raise ValueError(f"motion library: weights must be >= 0 with a positive sum, got {list(weights)}")
        for c in clips:
            if not c.loop and c.duration <= transition_dt:
                raise ValueError(
                    f"{c.source}: clip lasts {c.duration:.3f} s, shorter than transition_dt {transition_dt}"
                )
        self.device = torch.device(device)
        self.transition_dt = float(transition_dt)
        self.clip_names = [c.name for c in clips]
        self.clip_speeds = [c.mean_forward_speed for c in clips]
        # Per-clip mean base height, weighted like the sampling (one period of looping clips).
        heights = np.array([c.root_pos[: c.period_frames, 2].mean() for c in clips])
        self.mean_base_height = float((heights * w).sum() / w.sum())
        self.num_clips = len(clips)
        self._build_tensors(clips, w)

    @classmethod
    def from_names(
        cls, names: Sequence[str], weights: Sequence[float] | None, device, transition_dt: float
    ) -> "MotionLibrary":
        """Library of shipped clip names (``walk``, ``trot``) or clip paths; no weights: the clips' own."""
        return cls([load_clip(n) for n in names], weights, device, transition_dt)

    def _build_tensors(self, clips: Sequence[MotionClip], w: np.ndarray) -> None:
        dev, f32 = self.device, torch.float32

        def frames(name: str) -> torch.Tensor:
            x = np.concatenate([getattr(c, name).reshape(c.num_frames, -1) for c in clips])
            return torch.as_tensor(x, dtype=f32, device=dev)

        self._frames = {name: frames(name) for name in _LERP_FIELDS + ("root_pos", "root_quat")}
        counts = np.array([c.num_frames for c in clips])
        self._start = torch.as_tensor(
            np.concatenate(([0], np.cumsum(counts)[:-1])), dtype=torch.long, device=dev
        )
        self._num_frames = torch.as_tensor(counts, dtype=torch.long, device=dev)
        self._dt = torch.as_tensor([c.dt for c in clips], dtype=f32, device=dev)
        self._duration = torch.as_tensor([c.duration for c in clips], dtype=f32, device=dev)
        self._loop = torch.as_tensor([c.loop for c in clips], dtype=torch.bool, device=dev)
        # Looping clips (AMP_for_hardware's EnableCycleOffsetPosition/Rotation): each cycle the root
        # advances by the first-to-last horizontal travel and turns by the first-to-last heading change.
        self._cycle_offset = torch.as_tensor(
            np.stack(
                [
                    np.r_[c.root_pos[-1, :2] - c.root_pos[0, :2], 0.0]
                    if c.loop and c.cycle_offset_pos
                    else np.zeros(3)
                    for c in clips
                ]
            ),
            dtype=f32,
            device=dev,
        )
        self._cycle_heading = torch.as_tensor(
            [cycle_heading(c) if c.loop and c.cycle_offset_rot else 0.0 for c in clips], dtype=f32, device=dev
        )
        self._first_pos = torch.as_tensor(np.stack([c.root_pos[0] for c in clips]), dtype=f32, device=dev)
        self._weights = torch.as_tensor(w / w.sum(), dtype=f32, device=dev)
        self._cdf = torch.cumsum(self._weights, 0)

    @property
    def joint_pos_bounds(self) -> tuple[torch.Tensor, torch.Tensor]:
        """Smallest and largest angle of each joint over every frame of every clip ([12] each)."""
        q = self._frames["joint_pos"]
        return q.min(0).values, q.max(0).values

    @property
    def weights(self) -> torch.Tensor:
        """Normalised sampling weight per clip [C]."""
        return self._weights

    @property
    def durations(self) -> torch.Tensor:
        return self._duration

    def sample_clips(self, n: int, generator: torch.Generator | None = None) -> torch.Tensor:
        """[n] clip indices drawn by weight, on the device (inverse CDF: capture-safe in CUDA graphs)."""
        return self._clips_at(torch.rand(n, device=self.device, generator=generator))

    def _clips_at(self, u: torch.Tensor) -> torch.Tensor:
        """Clip indices at uniforms ``u`` in [0, 1) by the weights' inverse CDF."""
        # searchsorted(cdf, u, right=True) as a count of the CDF's entries <= u: the same index for a
        # sorted CDF, in ops inductor fuses, where searchsorted is an outside call that keeps a CPU
        # package from placing its scratch buffers on the stack (core/cpu_aot.py, issue 30)
        return (self._cdf <= u[..., None]).sum(-1).clamp_max(self.num_clips - 1)

    def state_at(self, clip: torch.Tensor, time: torch.Tensor, first_cycle: bool = False) -> MotionState:
        """Interpolated states of clips at times (s); looping clips wrap, others clamp to their ends.

        ``first_cycle``: the caller's times lie in [0, duration), so no whole cycle is turned and the
        host check for one is skipped (a function under torch.compile cannot read a tensor on the host).
        """
        dur = self._duration[clip]
        loop = self._loop[clip]
        cycles = torch.where(loop, torch.floor(time / dur), torch.zeros_like(time))
        t = torch.where(loop, time - cycles * dur, time.clamp(min=0.0).minimum(dur))
        pos = t / self._dt[clip]
        # i1 never passes the last frame; a looping clip's last frame is its first pose again
        i0 = torch.floor(pos).long().clamp(max=self._num_frames[clip] - 2).clamp(min=0)
        alpha = (pos - i0).clamp(0.0, 1.0).unsqueeze(-1)
        a = self._start[clip] + i0
        b = a + 1
        fr = self._frames
        out = {name: torch.lerp(fr[name][a], fr[name][b], alpha) for name in _LERP_FIELDS}
        root_pos = torch.lerp(fr["root_pos"][a], fr["root_pos"][b], alpha)
        root_quat = slerp(fr["root_quat"][a], fr["root_quat"][b], alpha)
        # on the CPU a host check is free: times inside their first cycle (every reset state) need no turning
        if not first_cycle and (self.device.type != "cpu" or bool(cycles.any())):
            root_pos, root_quat = self._apply_cycles(clip, cycles, root_pos, root_quat)
        return MotionState(root_pos=root_pos, root_quat=root_quat, clip=clip, phase=t / dur, **out)

    def _apply_cycles(self, clip, cycles, root_pos, root_quat):
        """Root pose after ``cycles`` whole cycles: turned k*h about the first frame, moved by the travel."""
        k, h = cycles, self._cycle_heading[clip]
        psi = k * h
        c, s = torch.cos(psi), torch.sin(psi)
        rel = root_pos - self._first_pos[clip]
        turned = torch.stack((c * rel[:, 0] - s * rel[:, 1], s * rel[:, 0] + c * rel[:, 1], rel[:, 2]), -1)
        # sum_{i<k} Rz(i*h) d: the geometric series of rotations, |.| = sin(k h/2) / sin(h/2) (k when h = 0)
        half = torch.sin(h / 2)
        small = half.abs() < 1e-6
        gain = torch.where(small, k, torch.sin(k * h / 2) / torch.where(small, torch.ones_like(half), half))
        ang = (k - 1).clamp(min=0) * h / 2
        d = self._cycle_offset[clip]
        ca, sa = torch.cos(ang), torch.sin(ang)
        travel = gain.unsqueeze(-1) * torch.stack(
            (ca * d[:, 0] - sa * d[:, 1], sa * d[:, 0] + ca * d[:, 1], torch.zeros_like(k)), -1
        )
        yaw = torch.stack(
            (torch.cos(psi / 2), torch.zeros_like(psi), torch.zeros_like(psi), torch.sin(psi / 2)), -1
        )
        return self._first_pos[clip] + turned + travel, quat_mul(yaw, root_quat)

    def sample_times(
        self, clip: torch.Tensor, margin: float = 0.0, generator: torch.Generator | None = None
    ) -> torch.Tensor:
        """Uniform times in each clip; non-looping clips leave ``margin`` s at the end."""
        dur = self._duration[clip]
        span = torch.where(self._loop[clip], dur, dur - margin)
        return torch.rand(clip.shape, device=self.device, generator=generator) * span

    def sample_reset_states(self, n: int, generator: torch.Generator | None = None) -> MotionState:
        """Reference states for resets: random clip (by weight), random phase."""
        clip = self.sample_clips(n, generator)
        return self.state_at(clip, self.sample_times(clip, 0.0, generator))

    def reset_states_at(self, u_clip: torch.Tensor, u_phase: torch.Tensor) -> MotionState:
        """:meth:`sample_reset_states` from its [n] uniforms (clips, then phases, the order it draws them);
        no draws and no host reads (the env's reset compiles it)."""
        clip = self._clips_at(u_clip)
        # a phase in [0, 1) of a whole clip is a time in [0, duration): the first cycle
        return self.state_at(clip, u_phase * self._duration[clip], first_cycle=True)

    def features(self, state: MotionState) -> torch.Tensor:
        """AMP features [n, F] of states (base height = root z above flat ground)."""
        return AMP_LAYOUT.build(
            base_height=state.root_pos[:, 2],
            base_lin_vel=state.base_lin_vel,
            base_ang_vel=state.base_ang_vel,
            joint_pos=state.joint_pos,
            joint_vel=state.joint_vel,
            foot_pos=state.foot_pos,
        )

    def sample_amp_transitions(
        self, n: int, generator: torch.Generator | None = None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Expert pairs (s [n, F], s' [n, F]) with s' ``transition_dt`` after s, same clip."""
        clip = self.sample_clips(n, generator)
        t = self.sample_times(clip, self.transition_dt, generator)
        s = self.features(self.state_at(clip, t))
        s_next = self.features(self.state_at(clip, t + self.transition_dt))
        return s, s_next


class ExpertBuffer:
    """Pre-loaded expert AMP pairs on the device (the paper pre-loads 2e7), sampled without host sync."""

    def __init__(self, library: MotionLibrary, size: int, seed: int | None = None, chunk: int = 1_000_000):
        if size < 1:
            raise ValueError(f"expert buffer: size must be >= 1, got {size}")
        self.device = library.device
        self.size = int(size)
        # a seeded generator on the device makes the pre-loaded data and the batches reproducible
        self.generator = torch.Generator(device=self.device)
        if seed is not None:
            self.generator.manual_seed(int(seed))
        else:
            self.generator.seed()
        dim = AMP_LAYOUT.dim
        self.s = torch.empty(self.size, dim, device=self.device)
        self.s_next = torch.empty(self.size, dim, device=self.device)
        for start in range(0, self.size, chunk):
            stop = min(start + chunk, self.size)
            self.s[start:stop], self.s_next[start:stop] = library.sample_amp_transitions(
                stop - start, self.generator
            )

    def sample(self, n: int) -> tuple[torch.Tensor, torch.Tensor]:
        """A batch of n pairs drawn uniformly with replacement."""
        idx = torch.randint(self.size, (n,), device=self.device, generator=self.generator)
        return self.s[idx], self.s_next[idx]

    __call__ = sample
