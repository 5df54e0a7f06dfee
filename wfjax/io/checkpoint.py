"""Checkpoints of a run: the whole training carry of every learner, saved with orbax.

A run folder's ``checkpoints/`` is an orbax ``CheckpointManager`` directory with one step per saved
chunk boundary (the step number is the number of chunks done since the start of the run)::

    checkpoints/<step>/state/   the carry (LearnerState, Records) of every learner: parameters,
                                traces, hyper-parameters, environment state, RNG keys, counters and
                                the per-episode return / length / outcome / reward-term buffers
                                (StandardSave of the carry as nested dicts by field name,
                                ``0/params/theta``: the learner state flat by the names of
                                :data:`STORED`, whatever its grouping in memory; a humanoid's
                                environment state by the names of :data:`ENV_LAYOUTS`; the
                                records by those of :data:`RECORD_LAYOUTS`; leaves of size zero,
                                which orbax cannot store, are rebuilt from the target)
    checkpoints/<step>/meta/    JSON: the resolved config, its hash, chunks and episodes done, why
                                the checkpoint was written (periodic / final / interrupt / nonfinite)

Saving is synchronous and atomic: orbax writes ``<step>.orbax-checkpoint-tmp-*`` and renames it to
``<step>`` after writing ``commit_success.txt``; a process killed while saving leaves at most a tmp
folder, which is never taken for a checkpoint. Restoring checks the saved leaf shapes and dtypes
against the abstract carry of the run (built from ``Run.init`` shapes) and the config hash against
the run's config before reading any array, so a mismatch is a one-line :class:`CheckpointError`.
A checkpoint in an earlier layout of the humanoid's environment state (:data:`ENV_LAYOUTS`) or of
the records (:data:`RECORD_LAYOUTS`: before ``1/terms``) is recognised by its leaves and restored
into the current state.
"""

from __future__ import annotations

import dataclasses
import datetime
import hashlib
import json
import logging
import os
import re
import shutil
import sys
from pathlib import Path
from typing import Any

import jax
import numpy as np
import yaml

from ..core import ngnet
from ..train.state import Agent, Action, Carry, Choice, Episode, LearnerState, Records

FORMAT = 1
COMMIT_FILE = "commit_success.txt"

# The on-disk layout of a learner's state (format 1): flat by these field names, the carry as the
# pair (learners, records) (``0/params/theta``, ``1/returns``). Stored name -> (part, field) of
# :class:`wfjax.train.state.LearnerState`.
STORED: dict[str, tuple[str, str | None]] = {
    "params": ("agent", "params"), "trace": ("agent", "trace"), "hyper": ("agent", "hyper"),
    "key": ("agent", "key"), "env": ("env", None), "x": ("x", None), "phi": ("choice", "phi"),
    "choice": ("choice", "i"), "u": ("choice", "u"), "q_sel": ("choice", "q"), "v_sel": ("choice", "v"),
    "g_dq": ("choice", "g_dq"), "g_rest": ("choice", "g_rest"), "exe": ("action", "exe"), "R": ("action", "R"),
    "waiting": ("action", "waiting"), "ep_over": ("ep", "over"), "episode": ("ep", "n"),
    "ep_return": ("ep", "ret"), "ep_steps": ("ep", "steps"), "bad_episode": ("ep", "bad"),
    "env_steps": ("ep", "env_steps")}
# Fields that only some methods have (None for the others, and then not stored): ``method=nac``'s
# critic (its LSTD statistics, count and NAC values) and the refinement sample of the running choice.
OPTIONAL: dict[str, tuple[str, str]] = {"critic": ("agent", "critic"), "sample": ("choice", "sample")}
PARTS = {"agent": Agent, "choice": Choice, "action": Action, "ep": Episode}


def stored(L: LearnerState) -> dict:
    """``L`` in the stored layout (:data:`STORED`, then the :data:`OPTIONAL` fields it has)."""
    flat = {name: getattr(L, part) if field is None else getattr(getattr(L, part), field)
            for name, (part, field) in STORED.items()}
    more = {name: getattr(getattr(L, part), field) for name, (part, field) in OPTIONAL.items()}
    return {**flat, **{k: v for k, v in more.items() if v is not None}}


def from_stored(flat: dict) -> LearnerState:
    """Inverse of :func:`stored`."""
    parts: dict = {part: {} for part in PARTS}
    top = {}
    for name, (part, field) in STORED.items():
        if field is None:
            top[part] = flat[name]
        else:
            parts[part][field] = flat[name]
    for name, (part, field) in OPTIONAL.items():
        if name in flat:
            parts[part][field] = flat[name]
    return LearnerState(**{p: PARTS[p](**v) for p, v in parts.items()}, **top)


