"""`ampbench motions build|show|retarget|import|export`: reference motion clips for the Go2."""

from __future__ import annotations

import argparse
from pathlib import Path

NAME = "motions"
HELP = "build the shipped reference clips, plot/record a clip, retarget mocap, import/export motion files"
DESCRIPTION = """Reference motions (docs/motions.md).

  ampbench motions build                       regenerate the shipped walk/trot clips
  ampbench motions show walk --out figs/       joint-angle + foot-contact PNGs and an .rrd
  ampbench motions retarget dog.bvh --mapping map.yaml --out my_clip.npz
  ampbench motions import trot.json --out trot.npz   AMP_for_hardware JSON -> Go2 clip (toe check)
  ampbench motions export walk --format amp_hardware --out walk.json
"""


def add_arguments(p: argparse.ArgumentParser) -> None:
    sub = p.add_subparsers(dest="motions_command", metavar="<action>", required=True)
    b = sub.add_parser("build", help="regenerate the shipped clips (same bytes every time)")
    b.add_argument("--out", type=Path, default=None, help="output folder (default: the package's clips/)")
    s = sub.add_parser("show", help="joint-angle and foot-contact PNGs and a rerun .rrd of a clip")
    s.add_argument("clip", help="shipped clip name (walk, trot) or a Go2 motion clip .npz")
    s.add_argument("--out", type=Path, default=Path("."), help="output folder (default: .)")
    s.add_argument("--no-rrd", action="store_true", help="skip the rerun recording")
    r = sub.add_parser("retarget", help="retarget a keypoint clip (.npz) or BVH mocap to a Go2 clip")
    r.add_argument("input", type=Path, help="keypoint clip .npz or .bvh file")
    r.add_argument("--out", type=Path, required=True, help="Go2 motion clip .npz to write")
    r.add_argument(
        "--mapping", type=Path, default=None, help="BVH joint-name mapping (yaml; needed for .bvh)"
    )
    r.add_argument("--name", default=None, help="clip name (default: the output file's stem)")
    r.add_argument("--no-loop", action="store_true", help="BVH: the clip does not loop")
    i = sub.add_parser(
        "import", help="AMP_for_hardware motion file (JSON) -> Go2 clip .npz, with the toe check"
    )
    i.add_argument(
        "input", type=Path, help="AMP_for_hardware motion file (.json, or .txt as in its repository)"
    )
    i.add_argument("--out", type=Path, required=True, help="Go2 motion clip .npz to write")
    i.add_argument("--name", default=None, help="clip name (default: the output file's stem)")
    e = sub.add_parser("export", help="write a clip as an AMP_for_hardware motion file (JSON)")
    e.add_argument("clip", help="shipped clip name (walk, trot), a Go2 clip .npz or a motion file")
    e.add_argument("--format", choices=["amp_hardware"], default="amp_hardware", help="output format")
    e.add_argument("--out", type=Path, required=True, help="file to write (.json)")


def _build(args) -> int:
    from ampbench.envs.motions.build import build_all
    from ampbench.envs.motions.library import CLIP_DIR, load_clip

    for path in build_all(args.out or CLIP_DIR):
        clip = load_clip(str(path))
        print(
            f"{path}: {clip.num_frames} frames, {clip.duration:.3f} s, "
            f"{clip.mean_forward_speed:.3f} m/s, {int(clip.ik_clamped.sum())} IK targets clamped"
        )
    return 0


def _show(args) -> int:
    from ampbench.envs.motions.library import load_clip
    from ampbench.envs.motions.show import show

    paths = show(load_clip(args.clip), args.out, rrd=not args.no_rrd)
    for path in paths:
        print(path)
    if not args.no_rrd and not any(p.suffix == ".rrd" for p in paths):
        print("no .rrd written: rerun-sdk is not installed or RERUN=off disables it")
    return 0


def _retarget(args) -> int:
    from ampbench.envs.motions.clip import KeypointClip
    from ampbench.envs.motions.retarget import RetargetConfig, retarget

    if args.input.suffix.lower() == ".bvh":
        from ampbench.envs.motions.bvh import load_bvh, load_mapping

        if args.mapping is None:
            raise ValueError(
                f"{args.input}: a BVH needs --mapping (joint names per leg, see docs/motions.md)"
            )
        mapping = load_mapping(args.mapping)
        keypoints = load_bvh(args.input, mapping, loop=not args.no_loop)
        cfg = mapping.retarget
    else:
        keypoints = KeypointClip.load(args.input)
        cfg = RetargetConfig()
    clip = retarget(keypoints, cfg, args.name or args.out.stem)
    clip.save(args.out)
    print(
        f"{args.out}: {clip.num_frames} frames, {clip.duration:.3f} s, {clip.mean_forward_speed:.3f} m/s, "
        f"{int(clip.ik_clamped.sum())} of {clip.ik_clamped.size} leg targets clamped"
    )
    return 0


def _import(args) -> int:
    import sys

    from ampbench.envs.motions.amp_hardware import read_amp_hardware

    if args.out.suffix != ".npz":
        raise ValueError(f"{args.out}: --out must be a .npz file")
    clip, check = read_amp_hardware(args.input, name=args.name or args.out.stem)
    clip.save(args.out)
    print(
        f"{args.out}: {clip.num_frames} frames, {clip.duration:.3f} s, {clip.mean_forward_speed:.3f} m/s, "
        f"LoopMode {'Wrap' if clip.loop else 'Clamp'}, MotionWeight {clip.weight:g}"
    )
    print(check.summary())
    if not check.ok:
        print(f"warning: {check.warning(str(args.input))}", file=sys.stderr)
    return 0


def _export(args) -> int:
    from ampbench.envs.motions.amp_hardware import write_amp_hardware
    from ampbench.envs.motions.library import load_clip

    clip = load_clip(args.clip)
    write_amp_hardware(clip, args.out)
    print(
        f"{args.out}: {clip.num_frames} frames, FrameDuration {clip.dt:.6g} s, "
        f"LoopMode {'Wrap' if clip.loop else 'Clamp'}, MotionWeight {clip.weight:g}"
    )
    return 0


def main(args: argparse.Namespace) -> int:
    from ampbench.core.errors import UserError

    actions = {"build": _build, "show": _show, "retarget": _retarget, "import": _import, "export": _export}
    try:
        return actions[args.motions_command](args)
    except ValueError as e:
        raise UserError(str(e)) from None
