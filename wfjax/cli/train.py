"""Command-line entry points (``scripts/train.py``): hydra-style ``key=value`` overrides composed
with hydra's compose API over ``configs/`` (:mod:`wfjax.cli.options`); every configuration error is one line, before any
compilation."""

from __future__ import annotations

import re
import sys
import time
from pathlib import Path

from . import config as config_mod
from ..core.schema import DistributedConfig, LogConfig, Session, checkpoint_config


# the key that takes a run folder, per command (a folder given bare is pointed to it)
FOLDER_KEY = {"config": "resume", "evaluate": "run"}


def parse_overrides(argv: list[str], config_name: str = "config") -> list[str]:
    """Check the shape of the overrides and the group choices (method=, task=) up front."""
    for arg in argv:
        if "=" not in arg or arg.startswith("="):
            hint = f" (a folder: {FOLDER_KEY[config_name]}={arg}?)" if Path(arg).is_dir() else ""
            raise config_mod.ConfigError(f"arguments must be key=value overrides, got {arg!r}{hint}")
        key = arg.split("=", 1)[0].lstrip("+~")
        if key == "hydra" or key.startswith("hydra."):
            raise config_mod.ConfigError(f"{key}= does nothing here: wfjax composes its config with hydra's compose "
                                         "API, without hydra's run folders or logging; use out= and name=")
    from .options import check_choices

    check_choices(argv)  # method=: a method file; task=: a task file, or a plug-in task (module:Class, entry point)
    return list(argv)


def _lexer_trouble(value: str) -> str | None:
    """What in an unquoted override value hydra's lexer refuses (non-ASCII letters, ``~``, ``;``,
    ...): a short description, else None (quoted values and interpolations pass)."""
    if value[:1] in ("'", '"') or "${" in value:
        return None
    odd = sorted({c for c in value if not c.isascii() or c in "~;&<>`!#^"})
    if not odd:
        return None
    return "the character" + ("s " if len(odd) > 1 else " ") + " ".join(repr(c) for c in odd)


def compose(argv: list[str], config_name: str = "config") -> dict:
    """Compose ``configs/<config_name>.yaml`` (config: training, evaluate: scripts/evaluate.py)
    with the overrides into a plain dict: one ``key=value`` grammar for every script."""
    from hydra.errors import HydraException
    from omegaconf.errors import OmegaConfBaseException

    from .options import hydra_compose

    overrides = parse_overrides(argv, config_name)
    try:
        cfg = hydra_compose(config_name, overrides)
    except (HydraException, OmegaConfBaseException) as e:
        first = str(e).strip().splitlines()[0]
        m = re.match(r"Could not override '([^']+)'", first)
        if m:
            raise config_mod.ConfigError(unknown_key_message(m.group(1), overrides, config_name)) from None
        for arg in overrides if "LexerNoViableAltException" in first else []:
            key, value = arg.split("=", 1)
            bad = _lexer_trouble(value)
            if bad:
                raise config_mod.ConfigError(f"{arg!r}: hydra's override grammar does not take {bad} in an "
                                             f"unquoted value; quote it: {key}='{value}'") from None
        raise config_mod.ConfigError(f"bad override: {first}") from None
    check_shape(cfg, overrides, config_name)
    return cfg


# the sections of a composed training config: a mapping of keys (or null: every key at its default)
SECTIONS = ("learner", "loop", "checkpoint", "distributed", "log", "sweep", "task.env", "task.bf", "task.per_method")


def check_shape(cfg: dict, overrides: list[str], config_name: str = "config") -> None:
    """A section given a value (``learner=3``) and a key added with ``+`` that nothing reads
    (``+learner.foo=1``, hydra's way to add a key) are one-line ConfigErrors."""
    for key in SECTIONS:
        v = _get(cfg, key)
        if v is not _MISSING and v is not None and not isinstance(v, dict):
            raise config_mod.ConfigError(f"{key} is a section: set its keys ({key}.<key>=value), got {key}={v!r}")
    added = [_override_key(o) for o in overrides if o.startswith("+") and not _override_key(o).startswith("hydra.")]
    if added:
        base = _base_config(overrides, config_name)
        for key in added:
            if _get(base, key) is _MISSING:
                raise config_mod.ConfigError(unknown_key_message(key, overrides, config_name))


def _base_config(overrides: list[str], config_name: str = "config") -> dict:
    """The composed config of the group choices (method=, task=) among ``overrides`` alone."""
    from .options import hydra_compose

    return hydra_compose(config_name, [o for o in overrides if o.split("=", 1)[0] in ("method", "task")])


