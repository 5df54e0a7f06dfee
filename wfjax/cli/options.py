"""Every option of ``wfjax-train`` and ``wfjax-evaluate``, listed from its one definition.

The definitions are the dataclass fields of :mod:`wfjax.core.schema` (run, session, learner, loop,
methods, checkpoint, distributed, evaluation) and of :mod:`wfjax.envs.options` (``task.env`` of
each env): name, type, default, allowed values and a one-line ``help`` in the field's metadata.
From them this module

* registers hydra configs of their keys (:func:`register`): ``configs/config.yaml`` and the group
  files name them in their defaults lists, so that the YAML files hold only choices and task values,
  never a default (a key is null where its value is layered: command line, then the task's
  ``per_method`` entry, then the task, then the schema default; :func:`sections`);
* prints ``--help`` (every option with its default or, for the chosen task and method, the value it
  resolves to) and ``--cfg`` (the resolved configuration);
* writes the configuration reference ``docs/configuration.md``:
  ``python -m wfjax.cli.options --markdown > docs/configuration.md`` (tests/test_options.py fails
  when the committed file is stale).

Nothing here imports JAX or MuJoCo.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import re
import sys
from pathlib import Path
from typing import NamedTuple

from ..core import schema
from ..core.schema import (CheckpointConfig, ConfigError, DistributedConfig, EvalConfig, LearnerConfig, LogConfig, LoopConfig,
                           METHODS, RunConfig, Session)
from ..envs.options import PHYSICS, TASK_OPTIONS, defaults as env_defaults, option_fields


def _config_dir() -> Path:
    """``configs/`` at the top of a checkout (what a user reads and edits), else the copy the wheel
    ships as ``wfjax/configs`` (pyproject.toml maps the one into the other)."""
    root = Path(__file__).resolve().parents[2]
    if (root / "pyproject.toml").is_file() and (root / "configs" / "config.yaml").is_file():
        return root / "configs"
    return Path(__file__).resolve().parents[1] / "configs"


CONFIG_DIR = _config_dir()


def choices(group: str) -> list[str]:
    """The choices of a config group (``method``, ``task``): its YAML files, less the ``_`` ones
    (shared blocks that the choices include)."""
    return sorted(p.stem for p in (CONFIG_DIR / group).glob("*.yaml") if not p.stem.startswith("_"))


# -- the hydra configs of the keys -------------------------------------------------------------------
# options whose value is layered (null in the composed config: not given; the task or the schema fills it)
LAYERED = (RunConfig, LearnerConfig, LoopConfig, *METHODS.values())
NOT_KEYS = {LearnerConfig: ("grad_clip", "trace_max"), LoopConfig: ("episodes", "env_steps")}  # set from other sections


def _keys(cls) -> dict:
    """The keys of section ``cls`` as the composed config holds them: null where layered, else the default."""
    skip = NOT_KEYS.get(cls, ())
    return {f.name: None if cls in LAYERED else _yaml_value(f.default) for f in dataclasses.fields(cls)
            if f.name not in skip}


def _yaml_value(v):
    return [_yaml_value(x) for x in v] if isinstance(v, (tuple, list)) else v


# the run-time sections of a training config (``<name>.<key>=``; not layered, not part of config.yaml):
# a new one is a Section of wfjax.core.schema added here (its keys, --help and the docs follow)
RUNTIME_SECTIONS = {"checkpoint": CheckpointConfig, "distributed": DistributedConfig, "log": LogConfig}


def method_sweep_keys() -> tuple[str, ...]:
    """The keys of ``sweep.method``: every method's sweepable options (:func:`wfjax.core.schema.sweepable`)."""
    return tuple(dict.fromkeys(k for cls in METHODS.values() for k in schema.sweepable(cls)))


def train_keys() -> dict:
    """Every key of a training config but the method's and the task's (``configs/config.yaml``)."""
    return {**_keys(RunConfig), **_keys(Session), "learner": _keys(LearnerConfig),
            "sweep": {**dict.fromkeys(LearnerConfig.SWEEPABLE), "method": dict.fromkeys(method_sweep_keys())},
            "loop": _keys(LoopConfig),
            **{name: _keys(cls) for name, cls in RUNTIME_SECTIONS.items()}}


