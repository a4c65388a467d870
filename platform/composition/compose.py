"""Override parsing, seed ranges, sweep expansion and config composition (Hydra compose API)."""

from __future__ import annotations

import itertools
import re

from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.errors import HydraException
from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from ampbench.composition import schema
from ampbench.core.errors import UserError
from ampbench.core.paths import CONFIG_DIR

# A range is ``key=A..B`` with two bare words; anything else holding ``..`` (``../x``,
# ``runs/a..b/c``) is a path and left alone.
_RANGE = re.compile(r"^(?P<key>[\w.]+)=(?P<a>[+-]?\w+)\.\.(?P<b>[+-]?\w+)$")
# keys whose values are paths or names: quoted for Hydra's lexer when they hold '=', spaces, ...
PATH_KEYS = ("init_from", "experiment", "runs_dir", "run_name")
_BARE = re.compile(r"^[\w./\\:+@-]*$")
MAX_JOBS_DEFAULT = 1000


def expand_ranges(overrides: list[str]) -> list[str]:
    """Turn ``key=A..B`` (inclusive integer range) into Hydra's sweep syntax ``key=A,...,B``.

    A range longer than ``run.max_jobs`` (default 1000; an override may raise it) is refused:
    a typo such as ``seed=0..10000000`` would otherwise plan ten million runs.
    """
    cap = _max_jobs(overrides)
    out = []
    for ov in map(quote_path_values, overrides):
        m = _RANGE.match(ov)
        if not m:
            out.append(ov)
            continue
        key, a, b = m["key"], m["a"], m["b"]
        try:
            lo, hi = int(a), int(b)
        except ValueError:
            raise UserError(f"bad range {ov!r}: {key}=A..B needs integers A <= B") from None
        if lo > hi:
            raise UserError(f"bad range {ov!r}: start {lo} is greater than end {hi}")
        if hi - lo + 1 > cap:
            raise UserError(
                f"range {ov!r} makes {hi - lo + 1} runs, more than run.max_jobs={cap} "
                "(pass run.max_jobs=N to allow more)"
            )
        out.append(f"{key}=" + ",".join(str(i) for i in range(lo, hi + 1)))
    return out


def _max_jobs(overrides: list[str]) -> int:
    for ov in overrides:
        if ov.startswith("run.max_jobs="):
            try:
                return max(1, int(ov.split("=", 1)[1]))
            except ValueError:
                raise UserError(f"{ov}: run.max_jobs must be an integer") from None
    return MAX_JOBS_DEFAULT


def quote_path_values(ov: str) -> str:
    """``init_from=runs/a/seed=0`` -> ``init_from='runs/a/seed=0'``: a path may hold characters
    Hydra's override lexer reads as syntax ('=', spaces, brackets); interpolations stay refused."""
    key, sep, value = ov.partition("=")
    if not sep or key.lstrip("+~") not in PATH_KEYS or _BARE.match(value) or value[:1] in "'\"":
        return ov
    if "${" in value:
        raise UserError(f"{ov}: interpolations (${{...}}) are not allowed in {key.lstrip('+~')}")
    quote = "'" if "'" not in value else '"'
    if quote in value:
        raise UserError(f"{ov}: a {key} holding both quote characters cannot be passed; rename the folder")
    return f"{key}={quote}{value}{quote}"


def split_sweeps(overrides: list[str]) -> tuple[list[str], list[str], list[list[str]]]:
    """(fixed overrides, swept keys, one override list per job) from Hydra's override grammar."""
    try:
        parsed = OverridesParser.create().parse_overrides(overrides)
    except HydraException as e:
        raise UserError(
            f"bad override: {_one_line(e)} (quote values holding spaces, '=', brackets "
            "or commas that are not a sweep: key='a value')"
        ) from None
    fixed, swept_keys, choices = [], [], []
    for ov, text in zip(parsed, overrides):
        if ov.is_sweep_override():
            key = ov.get_key_element()
            swept_keys.append(key)
            choices.append([f"{key}={v}" for v in ov.sweep_string_iterator()])
        else:
            fixed.append(text)
    jobs = [fixed + list(combo) for combo in itertools.product(*choices)] if choices else [fixed]
    return fixed, swept_keys, jobs


def compose_run(overrides: list[str]) -> DictConfig:
    """Compose the run config for one job; bad groups, keys or types raise UserError."""
    from ampbench.core.plugins import load_plugins

    load_plugins()
    schema.register()
    GlobalHydra.instance().clear()
    try:
        with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base=None):
            cfg = compose(config_name="config", overrides=overrides)
        _refuse_interpolated_names(cfg)
        OmegaConf.resolve(cfg)
        OmegaConf.to_object(cfg)  # instantiates the dataclasses: type checks of every node
    except (HydraException, OmegaConfBaseException, ValueError) as e:
        raise UserError(_explain(e, overrides) or f"bad config: {_one_line(e)}") from None
    finally:
        GlobalHydra.instance().clear()
    from ampbench.composition.validate import check_run_config

    check_run_config(cfg)  # sizes, ranges, names, device, env id: before any folder exists
    return cfg