def _key_paths(node: dict, prefix: str = "") -> list[str]:
    """Every key of a config tree as a dotted path (the task's ``per_method`` tables left out)."""
    out = []
    for k, v in node.items():
        path = f"{prefix}{k}"
        out.append(path)
        if isinstance(v, dict) and k != "per_method":
            out += _key_paths(v, path + ".")
    return out


def unknown_key_message(key: str, overrides: list[str], config_name: str = "config") -> str:
    """'unknown option' with the keys that are valid at that level (for the chosen method/task),
    and where a key of that name is valid elsewhere (``task.env.physics`` → ``physics=``)."""
    base = node = _base_config(overrides, config_name)
    parts = key.split(".")
    for p in parts[:-1]:
        node = node.get(p) if isinstance(node, dict) else None
        if node is None:
            break
    where = ".".join(parts[:-1])
    elsewhere = [p + "=" for p in _key_paths(base) if p.split(".")[-1] == parts[-1] and p != key]
    hint = f" (did you mean {' or '.join(elsewhere[:3])}?)" if elsewhere else ""
    if not isinstance(node, dict):
        return f"unknown option {key!r}{hint}"
    label = f"{where} ({node['name']})" if isinstance(node.get("name"), str) and where in ("method", "task") else (where or "top level")
    return f"unknown option {key!r}{hint}; valid keys at {label}: {', '.join(sorted(node))}"


def free_name(out: Path, base: str) -> str:
    """``base``, or ``base-2``, ``base-3``, ... where a run folder of that name is already taken (two
    default-named runs started in the same second)."""
    from ..io.rundir import is_taken

    name, n = base, 1
    while is_taken(out / name):
        n += 1
        name = f"{base}-{n}"
    return name


def run_dir_for(cfg: dict, session: Session | None = None) -> Path:
    """``<out>/<name>``; ``name`` must be one path component (a one-line ConfigError otherwise);
    ``session``: ``cfg``'s, where already parsed."""
    from ..io.rundir import check_name
    from ..train.sharding import agree_text

    session = Session.from_mapping(cfg) if session is None else session
    name = session.name
    if name is None:  # several processes: process 0's time
        task = cfg['task']['name'].rpartition(":")[2]  # a plug-in task module:Class by its class name
        name = agree_text(free_name(Path(session.out), f"{task}-{cfg['method']['name']}-{time.strftime('%Y%m%d-%H%M%S')}"))
    try:
        name = check_name(name)
    except ValueError as e:
        raise config_mod.ConfigError(str(e)) from None
    return Path(session.out) / name


# the only overrides that may change on resume (run-time settings, not part of the run's config.yaml)
RESUME_FREE = ("progress", "checkpoint", "resume", "time_limit_s", "cpu_devices", "on_nonfinite", "overwrite",
               "physics_threads", "distributed", "log")


def _override_key(arg: str) -> str:
    return arg.split("=", 1)[0].lstrip("+~")


def _top(arg: str) -> str:
    return _override_key(arg).split(".")[0]


def _get(tree, key: str):
    for part in key.split("."):
        if not isinstance(tree, dict) or part not in tree:
            return _MISSING
        tree = tree[part]
    return tree


_MISSING = object()


def _set(tree: dict, key: str, value) -> None:
    """Set (or, for ``_MISSING``, remove) the dotted ``key`` of a nested dict."""
    *parents, last = key.split(".")
    for part in parents:
        if not isinstance(tree.get(part), dict):
            tree[part] = {}
        tree = tree[part]
    if value is _MISSING:
        tree.pop(last, None)
    else:
        tree[last] = value


def _check_resume_target(resume_dir: Path, given: dict, keys: set) -> None:
    """``out=`` / ``name=`` given on resume must point at the run being resumed."""
    d = Path(resume_dir).resolve()
    if "out" in keys and Path(Session.from_mapping(given).out).resolve() != d.parent:
        raise config_mod.ConfigError(f"resume={resume_dir}: out={given.get('out')} is not the folder holding "
                                     "the run being resumed")
    if "name" in keys and str(given.get("name")) != d.name:
        raise config_mod.ConfigError(f"resume={resume_dir}: name={given.get('name')} is not the name of the run "
                                     "being resumed")