@functools.cache
def register() -> None:
    """Store the key configs in hydra's ConfigStore: ``wfjax_options`` (configs/config.yaml),
    ``evaluate_options`` (configs/evaluate.yaml), ``method/<Class>`` (configs/method/*.yaml) and
    ``task/<Options class>`` (the ``env`` block of configs/task/*.yaml)."""
    from hydra.core.config_store import ConfigStore

    cs = ConfigStore.instance()
    cs.store(name="wfjax_options", node=train_keys())
    cs.store(name="evaluate_options", node=_keys(EvalConfig))
    for name, cls in METHODS.items():
        cs.store(group="method", name=cls.__name__, node={"name": name, **_keys(cls)})
    for cls in set(TASK_OPTIONS.values()):
        cs.store(group="task", name=cls.__name__, node={"env": env_defaults(cls)})


def check_task(name: str) -> None:
    """A ``task=`` choice: a task YAML file's name, or a plug-in task (``module:Class`` or an entry point
    of group ``wfjax.tasks``, :mod:`wfjax.envs`), whose task section (:func:`wfjax.envs.task_section`)
    is then registered under that name in hydra's config store (group ``task``), so that ``task=`` and
    ``task.env.<key>=`` compose as for a built-in task. Anything else is a one-line ConfigError."""
    if name in choices("task"):
        return
    from hydra.core.config_store import ConfigStore

    from ..envs import task_section

    try:
        section = task_section(name)
    except ValueError as e:
        raise ConfigError(str(e)) from None
    ConfigStore.instance().store(group="task", name=name, node=section)


def check_choices(overrides: list[str]) -> None:
    """``method=`` / ``task=`` among ``overrides`` name a choice (:func:`check_task`: a task file or a
    plug-in task); anything else is a one-line ConfigError."""
    for arg in overrides:
        key, _, value = arg.partition("=")
        key = key.lstrip("+~")
        if key == "task":
            check_task(value)
        elif key == "method" and value not in choices(key):
            raise ConfigError(f"unknown {key} {value!r}; choose one of {', '.join(choices(key))}")


def hydra_compose(config_name: str, overrides: list[str]) -> dict:
    """``configs/<config_name>.yaml`` composed with ``overrides`` into a plain dict (hydra's errors
    pass through)."""
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    register()
    with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
        return OmegaConf.to_container(compose(config_name=config_name, overrides=overrides), resolve=True)


# -- the sections of a composed config ------------------------------------------------------------
class Sections(NamedTuple):
    """The typed sections of a composed training config (every default filled in; the env is not built)."""

    run: RunConfig
    session: Session
    method: schema.MethodConfig
    learner: LearnerConfig
    loop: LoopConfig  # microbatch may still be "auto" (wfjax.cli.config.build resolves it against the env)
    task: dict  # the task's block (name, env, bf, ...)


def sections(cfg: dict, session: Session | None = None) -> Sections:
    """Each value the first that is not null of: the command line / config file, the task's
    ``per_method`` entry, the task's own section, the default of :mod:`wfjax.core.schema`.
    ``session``: the config's :class:`Session` where the caller has parsed it already (each section
    is parsed once per command)."""
    method, task = dict(cfg["method"]), dict(cfg["task"])
    per = dict((task.get("per_method") or {}).get(method.get("name")) or {})
    run = RunConfig.layered(cfg, {k: task.get(k) for k in ("seeds", "episodes", "chunk")})
    schema._check(run.physics in PHYSICS, f"physics must be {schema.alternatives(PHYSICS)}, got {run.physics!r}")
    session = Session.from_mapping(cfg) if session is None else session
    mcfg = schema.method_config(method.get("name"), method, per)
    learner = LearnerConfig.layered(cfg.get("learner"), per, task.get("learner"), grad_clip=mcfg.grad_clip,
                                    trace_max=mcfg.trace_max)
    loop = LoopConfig.layered(cfg.get("loop"), {"sync_actions": task.get("sync_actions")}, episodes=run.episodes,
                              env_steps=run.env_steps)
    return Sections(run=run, session=session, method=mcfg, learner=learner, loop=loop, task=task)


def resolved(cfg: dict) -> dict:
    """The composed config with every null its value resolved (``--cfg``): the top-level options,
    learner, sweep, loop, checkpoint, distributed, method and task (name, env, bf)."""
    s = sections(cfg)
    task = s.task
    return {**s.run.as_dict(), **s.session.as_dict(), "learner": s.learner.schedule(),
            "sweep": given_sweep(cfg), "loop": s.loop.as_dict(),
            **{name: cls.from_mapping(cfg.get(name)).as_dict() for name, cls in RUNTIME_SECTIONS.items()},
            "method": {"name": s.method.name, **s.method.as_dict()},
            "task": {"name": task["name"], "env": dict(task.get("env") or {}), "bf": task.get("bf")}}