def override_files(overrides: list[str]) -> list[str]:
    """The per-combination override files a job's config applied, in Hydra's merge order.

    Those are the options of the groups named ``*_overrides`` (``algo_overrides/sac_amp.yaml``,
    ``scale_overrides/cpu_sac_amp.yaml``, ...): chosen by other groups' options, not by name on
    the command line, so ``--cfg job`` and meta.json say which ones a run got.
    """
    gh = GlobalHydra.instance()
    if gh.is_initialized():  # inside Hydra's job (hydra_job): its loader has the job's search path
        return _override_files(gh.config_loader(), overrides)
    from ampbench.core.plugins import load_plugins

    load_plugins()
    schema.register()
    try:
        with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base=None):
            return _override_files(GlobalHydra.instance().config_loader(), overrides)
    except HydraException as e:
        raise UserError(f"bad config: {_one_line(e)}") from None
    finally:
        GlobalHydra.instance().clear()


def _override_files(loader, overrides: list[str]) -> list[str]:
    from hydra.types import RunMode

    defaults = loader.compute_defaults_list("config", list(overrides), RunMode.RUN).defaults
    return [
        f"{d.config_path}.yaml"
        for d in defaults
        if d.config_path and not d.is_self and d.config_path.split("/", 1)[0].endswith("_overrides")
    ]


def _refuse_interpolated_names(cfg: DictConfig) -> None:
    """``experiment=${oc.env:HOME}`` would become a path outside runs_dir once resolved."""
    for key in ("experiment", "run_name"):
        raw = OmegaConf.to_container(cfg, resolve=False).get(key)
        if isinstance(raw, str) and "${" in raw:
            raise UserError(f"{key}={raw}: interpolations are not allowed in run names")


_MISSING_OPTION = re.compile(r"Could not find '(?P<group>[\w/]+)/(?P<name>[^']+)'")
_MISSING_KEY = re.compile(r"Could not override '(?P<key>[\w.]+)'")
# keys that moved to their one home: the old spelling fails, naming the new key
MOVED_KEYS = {"algo.num_envs": "env.num_envs", "algo.replay_capacity": "replay.capacity"}


def _explain(e: BaseException, overrides: list[str]) -> str | None:
    """A wrong group option: every option and the closest; a wrong key: the closest existing key
    (instead of Hydra's list cut after a few lines and its misleading ``+key`` hint)."""
    import difflib

    text = str(e)
    m = _MISSING_OPTION.search(text)
    if m:
        group, name = m["group"], m["name"]
        options = sorted(p.stem for p in (CONFIG_DIR / group).glob("*.yaml"))
        options += sorted(n for n in _plugin_options(group) if n not in options)
        close = difflib.get_close_matches(name, options, n=1)
        hint = f" (did you mean {group}={close[0]}?)" if close else ""
        return f"{group}={name}: there is no option {group}/{name}; choose one of {', '.join(options)}{hint}"
    m = _MISSING_KEY.search(text)
    if m and m["key"] in MOVED_KEYS:
        old, new = m["key"], MOVED_KEYS[m["key"]]
        value = next((o.split("=", 1)[1] for o in overrides if o.lstrip("+~").startswith(old + "=")), "N")
        return f"{old}: no such config key (it is {new} now: {new}={value})"
    if m:
        key = m["key"]
        parent, _, leaf = key.rpartition(".")
        try:
            cfg = compose_run([o for o in overrides if not o.lstrip("+~").startswith(key + "=")])
        except UserError:
            return None
        node = OmegaConf.select(cfg, parent) if parent else cfg
        keys = [str(k) for k in node.keys()] if isinstance(node, DictConfig) else []
        close = difflib.get_close_matches(leaf, keys, n=1)
        hint = (
            f"did you mean {parent + '.' if parent else ''}{close[0]}?"
            if close
            else f"keys there: {', '.join(keys[:30])}"
        )
        return f"{key}: no such config key ({hint})"
    return None


def _plugin_options(group: str) -> list[str]:
    """Options of a group that plugins registered in Hydra's ConfigStore (schemas left out)."""
    from hydra.core.config_store import ConfigStore

    repo = ConfigStore.instance().repo.get(group.split("/")[0], {})
    return [
        k.removesuffix(".yaml")
        for k in repo
        if isinstance(k, str) and not k.endswith("_schema.yaml") and k.endswith(".yaml")
    ]


def _one_line(e: BaseException) -> str:
    """Hydra and OmegaConf errors span several lines and chain causes; keep what names the problem."""
    lines: list[str] = []
    while e is not None:
        lines += [ln.strip() for ln in str(e).splitlines() if ln.strip()]
        e = e.__cause__
    skip = ("full_key:", "object_type", "reference_type")
    keep = list(dict.fromkeys(ln for ln in lines if not ln.startswith(skip)))
    full_key = next((ln.split(":", 1)[1].strip() for ln in lines if ln.startswith("full_key:")), "")
    msg = " ".join(keep[:6]) if keep else "invalid config"
    return f"{msg} (key: {full_key})" if full_key and full_key not in msg else msg