def resume_run(argv: list[str], resume_dir: str):
    """(Run, cfg) continuing ``resume_dir``: the config comes from its ``config.yaml``; ``cfg`` holds
    the run-time settings (defaults + the given overrides, :data:`RESUME_FREE`). Any other override
    is applied to the run's own config, which must then resolve to itself (else a one-line
    ConfigError naming the first difference); the method and task are compared by name. The one
    exception: ``episodes=N`` above the run's extends it (its learners train on to N episodes,
    as if N had been asked from the start; config.yaml then says N)."""
    from ..io import checkpoint as ck
    from .run import Run

    other = [a for a in argv if _top(a) not in RESUME_FREE]
    cfg = compose([a for a in argv if _top(a) in RESUME_FREE and _top(a) != "resume"])
    session = Session.from_mapping(cfg)  # this command's (run.config.session)
    if not other:
        return Run.from_dir(resume_dir, session), cfg
    given = compose(other)
    keys = {_override_key(a) for a in other}
    _check_resume_target(Path(resume_dir), given, keys)
    stored = ck.load_config(resume_dir)
    merged = ck.config_from_resolved(stored)
    for a in other:
        key = _override_key(a)
        if key in ("out", "name"):
            continue
        if key in ("method", "task"):
            want, have = given[key]["name"], (stored.get(key) or {}).get("name")
            if want != have:
                raise config_mod.ConfigError(f"resume={resume_dir}: {key}={want} but the run's {key} is {have} "
                                             f"(the {key} cannot change on resume)")
            continue
        _set(merged, key, _MISSING if a.startswith("~") else _get(given, key))
    config = config_mod.build(merged, session, config_mod.recorded_basis(Path(resume_dir), stored))  # built once
    old, new = ck.normalize(stored), ck.normalize(config.resolved)
    more, diff = ck.extension_diff(old, new, added_ok=True)
    # (a hand-edited config.yaml that does not resolve to itself differs here too, by its own key)
    diff.sort(key=lambda d: not any(d.startswith(k + ":") or d.startswith(k + ".") for k in keys))
    if diff and diff[0].startswith("episodes:"):
        raise config_mod.ConfigError(
            f"resume={resume_dir}: episodes={given['episodes']} is fewer than the run's {stored.get('episodes')}; "
            "resume can extend a run (more episodes per learner), not shorten it")
    if diff:
        raise config_mod.ConfigError(
            f"resume={resume_dir}: the override differs from the run's config.yaml ({diff[0]}, run vs given); "
            "only progress=, checkpoint.*, log.*, time_limit_s=, on_nonfinite=, cpu_devices=, physics_threads= and "
            "distributed.* may change on resume, "
            "and episodes= may grow")
    from ..train.sharding import note

    run = Run(config, Path(resume_dir))
    run.check_basis()
    added = ck.added_keys(old, new)
    if added:
        note(f"warning: {Path(resume_dir) / 'config.yaml'} predates the option(s) {', '.join(added)}; using these defaults")
    if more:
        note(f"extending {resume_dir} from {more} to {run.loop.episodes} episodes per learner")
    return run, cfg


def on_primary(fn, what: str) -> None:
    """``fn()`` on process 0 only (:func:`wfjax.train.sharding.is_primary`; every process when there
    is one), every process then raising its RunFolderError when it failed there."""
    from ..io.rundir import RunFolderError
    from ..train.sharding import agree, is_primary

    error = None
    if is_primary():
        try:
            fn()
        except RunFolderError as e:
            error = e
    if not agree(error is None):
        raise error or RunFolderError(f"process 0 could not {what} (see its error)")


def prepare_run_dir(run, overwrite: bool) -> None:
    """Lock a new run's folder; an existing run folder is refused unless ``overwrite`` (then cleared)."""
    from ..io.rundir import clear, is_taken, refuse_existing, refuse_overwrite

    if not run.dir.is_dir():
        refuse_existing(run.dir)  # a file in the way
    if overwrite:
        refuse_overwrite(run.dir)  # a symbolic link, or a folder that is not a run's
    run.lock.acquire()
    if is_taken(run.dir):
        if not overwrite:
            run.lock.release()
            refuse_existing(run.dir)
        clear(run.dir)
        print(f"overwrite=true: cleared {run.dir}", file=sys.stderr)


def interrupted_message(run) -> str:
    """What to tell after a Ctrl-C outside the chunk loop (compilation, final logs and figures)."""
    try:
        steps = run.checkpoints(keep=None, create=False).steps()
    except Exception:  # noqa: BLE001 - no (readable) checkpoints folder
        steps = []
    if not steps:
        return (f"interrupted before any checkpoint was saved: there is nothing to resume; run the command "
                f"again with overwrite=true (or another name=) to start {run.dir} afresh")
    return (f"interrupted; checkpoints (latest step {steps[-1]}) are in {run.dir / 'checkpoints'}; "
            f"python scripts/train.py resume={run.dir} continues or rewrites the logs")