def given_sweep(cfg: dict) -> dict:
    """The swept keys of a composed config, flat (``tau0``, ``method.sigma0``), as a run's config.yaml holds them."""
    out = {}
    for k, v in (cfg.get("sweep") or {}).items():
        if k == "method" and (v is None or isinstance(v, dict)):
            out.update({f"method.{mk}": mv for mk, mv in (v or {}).items() if mv is not None})
        elif v is not None:
            out[k] = v
    return out


# -- the table of options ---------------------------------------------------------------------------
class Option(NamedTuple):
    key: str  # as given on the command line (learner.tau0)
    type: str
    default: object
    choices: tuple | None
    help: str


def _options(cls, prefix: str = "", skip=()) -> list[Option]:
    out = []
    for f in dataclasses.fields(cls):
        if f.name in skip or not f.metadata.get("help"):
            continue
        default = None if f.default is dataclasses.MISSING else f.default
        choices = PHYSICS if (cls, f.name) == (RunConfig, "physics") else f.metadata.get("choices")
        out.append(Option(prefix + f.name, type_text(str(f.type)), default, choices, f.metadata["help"]))
    return out


def _first_line(doc: str | None) -> str:
    """The first sentence of a docstring, on one line (reST's ``x`` as Markdown's `x`)."""
    text = " ".join((doc or "").strip().split("\n\n")[0].split()).replace("``", "`")
    return re.split(r"\.\s+(?=[A-Z])", text)[0].rstrip(".") + "."


def train_groups(method: str | None = None, task: str | None = None) -> list[tuple[str, str, list[Option]]]:
    """(title, description, options) of every section of a training config; ``method`` / ``task``:
    only that method's and that task's env options (None: every method's and env's)."""
    groups = [("run", "top level: the batch of learners, devices, physics (`seeds=10`)",
               _options(RunConfig)),
              ("session", "top level: where a run goes and how this invocation trains it; may change on resume",
               _options(Session)),
              ("learner", "Peng's Q(λ) (eq. 1) and exploration (eq. 18) (`learner.tau0=0.1`)",
               _options(LearnerConfig, "learner.", NOT_KEYS[LearnerConfig])),
              ("sweep", "a list of values of a learner option (or of a method's sweepable option): a grid × seeds "
               "trained as one batch (`sweep.alpha0=[0.3,0.5]`, `sweep.method.sigma0=[0.3,1.0]`)",
               [Option(f"sweep.{k}", "float or list of float", None, None, f"values of learner.{k} (null: not swept)")
                for k in LearnerConfig.SWEEPABLE]
               + [Option(f"sweep.method.{k}", "float or list of float", None, None,
                         f"values of method.{k} (method={', '.join(n for n, c in METHODS.items() if k in schema.sweepable(c))}; "
                         "null: not swept)")
                  for k in method_sweep_keys() if method is None or k in schema.sweepable(METHODS[method])]),
              ("loop", "the training loop (`loop.sync_actions=false`)",
               _options(LoopConfig, "loop.", NOT_KEYS[LoopConfig])),
              *((name, _first_line(cls.__doc__), _options(cls, f"{name}.")) for name, cls in RUNTIME_SECTIONS.items())]
    for name, cls in METHODS.items():
        if method in (None, name):
            groups.append((f"method={name}", _first_line(cls.__doc__), _options(cls, "method.")))
    seen = set()
    for name, cls in TASK_OPTIONS.items():
        if task in (None, name) and cls not in seen:
            seen.add(cls)
            tasks = [t for t, c in TASK_OPTIONS.items() if c is cls]
            groups.append((f"task.env ({', '.join(tasks)})", _first_line(cls.__doc__),
                           [Option("task.env." + f.name, type_text(str(f.type)), f.default, f.metadata.get("choices"),
                                   f.metadata["help"]) for f in option_fields(cls)]))
    if task is not None and task not in TASK_OPTIONS:  # a plug-in task (wfjax.envs): its Options or keywords
        plugin = _plugin_group(task)
        groups += [plugin] if plugin[2] else []
    return groups