class CheckpointError(RuntimeError):
    """A run folder or checkpoint is missing, unreadable or does not match the run (one line)."""


class TrainingInterrupted(Exception):
    """Training was stopped by Ctrl-C (SIGINT), SIGTERM or SIGHUP (``signum``; None: SIGINT or
    unknown); ``step`` is the checkpoint saved (None: none)."""

    def __init__(self, message: str, step: int | None, signum: int | None = None):
        super().__init__(message)
        self.step, self.signum = step, signum


_TENSORSTORE_SPEC = re.compile(r"\s*(?:See full TensorStore details|<bound method |\[tensorstore_spec=)")


def _first_line(e: BaseException) -> str:
    """``Type: first line`` of an exception, without TensorStore's appended spec (a pybind11 repr)."""
    text = str(e).strip().splitlines()
    first = _TENSORSTORE_SPEC.split(text[0] if text else "")[0]
    first = first.rstrip(" .:")
    return f"{type(e).__name__}: {first}".rstrip(": ")


def _quiet_orbax_unraisable() -> None:
    """Drop the "Exception ignored in <coroutine ...>" reports (a multi-line TensorStore spec) of
    orbax's pending reads when one read of a corrupt checkpoint has already failed, and the "Event
    loop is closed" of their callbacks; the failure itself is reported in one line. Other
    unraisable exceptions go to the previous hook."""
    previous = sys.unraisablehook
    if getattr(previous, "_wfjax", False):
        return

    def hook(u):
        if type(u.object).__name__ == "coroutine" and "orbax" in getattr(getattr(u.object, "cr_code", None),
                                                                         "co_filename", ""):
            return
        if u.object is None and isinstance(u.exc_value, RuntimeError) and str(u.exc_value) == "Event loop is closed":
            return  # a TensorStore read finishing after orbax closed the restore's event loop
        previous(u)

    hook._wfjax = True
    sys.unraisablehook = hook


class _OrbaxPendingReads(logging.Filter):
    """Drops asyncio's reports about orbax's other reads of a corrupt checkpoint once one read has
    failed and orbax closed its event loop: "Task exception was never retrieved" (a traceback and a
    multi-line TensorStore spec) and "Task was destroyed but it is pending!". The failure itself is
    reported in one line by :meth:`Checkpoints.restore`. Other asyncio records pass."""

    def filter(self, record: logging.LogRecord) -> bool:
        exc = record.exc_info[1] if record.exc_info else None
        return not ("/orbax/" in record.getMessage() or (exc is not None and _TENSORSTORE_SPEC.search(str(exc))))


class _SaveErrors(logging.Filter):
    """Drops orbax's ERROR records (with tracebacks) of a failing save: the save raises, and
    :meth:`Checkpoints.save` reports the cause in one line."""

    def filter(self, record: logging.LogRecord) -> bool:
        return record.levelno < logging.ERROR


_OS_ERROR_CODE = re.compile(r"\[os_error_code='?(\d+)'?\]")


def save_cause(e: BaseException) -> str:
    """The cause of a failed save in a few words: an OSError's (or TensorStore's os_error_code's)
    strerror, else the exception's first line."""
    seen = e
    while seen is not None:
        if isinstance(seen, OSError) and seen.strerror:
            return seen.strerror
        m = _OS_ERROR_CODE.search(str(seen))
        if m:
            return os.strerror(int(m.group(1)))
        seen = seen.__cause__ or seen.__context__
    return _first_line(e)


def _quiet_orbax_asyncio() -> None:
    log = logging.getLogger("asyncio")
    if not any(isinstance(f, _OrbaxPendingReads) for f in log.filters):
        log.addFilter(_OrbaxPendingReads())


def clean_tmp(run_dir) -> list[Path]:
    """Remove the ``*.orbax-checkpoint-tmp*`` folders that a save killed mid-way left in
    ``<run dir>/checkpoints`` (call with the run folder locked: a live save owns its tmp folder)."""
    root = Path(run_dir) / "checkpoints"
    gone = sorted(root.glob("*.orbax-checkpoint-tmp*")) if root.is_dir() else []
    for p in gone:
        shutil.rmtree(p, ignore_errors=True) if p.is_dir() else p.unlink(missing_ok=True)
    if gone:
        print(f"warning: removed {len(gone)} unfinished checkpoint save(s) left in {root} by a killed run",
              file=sys.stderr)
    return gone


# what config.yaml records of how a run was trained, not what it is: never compared, never hashed
RECORDED_ONLY = ("cpu_devices",)