def check_joined(dist: DistributedConfig) -> None:
    """``distributed.*`` takes effect only where the training command joined the processes before
    JAX started (:func:`wfjax.train.devices.join_processes`): a one-line ConfigError otherwise."""
    import jax

    if jax.process_count() != (dist.processes or 1):
        raise config_mod.ConfigError(
            f"distributed.processes={dist.processes} but this is one of {jax.process_count()} processes: the "
            "training command (wfjax-train, scripts/train.py) joins them before JAX starts")


def configure(argv: list[str], folder: bool = True):
    """(Run, run-time options, checkpoint settings) of a new run's overrides, checked down to the
    memory its carry needs; nothing is compiled or written. Every problem is a one-line ConfigError
    (the checkpoint settings', device, basis-file and memory errors included). ``folder`` False: a
    run without a run folder (``out=`` and ``name=`` unused), which writes nothing."""
    from ..io.checkpoint import CheckpointError
    from .run import Run

    try:
        cfg = compose(argv)
        check_joined(DistributedConfig.from_mapping(cfg.get("distributed")))
        opts = Session.from_mapping(cfg)
        run_dir = run_dir_for(cfg, opts) if folder else None
        ckpt = checkpoint_config(cfg.get("checkpoint") or {})  # checkpoint=null: every key at its default
        run = Run(config_mod.build(cfg, opts), run_dir)
        run.check_memory()
    except config_mod.ConfigError:
        raise
    except (CheckpointError, ValueError, OSError) as e:  # checkpoint block, devices, basis files
        raise config_mod.ConfigError(str(e)) from None
    return run, opts, ckpt


def start(argv: list[str], resume: str | None):
    """(Run, run-time options, checkpoint settings) with the run folder locked; every problem is a
    one-line error before anything is compiled or written."""
    if resume is None:
        run, opts, ckpt = configure(argv)
        on_primary(lambda: prepare_run_dir(run, opts.overwrite), f"start the run folder {run.dir}")
        on_primary(lambda: ckpt is None or record_keep(run.dir, ckpt.keep), f"write in {run.dir}")
        return run, opts, ckpt
    if any(_top(a) == "overwrite" and a.split("=", 1)[1].lower() == "true" for a in argv):
        raise config_mod.ConfigError("overwrite=true cannot be combined with resume= (resume continues the run)")
    run, cfg = resume_run(argv, resume)
    check_joined(DistributedConfig.from_mapping(cfg.get("distributed")))
    opts = run.config.session
    ckpt = checkpoint_config(cfg.get("checkpoint") or {})
    run.check_memory()
    on_primary(run.lock.acquire, f"lock the run folder {run.dir}")
    ckpt = resumed_keep(run, ckpt, any(_override_key(a) in ("checkpoint", "checkpoint.keep") for a in argv))
    return run, opts, ckpt


def log_config(argv: list[str]) -> LogConfig:
    """The ``log.*`` settings of the overrides (composed only where one is given: config.yaml holds the
    schema's defaults); with ``log.tensorboard=true`` its writer library must be installed (one-line
    ConfigError otherwise)."""
    given = [a for a in argv if _top(a) == "log"]
    log = LogConfig.from_mapping(compose(given).get("log")) if given else LogConfig()
    if log.tensorboard:
        from ..io.tensorboard import require

        try:
            require()
        except ImportError as e:
            raise config_mod.ConfigError(str(e)) from None
    return log


def record_keep(run_dir: Path, keep) -> None:
    """:func:`wfjax.io.runfiles.write_keep`, an OSError being a one-line RunFolderError."""
    from ..io.rundir import RunFolderError, os_error
    from ..io.runfiles import write_keep

    try:
        write_keep(run_dir, keep)
    except OSError as e:
        raise RunFolderError(f"cannot write the run folder {run_dir}: {os_error(e)}") from None


def resumed_keep(run, ckpt, given: bool):
    """The checkpoint settings of a resume: ``checkpoint.keep`` as the run recorded it
    (``checkpoint.json``) unless the resume sets it, which then becomes the record. With
    checkpoints off (``checkpoint.enabled=false``) a resume still saves its final checkpoint; it
    then adds none periodically and keeps the recorded number."""
    from dataclasses import replace

    from ..core.schema import CheckpointConfig
    from ..io.runfiles import read_keep

    recorded, keep = read_keep(run.dir)
    if given:
        if ckpt is not None:
            on_primary(lambda: record_keep(run.dir, ckpt.keep), f"write in {run.dir}")
        return ckpt
    if not recorded:
        return ckpt
    if ckpt is None:
        return CheckpointConfig(every_episodes=0, every_chunks=0, keep=keep)
    return replace(ckpt, keep=keep)