def _plugin_group(task: str) -> tuple[str, str, list[Option]]:
    """The ``task.env`` options of plug-in task ``task``: its ``Options`` fields (their help) or its
    constructor keywords (:func:`wfjax.envs.env_options`)."""
    from ..envs import env_class, env_options, options_class

    cls = env_class(task)
    oc = options_class(cls)
    helps = {f.name: f.metadata.get("help") for f in dataclasses.fields(oc)} if oc else {}
    opts = [Option("task.env." + k, type_text(getattr(t, "__name__", None) or str(t or "any")), d, None,
                   helps.get(k) or f"keyword of {cls.__name__}") for k, (t, d) in env_options(cls).items()]
    return f"task.env ({task})", _first_line(cls.__doc__), opts


def evaluate_groups() -> list[tuple[str, str, list[Option]]]:
    return [("evaluate", "wfjax-evaluate / scripts/evaluate.py (`run=<run dir> episodes=10`)", _options(EvalConfig))]


def show(v) -> str:
    """A value as it is written on the command line / in YAML."""
    if v is None:
        return "null"
    if isinstance(v, bool):
        return str(v).lower()
    if isinstance(v, float) and math.isinf(v):
        return "inf" if v > 0 else "-inf"
    if isinstance(v, (tuple, list)):
        return "[" + ", ".join(show(x) for x in v) + "]"
    return str(v)


# -- --help and --cfg -------------------------------------------------------------------------------
CHOSEN = ("method", "task")


def _resolved_values(cfg: dict) -> dict[str, object]:
    """``key -> value`` of every option of a composed training config, resolved."""
    r = resolved(cfg)
    flat = {}

    def walk(tree, prefix):
        for k, v in tree.items():
            if isinstance(v, dict) and k != "bf":
                walk(v, f"{prefix}{k}.")
            else:
                flat[prefix + k] = v
    walk({k: v for k, v in r.items() if k != "sweep"}, "")
    for section in RUNTIME_SECTIONS:  # not layered: the values as given (null is a value)
        walk({section: cfg.get(section) or {}}, "")
    flat.update({k: cfg.get(k) for k in Session.keys() if k in cfg})
    return flat


def help_text(command: str, argv: list[str]) -> str:
    """``--help`` of ``wfjax-train`` (``command`` "train") or ``wfjax-evaluate`` ("evaluate"):
    every option by section with its default and meaning; for training, given ``task=`` /
    ``method=`` (or any override), the values they resolve to."""
    overrides = [a for a in argv if "=" in a and not a.startswith("-")]
    check_choices(overrides)
    if command == "evaluate":
        head = ("usage: wfjax-evaluate run=<run dir> [key=value ...]   (python scripts/evaluate.py ...)\n"
                "Evaluates a run's checkpoint (greedy, optionally Boltzmann) and writes evaluation.json.\n"
                "  --help        this list        --cfg [job]   print the resolved options and exit")
        values = {k: v for k, v in hydra_compose("evaluate", overrides).items()}
        return _format(head, evaluate_groups(), values, None)
    cfg = hydra_compose("config", overrides)
    method, task = cfg["method"]["name"], cfg["task"]["name"]
    head = ("usage: wfjax-train [key=value ...]   (python scripts/train.py ...)\n"
            "Trains DCOB / WF-DCOB / wire-fitting / NAC learners; hydra-style overrides, configs in configs/.\n"
            "  --help [task=T method=M ...]   this list, with the values those choices resolve to\n"
            "  --cfg [job]                    print the resolved config and exit\n\n"
            f"choices: method={method} (of {', '.join(choices('method'))}), "
            f"task={task} (of {', '.join(choices('task'))})\n"
            "value: for these choices (task values override the defaults; [default: ...] marks them); "
            "docs/configuration.md lists every method and env")
    return _format(head, train_groups(method, task), _resolved_values(cfg), cfg)


def _format(head: str, groups, values: dict, cfg: dict | None) -> str:
    lines = [head]
    for title, desc, opts in groups:
        lines += ["", f"{title}: {desc}"]
        width = min(max(len(o.key) + 1 + len(show(values.get(o.key, o.default))) for o in opts), 36)
        for o in opts:
            value = values.get(o.key, o.default)
            if o.key.startswith("sweep."):
                value = given_sweep(cfg or {}).get(o.key[6:])
            text = o.help + (f" [{'|'.join(show(c) for c in o.choices)}]" if o.choices else "")
            if show(value) != show(o.default) and not o.key.startswith("sweep."):
                text += f" [default: {show(o.default)}]"
            lines.append(f"  {o.key}={show(value):<{max(width - len(o.key) - 1, 0)}}  {text}")
    return "\n".join(lines)