def normalize(tree: Any) -> Any:
    """A config as it reads back from YAML (tuples become lists, numpy scalars plain numbers), its
    basis file named as :func:`package_name` names it, without the :data:`RECORDED_ONLY` keys: the
    form every config comparison and :func:`config_hash` use."""
    tree = yaml.safe_load(yaml.safe_dump(json.loads(json.dumps(tree, default=float)), sort_keys=True))
    if isinstance(tree, dict):
        for k in RECORDED_ONLY:
            tree.pop(k, None)
        if isinstance(tree.get("bf"), dict):
            tree["bf"] = package_name(tree["bf"])
    return tree


def package_name(bf: dict) -> dict:
    """A basis-file description with a file of a ``wfjax/data`` folder named by its file name: run
    folders written before such files were recorded by name hold the absolute path on the machine
    that started them, which names the same package file in any other checkout."""
    path = Path(bf["path"]) if bf.get("kind") == "file" else None
    if path is not None and path.is_absolute() and path.parent.parts[-2:] == ("wfjax", "data"):
        return {**bf, "path": path.name}
    return bf


def config_hash(resolved: dict) -> str:
    """Stable hash of a resolved config (sha256 of its sorted JSON, 16 hex digits)."""
    text = json.dumps(normalize(resolved), sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


MISSING = "<missing>"


def config_changes(a: dict, b: dict, prefix: str = "") -> list[tuple[str, Any, Any]]:
    """(dotted key, value in a, value in b) where two (nested) configs differ (MISSING: absent)."""
    out = []
    for k in sorted(set(a) | set(b), key=str):
        va, vb = a.get(k, MISSING), b.get(k, MISSING)
        if isinstance(va, dict) and isinstance(vb, dict):
            out += config_changes(va, vb, f"{prefix}{k}.")
        elif va != vb:
            out.append((f"{prefix}{k}", va, vb))
    return out


def config_diff(a: dict, b: dict, added_ok: bool = False) -> list[str]:
    """``key: a vs b`` for every difference; ``added_ok`` ignores keys absent from ``a`` (options
    added to wfjax after ``a`` was written: they take their defaults)."""
    return [f"{k}: {va!r} vs {vb!r}" for k, va, vb in config_changes(a, b) if not (added_ok and va is MISSING)]


def extension_diff(a: dict, b: dict, added_ok: bool = False) -> tuple[int | None, list[str]]:
    """(a's ``episodes`` when b only has more of them, else None; the :func:`config_diff` of a and b
    without that change). ``a`` is a checkpoint's or run folder's config and ``b`` the one it is
    restored or resumed with: a run extended with ``resume=DIR episodes=N`` differs only so."""
    changes = [c for c in config_changes(a, b) if not (added_ok and c[1] is MISSING)]
    ep = [(va, vb) for k, va, vb in changes if k == "episodes"]
    more = ep[0][0] if ep and all(isinstance(v, int) for v in ep[0]) and ep[0][0] < ep[0][1] else None
    return more, [f"{k}: {va!r} vs {vb!r}" for k, va, vb in changes if not (more and k == "episodes")]


def added_keys(old: dict, new: dict) -> list[str]:
    """``key = value`` of the options ``new`` has and ``old`` lacks."""
    return [f"{k}={vb!r}" for k, va, vb in config_changes(old, new) if va is MISSING]


def _key_name(k) -> str:
    for attr in ("key", "name", "idx"):
        if hasattr(k, attr):
            return str(getattr(k, attr))
    return str(k)


def leaf_table(tree) -> dict[str, tuple[tuple[int, ...], str]]:
    """``path -> (shape, dtype)`` of every leaf (paths as ``0/params/theta``)."""
    leaves = jax.tree_util.tree_flatten_with_path(tree)[0]
    return {"/".join(_key_name(k) for k in path): (tuple(int(d) for d in leaf.shape), str(np.dtype(leaf.dtype)))
            for path, leaf in leaves}


def leading_axis(table: dict) -> int | None:
    """The leading axis of the first non-scalar leaf of a :func:`leaf_table` (None: none)."""
    shapes = [shape for shape, _ in table.values() if shape]
    return shapes[0][0] if shapes else None


def compare_leaves(saved: dict, expected: dict) -> str | None:
    """First difference between two leaf tables (None: identical)."""
    missing = sorted(set(expected) - set(saved))
    extra = sorted(set(saved) - set(expected))
    if missing or extra:
        parts = []
        if missing:
            parts.append(f"missing {', '.join(missing[:3])}{' …' if len(missing) > 3 else ''}")
        if extra:
            parts.append(f"unexpected {', '.join(extra[:3])}{' …' if len(extra) > 3 else ''}")
        return "the carry structure differs (" + "; ".join(parts) + ")"
    for k in expected:
        if saved[k] != expected[k]:
            (ss, sd), (es, ed) = saved[k], expected[k]
            return f"{k} is {sd}{list(ss)} in the checkpoint but the config gives {ed}{list(es)}"
    return None


def _layout_node(t) -> bool:
    """A node whose on-disk layout differs from its layout in memory."""
    return isinstance(t, (Carry, LearnerState))


# -- the humanoid's environment state on disk (both layouts are format 1) --------------------------
# A ``wfjax.envs.humanoid.HumanoidState`` (a learner's ``env``) is stored as a dict:
#   "terms" (written now): every field by its name except ``task`` and ``terms``; the task's state
#       (``state.task``) by key, the keys named as a flag of the "flags" layout under that name
#       (``env/fall_armed``: crawl; ``env/head_hit``, ``env/limb_hit``: jump), so those leaves keep
#       their earlier names, any other key under ``env/task/<key>``; each reward term's episode sum
#       under ``env/terms/<term>``.
#   "flags" (written before the tasks had named reward terms): every field by its name and the three
#       task flags of :data:`FLAGS` whatever the task, no term sums. Restored into the current state:
#       the task's state takes its keys' flags (crawl: fall_armed; jump: head_hit, limb_hit), the
#       others are dropped, and every term sum is 0.
ENV_LAYOUTS = ("terms", "flags")  # the current layout first
# the "flags" layout's task flags and the value each kept in the task that did not use it (crawl
# never set head_hit or limb_hit; jump never cleared fall_armed)
FLAGS = {"fall_armed": True, "head_hit": False, "limb_hit": False}


def _humanoid_state_class():
    """``HumanoidState`` when :mod:`wfjax.envs.humanoid` is loaded, else None (no such state exists
    then, and importing the module here would load MuJoCo into every run)."""
    return getattr(sys.modules.get("wfjax.envs.humanoid"), "HumanoidState", None)


def _like(a, value, dtype=None):
    """An array of ``value`` with the shape (and sharding) of ``a``; abstract when ``a`` is."""
    dtype = np.dtype(dtype or a.dtype)
    sharding = getattr(a, "sharding", None)
    if isinstance(a, jax.ShapeDtypeStruct):
        return jax.ShapeDtypeStruct(a.shape, dtype, sharding=sharding)
    x = np.full(a.shape, value, dtype)
    return jax.device_put(x, sharding) if sharding is not None else x


def _zeros(a, value=0):
    """Zeros (or ``value``) of the shape and dtype of ``a`` (an array or ShapeDtypeStruct), on its sharding."""
    z = np.full(a.shape, value, a.dtype)
    return jax.device_put(z, a.sharding) if getattr(a, "sharding", None) is not None else z


def env_to_layout(s, layout: str = ENV_LAYOUTS[0]) -> dict:
    """A ``HumanoidState`` as the dict stored on disk in ``layout`` (:data:`ENV_LAYOUTS`). The
    "flags" layout fills a flag its task does not keep with the value of :data:`FLAGS`."""
    out = {f.name: getattr(s, f.name) for f in dataclasses.fields(s) if f.name not in ("task", "terms")}
    task = dict(s.task)
    flags = {k: task.pop(k) for k in FLAGS if k in task}
    if layout == "flags":
        flags = {k: flags[k] if k in flags else _like(s.done, v, bool) for k, v in FLAGS.items()}
    out.update(flags)
    if task:
        out["task"] = task
    if layout == "terms":
        out["terms"] = dict(s.terms)
    return out


def env_from_layout(d: dict, like, layout: str = ENV_LAYOUTS[0]):
    """Inverse of :func:`env_to_layout` onto ``like`` (a ``HumanoidState``, abstract or not). From
    the "flags" layout the per-term sums (``state.terms``) start at 0: an episode in progress at such
    a checkpoint reports its terms from the restore on (they feed evaluation reports only, never the
    learning; its reward sum and everything else are restored)."""
    fields = {f.name: d[f.name] for f in dataclasses.fields(like) if f.name not in ("task", "terms")}
    task = {k: d[k] if k in FLAGS else d["task"][k] for k in like.task}
    terms = {n: d["terms"][n] for n in like.terms} if layout == "terms" else \
        {n: _zeros(a) for n, a in like.terms.items()}
    return type(like)(**fields, task=task, terms=terms)


# -- the episode records on disk --------------------------------------------------------------------
# The records (``1/...``) are stored by field name. "terms" (written now): ``1/returns``,
# ``1/lengths``, ``1/outcomes`` and ``1/terms`` (episodes × reward terms; a task without terms has none
# on disk, as every leaf of size zero); "plain" (written before the records kept the reward terms): no
# ``1/terms``, which restores as NaN (the per-term sums of the episodes logged before are unknown).
RECORD_LAYOUTS = ("terms", "plain")  # the current layout first


def records_to_layout(rec: Records, layout: str = RECORD_LAYOUTS[0]) -> dict:
    """The records as the dict stored on disk in ``layout`` (:data:`RECORD_LAYOUTS`)."""
    out = {f.name: getattr(rec, f.name) for f in dataclasses.fields(rec)}
    if layout == "plain":
        del out["terms"]
    return out


def records_from_layout(d: dict, like: Records, layout: str = RECORD_LAYOUTS[0]) -> Records:
    """Inverse of :func:`records_to_layout` onto ``like``; from the "plain" layout the per-term
    sums are NaN (shape and sharding of ``like.terms``)."""
    terms = d["terms"] if layout == "terms" else _zeros(like.terms, np.nan)
    return Records(**{k: d[k] for k in ("returns", "lengths", "outcomes")}, terms=terms)


def _envs(tree, like, f):
    """``tree`` with ``f(node, like node)`` at every ``HumanoidState`` of ``like``."""
    cls = _humanoid_state_class()
    if cls is None:
        return tree
    nodes, treedef = jax.tree.flatten(like, is_leaf=lambda t: isinstance(t, cls))
    return treedef.unflatten([f(t, n) if isinstance(n, cls) else t for n, t in zip(nodes, treedef.flatten_up_to(tree))])


def to_layout(tree, env: str = ENV_LAYOUTS[0], records: str = RECORD_LAYOUTS[0]):
    """``tree`` in the on-disk layout: every learner state flat by its stored names
    (:func:`stored`), every carry a plain pair (learners, records) with its records in layout
    ``records`` (:data:`RECORD_LAYOUTS`), every humanoid state a dict in layout ``env``
    (:data:`ENV_LAYOUTS`)."""
    def f(t):
        if isinstance(t, Carry):
            return stored(t.learners), records_to_layout(t.records, records)
        return stored(t) if isinstance(t, LearnerState) else t

    return jax.tree.map(f, _envs(tree, tree, lambda t, _: env_to_layout(t, env)), is_leaf=_layout_node)


def from_layout(tree, like, env: str = ENV_LAYOUTS[0], records: str = RECORD_LAYOUTS[0]):
    """Inverse of :func:`to_layout` onto the structure of ``like``."""
    nodes, treedef = jax.tree.flatten(like, is_leaf=_layout_node)

    def f(node, t):
        if isinstance(node, Carry):
            return Carry(from_stored(t[0]), records_from_layout(t[1], node.records, records))
        return from_stored(t) if isinstance(node, LearnerState) else t

    out = treedef.unflatten([f(n, t) for n, t in zip(nodes, treedef.flatten_up_to(tree))])
    return _envs(out, like, lambda t, n: env_from_layout(t, n, env))


def to_named(tree, env: str = ENV_LAYOUTS[0], records: str = RECORD_LAYOUTS[0]) -> dict:
    """The carry as nested dicts keyed by its field names in the on-disk layout (what orbax
    stores; :func:`to_layout`, humanoid states in layout ``env``, records in layout ``records``),
    leaving out leaves of size zero (orbax cannot store them; e.g. ``mjx.Data.act`` of a model
    without activations, the records' ``terms`` of a task without reward terms)."""
    out: dict = {}
    for path, leaf in jax.tree_util.tree_flatten_with_path(to_layout(tree, env, records))[0]:
        if int(np.prod(leaf.shape)) == 0:
            continue
        names = [_key_name(k) for k in path]
        d = out
        for n in names[:-1]:
            d = d.setdefault(n, {})
        d[names[-1]] = leaf
    return out


def from_named(named: dict, abstract, env: str = ENV_LAYOUTS[0], records: str = RECORD_LAYOUTS[0]):
    """Inverse of :func:`to_named` onto the structure of ``abstract`` (zero-size leaves recreated)."""
    leaves = []
    layout = to_layout(abstract, env, records)
    for path, a in jax.tree_util.tree_flatten_with_path(layout)[0]:
        if int(np.prod(a.shape)) == 0:
            leaves.append(_zeros(a))
            continue
        d = named
        for k in path:
            d = d[_key_name(k)]
        leaves.append(d)
    return from_layout(jax.tree.unflatten(jax.tree.structure(layout), leaves), abstract, env, records)


def saved_layout(saved: dict, abstract) -> tuple[tuple[str, str], str | None]:
    """The layouts of the humanoid states (:data:`ENV_LAYOUTS`) and of the records
    (:data:`RECORD_LAYOUTS`) in which ``abstract`` has the leaves ``saved`` (a :func:`leaf_table`):
    ((env, records), None); none: (the current ones, the first difference from them)."""
    problem = None
    for env in ENV_LAYOUTS:
        for records in RECORD_LAYOUTS:
            p = compare_leaves(saved, leaf_table(to_named(abstract, env, records)))
            if p is None:
                return (env, records), None
            problem = problem or p
    return (ENV_LAYOUTS[0], RECORD_LAYOUTS[0]), problem


def with_sharding(abstract, sharding):
    """Abstract carry (ShapeDtypeStruct leaves) with ``sharding`` on every leaf (a pytree prefix
    sharding such as the learner axis ``NamedSharding`` applies to all)."""
    return jax.tree.map(lambda a: jax.ShapeDtypeStruct(a.shape, a.dtype, sharding=sharding), abstract)


def _import_orbax():
    import orbax.checkpoint as ocp

    return ocp


def preload() -> None:
    """Start importing orbax in a background thread (see :mod:`wfjax.io.preload`)."""
    from . import preload as _preload

    _preload.start("orbax", _import_orbax)


class Checkpoints:
    """The orbax ``CheckpointManager`` of a run folder (``<run dir>/checkpoints``).

    ``create=False`` (evaluation, resume) raises :class:`CheckpointError` when the folder is absent.
    """

    def __init__(self, run_dir: Path | str, keep: int | None = 3, create: bool = True):
        self.run_dir = Path(run_dir)
        self.path = (self.run_dir / "checkpoints").absolute()
        if not create and not self.path.is_dir():
            raise CheckpointError(f"no checkpoints in {self.run_dir} ({self.path} does not exist)")
        if keep is not None and int(keep) < 1:
            raise CheckpointError(f"checkpoint.keep must be >= 1 (or null: keep all), got {keep}")
        if create:
            try:
                self.path.mkdir(parents=True, exist_ok=True)
            except OSError as e:
                raise CheckpointError(f"cannot open checkpoints in {self.path}: {_first_line(e)}") from None
        self.keep = keep
        self._manager = self._ocp = None
        self._saved: set[int] = set()  # steps this object wrote
        self._unreadable: set[int] = set()  # steps a restore found unreadable

    @property
    def manager(self):
        """The orbax ``CheckpointManager``, opened at first use: a new run's first save comes after
        some chunks have trained, while orbax's import (:func:`preload`) finishes in the background."""
        if self._manager is None:
            from . import preload as _preload

            _preload.wait("orbax")
            self._ocp = ocp = _import_orbax()
            logging.getLogger("absl").setLevel(logging.ERROR)  # orbax warnings are reported by us, in one line
            _quiet_orbax_unraisable()
            _quiet_orbax_asyncio()
            options = ocp.CheckpointManagerOptions(max_to_keep=None if self.keep is None else int(self.keep),
                                                   create=False, enable_async_checkpointing=False)
            try:
                self._manager = ocp.CheckpointManager(
                    self.path, options=options,
                    item_handlers={"state": ocp.StandardCheckpointHandler(), "meta": ocp.JsonCheckpointHandler()})
            except Exception as e:  # noqa: BLE001 - any orbax failure becomes one line
                raise CheckpointError(f"cannot open checkpoints in {self.path}: {_first_line(e)}") from None
        return self._manager

    @property
    def ocp(self):
        """The ``orbax.checkpoint`` module (imported when the manager opens)."""
        _ = self.manager  # opening it imports orbax
        return self._ocp

    # -- listing ----------------------------------------------------------------------------------
    def _step_dir(self, step: int) -> Path:
        return self.path / str(step)

    def complete(self, step: int) -> bool:
        """A finalized step: its folder exists (renamed from tmp) and holds the commit file."""
        d = self._step_dir(step)
        return d.is_dir() and (d / COMMIT_FILE).is_file() and (d / "state").is_dir() and (d / "meta").is_dir()

    def steps(self) -> list[int]:
        """Complete checkpoints, oldest first (orbax tmp folders and partial steps left out)."""
        self.manager.reload()
        return sorted(s for s in self.manager.all_steps() if self.complete(s))

    def latest(self) -> int | None:
        s = self.steps()
        return s[-1] if s else None

    # -- saving -----------------------------------------------------------------------------------
    def save(self, step: int, carry, meta: dict) -> None:
        """Write ``carry`` and ``meta`` as step ``step`` (synchronous, atomic). A step of the same
        number that this object saved is kept (e.g. the final save right after a periodic one); one
        left by an earlier process is kept only when it reads back completely, else it is moved
        aside and written again (a corrupt final step must not hide behind its folder)."""
        ocp = self.ocp
        if self._step_dir(step).exists():
            if step in self._saved:
                return
            if step not in self._unreadable and self.complete(step) and step in self.steps() \
                    and self.readable(step, carry):
                return
            self.quarantine(step)
        meta = {"format": FORMAT, "step": int(step), "saved": datetime.datetime.now().isoformat(timespec="seconds"),
                **meta}
        args = ocp.args.Composite(state=ocp.args.StandardSave(to_named(carry)),
                                  meta=ocp.args.JsonSave(json.loads(json.dumps(meta, default=float))))
        quiet = _SaveErrors()
        absl = logging.getLogger("absl")
        absl.addFilter(quiet)  # orbax's threads log each failure with a traceback: reported here in one line
        try:
            self.manager.save(int(step), args=args, force=True)
            self.manager.wait_until_finished()
        except Exception as e:  # noqa: BLE001 - a full disk, a read-only folder, ...: one line
            for tmp in self.path.glob(f"{int(step)}.orbax-checkpoint-tmp*"):  # frees the space it took
                shutil.rmtree(tmp, ignore_errors=True)
            raise CheckpointError(f"cannot save checkpoint step {step} in {self.path}: {save_cause(e)}; the "
                                  f"checkpoints saved before are intact") from None
        finally:
            absl.removeFilter(quiet)
        self._saved.add(int(step))

    def readable(self, step: int, like) -> bool:
        """Step ``step`` reads back completely (metadata and every array) with the shapes of ``like``."""
        ocp = self.ocp
        like = jax.tree.map(lambda a: jax.ShapeDtypeStruct(a.shape, a.dtype, sharding=getattr(a, "sharding", None)),
                            like)
        try:
            self.read_meta(step)
            layout, problem = saved_layout(self.saved_leaves(step), like)
            if problem is not None:
                return False
            jax.block_until_ready(self.manager.restore(step, args=ocp.args.Composite(
                state=ocp.args.StandardRestore(to_named(like, *layout))))["state"])
        except Exception:  # noqa: BLE001 - any failure to read means: write it again
            return False
        return True

    def quarantine(self, step: int) -> Path:
        """Move an unreadable step folder to ``checkpoints/unreadable-<step>-<n>`` (never deleted)."""
        src = self._step_dir(step)
        n = 0
        while (dst := self.path / f"unreadable-{step}-{n}").exists():
            n += 1
        shutil.move(str(src), str(dst))
        self.manager.reload()
        print(f"warning: moved unreadable checkpoint step {step} to {dst}", file=sys.stderr)
        return dst

    # -- restoring --------------------------------------------------------------------------------
    def read_meta(self, step: int) -> dict:
        path = self._step_dir(step) / "meta" / "metadata"
        try:
            return json.loads(path.read_text())
        except Exception:  # noqa: BLE001
            try:
                ocp = self.ocp
                return dict(self.manager.restore(step, args=ocp.args.Composite(meta=ocp.args.JsonRestore()))["meta"])
            except Exception as e:  # noqa: BLE001
                raise CheckpointError(f"checkpoint step {step} in {self.path} is unreadable "
                                      f"(metadata: {_first_line(e)})") from None

    def saved_leaves(self, step: int) -> dict:
        try:
            md = self.manager.item_metadata(step)["state"]
        except Exception as e:  # noqa: BLE001
            raise CheckpointError(f"checkpoint step {step} in {self.path} is unreadable "
                                  f"(array metadata: {_first_line(e)})") from None
        if md is None:
            raise CheckpointError(f"checkpoint step {step} in {self.path} is unreadable (no array metadata)")
        return leaf_table(md)

    def stored_batch(self, step: int) -> int | None:
        """The leading (learner) axis of the arrays of ``step`` (None: no arrays or scalars only)."""
        return leading_axis(self.saved_leaves(step))

    def restore_step(self, step: int, abstract, config: dict | None = None) -> tuple[Any, dict]:
        """Carry and metadata of ``step``; checks the config hash (when ``config``, the run's
        resolved config, is given), the structure, shapes and dtypes before reading arrays; a
        humanoid state in an earlier layout (:data:`ENV_LAYOUTS`) restores into the current one.
        ``abstract`` is the restore target, or a function ``(batch, episodes)`` that returns it for
        the step's stored batch (:meth:`stored_batch`) and, for a checkpoint of the run before it
        was extended (:func:`extension_diff`), that checkpoint's episodes (else None)."""
        if step not in self.steps():
            have = self.steps()
            partial = self._step_dir(step).exists()
            raise CheckpointError(
                f"checkpoint step {step} in {self.path} is {'incomplete (partial save)' if partial else 'missing'}; "
                f"complete steps: {', '.join(map(str, have)) or 'none'}")
        meta = self.read_meta(step)
        if meta.get("format") != FORMAT:
            raise CheckpointError(f"checkpoint step {step} has format {meta.get('format')!r}, expected {FORMAT}")
        episodes, diff = extension_diff(normalize(meta.get("config") or {}), normalize(config), added_ok=True) \
            if config is not None and meta.get("config_hash") != config_hash(config) else (None, [])
        if diff:
            raise CheckpointError(
                f"checkpoint step {step} was written with another config (checkpoint vs run: "
                f"{diff[0]})")
        saved = self.saved_leaves(step)
        if callable(abstract):
            abstract = abstract(leading_axis(saved), episodes)
        layout, problem = saved_layout(saved, abstract)
        if problem:
            raise CheckpointError(f"checkpoint step {step} does not match the run's shapes: {problem}")
        ocp = self.ocp
        try:
            out = self.manager.restore(step, args=ocp.args.Composite(
                state=ocp.args.StandardRestore(to_named(abstract, *layout))))
            carry = from_named(out["state"], abstract, *layout)
            jax.block_until_ready(carry)
        except Exception as e:  # noqa: BLE001
            raise CheckpointError(f"checkpoint step {step} in {self.path} is corrupt: {_first_line(e)}") from None
        return carry, meta

    def restore(self, abstract, step: int | None = None, config: dict | None = None) -> tuple[Any, dict, int]:
        """Restore ``step`` (None: the latest readable one, falling back to older steps with a
        warning when the newest is corrupt). Returns (carry, meta, step)."""
        if step is not None:
            carry, meta = self.restore_step(int(step), abstract, config)
            return carry, meta, int(step)
        steps = self.steps()
        if not steps:
            raise CheckpointError(f"no complete checkpoint in {self.path}")
        errors = []
        for s in reversed(steps):
            try:
                carry, meta = self.restore_step(s, abstract, config)
            except CheckpointError as e:
                if "does not match" in str(e) or "another config" in str(e):
                    raise  # a config problem, not a broken file: older steps will not match either
                errors.append(str(e))
                self._unreadable.add(s)
                print(f"warning: {e}; trying an older checkpoint", file=sys.stderr)
                continue
            return carry, meta, s
        raise CheckpointError(f"no readable checkpoint in {self.path} (newest: {errors[0]})")

    def close(self) -> None:
        if self._manager is not None:
            self._manager.close()


def saved_steps(run_dir: Path | str) -> list[int]:
    """The complete checkpoint steps in a run folder as the disk holds them now, oldest first,
    without opening orbax (for the one line of a process that stops at once)."""
    try:
        ckpts = Checkpoints(run_dir, keep=None, create=False)
        return sorted(int(p.name) for p in ckpts.path.iterdir() if p.name.isdigit() and ckpts.complete(int(p.name)))
    except (CheckpointError, OSError):
        return []


def config_from_resolved(resolved: dict) -> dict:
    """A config that :func:`wfjax.cli.config.build` resolves to ``resolved`` again (the resolved config
    of a run folder's ``config.yaml`` names its basis functions by kind, not as a task default)."""
    cfg = json.loads(json.dumps(resolved, default=float))
    bf = package_name(dict(cfg.get("bf") or {}))
    cfg["task"] = dict(cfg.get("task") or {})
    # a bf= file: by absolute path, or (older run folders) relative to the cwd and not a package file
    if bf.get("kind") == "file" and (Path(bf["path"]).is_absolute() or not ngnet.package_data(bf["path"]).is_file()):
        cfg["bf"] = bf["path"]
    else:  # a grid, or a file of the package's data folder by name: the task's own set
        cfg["task"]["bf"] = bf
        cfg["bf"] = None
    return cfg


def load_config(run_dir: Path | str) -> dict:
    """The resolved config of a run folder (``config.yaml``), with one-line errors."""
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise CheckpointError(f"run folder {run_dir} does not exist")
    path = run_dir / "config.yaml"
    if not path.is_file():
        raise CheckpointError(f"{run_dir} is not a run folder (no config.yaml)")
    try:
        cfg = yaml.safe_load(path.read_text())
    except yaml.YAMLError as e:
        raise CheckpointError(f"{path} is not valid YAML: {_first_line(e)}") from None
    except UnicodeDecodeError as e:
        raise CheckpointError(f"{path} is not a text file (byte {e.start}: {e.reason})") from None
    except OSError as e:
        raise CheckpointError(f"cannot read {path}: {e.strerror or type(e).__name__}") from None
    if not isinstance(cfg, dict) or "method" not in cfg or "task" not in cfg:
        raise CheckpointError(f"{path} is not a wfjax run config (no method/task)")
    return cfg