def at_once_line(run) -> str:
    """What a process stopped at once by a second stop signal tells: the last checkpoint on disk."""
    from ..io.checkpoint import saved_steps
    from .run import at_once_message

    steps = [] if run is None else saved_steps(run.dir)
    return at_once_message(steps[-1] if steps else None)


def train_main(argv: list[str] | None = None, programs: str | None = None) -> int:
    """Train as ``wfjax-train`` does (exit code 0, 2, 3, or 128 + the signal's number after Ctrl-C,
    SIGTERM or SIGHUP: 130, 143, 129); ``programs``: a folder of exported chunk programs to reuse and
    fill (:mod:`wfjax.train.programs`; the command passes :func:`wfjax.train.devices.program_cache_dir`).
    SIGTERM and SIGHUP act as Ctrl-C does; a second one ends the process at once
    (:mod:`wfjax.train.signals`)."""
    from ..train.signals import StopSignals

    argv = sys.argv[1:] if argv is None else argv
    held: dict = {}
    with StopSignals(at_once=lambda: at_once_line(held.get("run"))) as stop:
        return _train_main(argv, programs, stop, held)


def _train_main(argv: list[str], programs: str | None, stop, held: dict) -> int:
    from ..io.safety import backend_problem, os_error_line
    from ..train.signals import exit_code
    from ..io.checkpoint import CheckpointError, TrainingInterrupted
    from ..io.render import check_gl_env

    resume = next((a.split("=", 1)[1] for a in argv if "=" in a and _override_key(a) == "resume"), None)
    resume = None if resume in (None, "", "null", "None") else resume
    try:
        from .run import NonFiniteError

        check_gl_env()
        problem = backend_problem()
        if problem:
            raise config_mod.ConfigError(problem)
        log = log_config(argv)
        run, opts, ckpt = start(argv, resume)
        held["run"] = run
        if programs is not None:
            from ..train.programs import ProgramCache

            run.programs = ProgramCache(programs)
    except (config_mod.ConfigError, CheckpointError, FileNotFoundError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except OSError as e:  # the run folder: a name too long, a full disk, ...
        print(f"error: {os_error_line(e, 'write')}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted before training started", file=sys.stderr)
        return exit_code(stop.first)
    try:
        summary = run.train(progress=opts.progress, checkpoint=ckpt, resume=resume is not None,
                            time_limit=opts.time_limit_s, on_nonfinite=opts.on_nonfinite, log=log)
    except NonFiniteError as e:
        print(f"error: {e}", file=sys.stderr)
        return 3
    except (CheckpointError, config_mod.ConfigError) as e:  # ConfigError: the compiled chunk's memory
        print(f"error: {e}", file=sys.stderr)
        return 2
    except BrokenPipeError:
        raise  # stdout's reader went away (wfjax.io.safety.quiet_broken_pipe)
    except OSError as e:  # the logs or figures: a full disk, a read-only folder
        print(f"error: {os_error_line(e, 'write')}; the checkpoints saved before are intact", file=sys.stderr)
        return 2
    except TrainingInterrupted as e:
        from ..train.sharding import note

        note(str(e))
        return exit_code(e.signum)
    except KeyboardInterrupt:  # outside the chunk loop (compilation, final logs and figures)
        print(interrupted_message(run), file=sys.stderr)
        return exit_code(stop.first)
    finally:
        run.lock.release()
    from ..train.sharding import is_primary

    if not is_primary():  # several processes: process 0 reports
        return 0
    print(f"run folder: {run.dir}")
    goal = (f"learners ever reaching the goal {summary['fraction_learners_ever_success']:.2f}, "
            if run.env.capabilities.goal_state else "")
    what = "over every setting and seed" if run.sweep_of else "over the learners"
    print(f"final mean return {summary['final_mean_return']:.4f} {what} (last {summary['final_window']} episodes), "
          f"{goal}compile {summary['compile_s']:.1f} s, train {summary['train_wall_s']:.1f} s, "
          f"{summary['env_steps_per_s']:.3g} env steps/s")
    if run.sweep_of:
        from ..io.sweep import print_table

        print_table(run.dir)
    return 0