def cfg_text(command: str, argv: list[str]) -> str:
    """``--cfg`` / ``--cfg job``: the resolved config (YAML) of the overrides."""
    import yaml

    overrides = [a for a in argv if "=" in a and not a.startswith("-")]
    check_choices(overrides)
    if command == "evaluate":
        tree = {k: v for k, v in hydra_compose("evaluate", overrides).items()}
        for f in dataclasses.fields(EvalConfig):
            if tree.get(f.name) is None and f.name != "run":
                tree[f.name] = _yaml_value(f.default)
    else:
        tree = resolved(hydra_compose("config", overrides))
    class Dumper(yaml.SafeDumper):  # sections as blocks, lists on one line
        pass

    Dumper.add_representer(list, lambda d, v: d.represent_sequence("tag:yaml.org,2002:seq", v, flow_style=True))
    return yaml.dump(tree, Dumper=Dumper, sort_keys=False, allow_unicode=True).rstrip()


# -- docs/configuration.md ---------------------------------------------------------------------------
def _cell(text: str) -> str:
    """Text for a Markdown table cell (``|`` and HTML's ``<``/``>`` escaped)."""
    return text.replace("|", "\\|").replace("<", "&lt;").replace(">", "&gt;")


TYPE_WORDS = {"tuple[float, ...]": "list of float", "tuple[tuple[float, float], ...]": "list of [float, float]",
              "tuple[float, float]": "[float, float]", "Any": "str or null"}


def type_text(annotation: str) -> str:
    """A field's annotation in the words of a config file (``int | None`` → ``int or null``)."""
    parts = [TYPE_WORDS.get(p, p) for p in annotation.split(" | ")]
    return " or ".join("null" if p == "None" else p for p in parts)


def markdown() -> str:
    """The configuration reference (docs/configuration.md)."""
    out = ["# Configuration reference", "",
           "<!-- generated by `python -m wfjax.cli.options --markdown > docs/configuration.md`; "
           "do not edit (tests/test_options.py checks it) -->", "",
           "Every option of `wfjax-train` (`python scripts/train.py`) and `wfjax-evaluate`, generated from its "
           "one definition: the dataclasses of `wfjax/core/schema.py` and `wfjax/envs/options.py`. "
           "Set an option on the command line as `key=value` (for example `learner.tau0=0.1`, "
           "`task.env.friction=2`, `sweep.alpha0=[0.3,0.5]`); `wfjax-train --help task=jump method=wfdcob` "
           "lists the values a task and method resolve to, `wfjax-train --cfg` prints the resolved config.", "",
           "The files under `configs/` hold the choices (`method=`, `task=`; `configs/config.yaml`) and each "
           "task's own values (`configs/task/*.yaml`). A value is taken from the first of: the command line "
           "(or a key added to `configs/config.yaml`), the task's `per_method` entry for the chosen method, "
           "the task file, the default below. The task values are:", ""]
    for task in choices("task"):
        out.append(f"- `task={task}`: " + _task_values(task))
    sections_ = [("Training", train_groups()), ("Evaluation", evaluate_groups())]
    for title, groups in sections_:
        out += ["", f"## {title}"]
        for name, desc, opts in groups:
            out += ["", f"### {name}", "", _cell(desc).replace("\\|", "|") + ("" if desc.endswith(".") else "."), "",
                    "| key | type | default | allowed | meaning |", "|---|---|---|---|---|"]
            for o in opts:
                allowed = ", ".join(f"`{show(c)}`" for c in o.choices) if o.choices else ""
                out.append(f"| `{o.key}` | {_cell(o.type)} | `{show(o.default)}` | {allowed} | {_cell(o.help)} |")
    return "\n".join(out) + "\n"


def _task_values(task: str) -> str:
    """What task ``task``'s file sets (its values over the defaults), as ``key=value`` pairs."""
    cfg = hydra_compose("config", [f"task={task}"])
    t = cfg["task"]
    parts = [f"{k}={show(t[k])}" for k in ("seeds", "episodes", "chunk", "sync_actions") if t.get(k) is not None]
    parts += [f"learner.{k}={show(v)}" for k, v in (t.get("learner") or {}).items()]
    for m, per in (t.get("per_method") or {}).items():
        parts += [f"per_method.{m}.{k}={show(v)}" for k, v in per.items()]
    return ", ".join(f"`{p}`" for p in parts) or "the defaults"


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv != ["--markdown"]:
        print("usage: python -m wfjax.cli.options --markdown > docs/configuration.md", file=sys.stderr)
        return 2
    sys.stdout.write(markdown())
    return 0


if __name__ == "__main__":
    sys.exit(main())
