"""One definition of every option (issues 15 and 35): the dataclasses of wfjax.core.schema hold each
option's default, conversion, allowed values and help; the YAML files under configs/ hold no default
(hydra learns the keys from configs generated from the schema, wfjax.cli.options); task files set only
what differs from the defaults; every section checks its values with one-line errors in
``__post_init__``."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import yaml
from hypothesis import given
from hypothesis import strategies as st

from wfjax.core import schema
from wfjax.cli.config import CONFIG_DIR, ConfigError, choices
from wfjax.cli.train import compose
from wfjax.envs.options import TASK_OPTIONS, defaults as env_defaults


def load(name: str) -> dict:
    return yaml.safe_load((CONFIG_DIR / f"{name}.yaml").read_text())


TASKS = {t: compose([f"task={t}"])["task"] for t in choices("task")}  # each task's block, shared parts included


def default(cls, key):
    f = {f.name: f for f in dataclasses.fields(cls)}[key]
    assert f.default is not dataclasses.MISSING, f"{cls.__name__}.{key} has no default"
    return f.default


def same(a, b) -> bool:
    """Equal as YAML reads them (tuples as lists, .inf as inf)."""
    norm = (lambda v: [norm(x) for x in v] if isinstance(v, (list, tuple)) else v)
    a, b = norm(a), norm(b)
    return a == b or (isinstance(a, float) and isinstance(b, float) and math.isinf(a) and a == b)


def test_the_yaml_files_hold_no_option_defaults():
    """config.yaml, evaluate.yaml and the method files name the generated key configs and hold no
    option (a value there would be a second definition); a task file's env block, if any, no env default."""
    for name in ["config", "evaluate", *(f"method/{m}" for m in choices("method"))]:
        assert set(load(name)) == {"defaults"}, (name, sorted(load(name)))
    for path in sorted((CONFIG_DIR / "task").glob("*.yaml")):
        block = yaml.safe_load(path.read_text())
        for key, value in (block.get("env") or {}).items():
            cls = TASK_OPTIONS["crawl"] if path.stem == "_humanoid" else TASK_OPTIONS[block["name"]]
            assert not same(value, env_defaults(cls).get(key, object())), f"{path.name}: env.{key} repeats the default"


@pytest.mark.parametrize("task", list(TASKS))
def test_task_files_only_override(task):
    """A task's value that equals the default would be a second source for it."""
    t = TASKS[task]
    for key in ("seeds", "episodes", "chunk"):
        if key in t:
            assert t[key] != default(schema.RunConfig, key), f"{task}.{key} repeats the default"
    if "sync_actions" in t:
        assert t["sync_actions"] != default(schema.LoopConfig, "sync_actions"), f"{task}.sync_actions"
    for key, value in (t.get("learner") or {}).items():
        assert not same(value, default(schema.LearnerConfig, key)), f"{task}.learner.{key} repeats the default"
    for method, per in (t.get("per_method") or {}).items():
        cls = schema.METHODS[method]
        for key, value in per.items():
            owner = cls if key in cls.keys() else schema.LearnerConfig
            assert not same(value, default(owner, key)), f"{task}.per_method.{method}.{key} repeats the default"


def test_a_task_value_wins_over_the_default_and_the_command_line_over_both():
    """The composed config holds null for a layered option, so a value added to a task file takes effect
    (formerly config.yaml's copy of the default shadowed it)."""
    from wfjax.cli.options import sections

    cfg = compose(["task=crawl", "method=dcob"])
    assert cfg["learner"]["gamma"] is None and cfg["method"]["intervals"] is None
    cfg["task"]["learner"]["gamma"] = 0.95
    s = sections(cfg)
    assert (s.learner.gamma, s.learner.tau0, s.learner.tau_decay) == (0.95, 5.0, 0.004)
    assert s.method.intervals == (0.075, 0.1, 0.2) and s.method.abbreviate_distance == "state"
    s = sections(compose(["task=crawl", "method=dcob", "learner.tau0=1", "method.intervals=[0.5]"]))
    assert (s.learner.tau0, s.method.intervals, s.run.seeds) == (1.0, (0.5,), 10)
    assert sections(compose(["task=nav"])).learner.tau0 == schema.LearnerConfig().tau0 == 0.03


F32 = "a finite float32 number (0, or 1.2e-38 to 3.4e+38 in magnitude)"


@pytest.mark.parametrize("cls, kw, words", [
    (schema.LoopConfig, dict(episodes=1, decide_fraction=0), "loop.decide_fraction must be in (0, 1], got 0.0"),
    (schema.LoopConfig, dict(episodes=1, microbatch="some"), "loop.microbatch must be an integer, got 'some'"),
    (schema.LoopConfig, dict(episodes=1, microbatch=-2), "loop.microbatch must be >= 0 (0: off) or auto, got -2"),
    (schema.RunConfig, dict(seeds=0), "seeds must be >= 1, got 0"),
    (schema.RunConfig, dict(bf=1), "bf must be a path to a .dat file or null, got 1"),
    (schema.LearnerConfig, dict(gamma="abc"), "learner.gamma must be a number, got 'abc'"),
    (schema.LearnerConfig, dict(grad_clip=[1]), "method.grad_clip must be a number, got [1]"),
    (schema.WFDCOBConfig, dict(interval_ranges=[[0.5, 0.1]]),
     "method.interval_ranges: each range needs 0 < start <= end, got (0.5, 0.1)"),
    (schema.WFConfig, dict(wires=0), "method.wires must be >= 1, got 0"),
    # values the loop holds as float32: one that float32 would make inf or flush to 0 is refused
    (schema.LearnerConfig, dict(alpha0=1e300), f"learner.alpha0 must be {F32}, got 1e+300"),
    (schema.LearnerConfig, dict(tau0=".inf"), f"learner.tau0 must be {F32}, got inf"),
    (schema.LearnerConfig, dict(alpha_decay=1e-300), f"learner.alpha_decay must be {F32}, got 1e-300"),
    (schema.LearnerConfig, dict(grad_clip=1e39), f"method.grad_clip must be {F32} or inf (off), got 1e+39"),
    (schema.DCOBConfig, dict(intervals=[0.3, 1e40]), f"method.intervals must be {F32}, got 1e+40"),
    (schema.WFDCOBConfig, dict(interval_ranges=[[1e-40, 0.5]]), f"method.interval_ranges must be {F32}, got 1e-40"),
    # eqs. 2-3: d_i + ε > 0 for every wire
    (schema.WFConfig, dict(C=-0.5), "method.C must be >= 0 (the smoothing factor of eq. 3), got -0.5"),
    (schema.WFDCOBConfig, dict(eps=0), "method.eps must be > 0 (the ε of eq. 2), got 0.0"),
    (schema.Session, dict(time_limit_s=0), "time_limit_s must be > 0 (seconds) or null, got 0.0"),
    (schema.Session, dict(cpu_devices=0), "cpu_devices must be a positive integer, auto or null, got 0"),
    (schema.CheckpointConfig, dict(keep=0), "checkpoint.keep must be a positive integer or null (keep all), got 0"),
    (schema.CheckpointConfig, dict(min_interval_s=-1), "checkpoint.min_interval_s must be a non-negative number of "
     "seconds, got -1"),
    (schema.DistributedConfig, dict(coordinator="host0"), "distributed.coordinator must be HOST:PORT (process 0's "
     "address) or null, got 'host0'"),
    (schema.DistributedConfig, dict(coordinator="host0:1234"), "distributed.coordinator=HOST:PORT needs "
     "distributed.processes and distributed.process_id"),
    (schema.DistributedConfig, dict(coordinator="host0:1234", processes=2, process_id=2), "distributed.process_id "
     "must be below distributed.processes (2), got 2"),
    (schema.DistributedConfig, dict(processes=2, process_id=0), "distributed.processes and distributed.process_id go "
     "with distributed.coordinator=HOST:PORT"),
    (schema.EvalConfig, dict(episodes=2), "missing run=<run dir>"),
    (schema.EvalConfig, dict(run="r", episodes=2**31), "episodes must be at most 2147483647, got 2147483648"),
    (schema.EvalConfig, dict(run="r", seed=2**32), "seed must be at most 4294967295, got 4294967296"),
    (schema.RunConfig, dict(seed=-1), "seed must be 0 to 4294967295 (a 32-bit PRNG seed: larger ones repeat smaller "
     "ones), got -1"),
    (schema.EvalConfig, dict(run="r", video_format="avi"), "video_format must be gif or mp4, got 'avi'"),
])
def test_sections_check_their_values_in_post_init(cls, kw, words):
    with pytest.raises(ConfigError) as e:
        cls(**kw)
    assert str(e.value) == words


def test_sections_are_frozen_and_convert():
    loop = schema.LoopConfig(episodes=3)
    with pytest.raises(dataclasses.FrozenInstanceError):
        loop.episodes = 4
    assert schema.LearnerConfig(grad_clip=".inf").grad_clip == math.inf
    assert schema.WFDCOBConfig(interval_ranges=[[0.1, 0.2]]).interval_ranges == ((0.1, 0.2),)
    assert schema.CheckpointConfig(every_chunks=None).every_chunks == 0


@given(st.floats(allow_nan=True, allow_infinity=True))
def test_float32_values_are_those_float32_holds_unchanged_in_kind(x):
    """Against numpy's float32: an accepted value casts without overflow to a finite float32 that is
    0 only for 0 and never subnormal; a refused one would overflow, underflow or is nan / inf."""
    f32 = np.finfo(np.float32)
    big, tiny = float(f32.max), float(f32.tiny)
    assert (schema.F32_MAX, schema.F32_TINY) == (big, tiny)
    try:
        got = schema.as_f32("k", x)
    except ConfigError as e:
        assert str(e).startswith(f"k must be {F32}")
        assert not math.isfinite(x) or abs(x) > big or 0 < abs(x) < tiny
        return
    with np.errstate(over="raise", under="raise"):
        y = np.float32(got)
    assert got == x and np.isfinite(y) and (x == 0 or abs(y) >= tiny)


def test_the_seed_bound_is_where_jax_seeds_repeat():
    import jax

    assert np.array_equal(jax.random.PRNGKey(schema.SEED_MAX + 1), jax.random.PRNGKey(0))
    assert np.array_equal(jax.random.PRNGKey(-1), jax.random.PRNGKey(schema.SEED_MAX))
    keys = {tuple(np.asarray(jax.random.PRNGKey(s)).tolist()) for s in (0, 1, 2**31, schema.SEED_MAX)}
    assert len(keys) == 4


def test_layers_take_the_first_value_that_is_not_null():
    got = schema.LearnerConfig.layered({"tau0": None, "gamma": 0.5}, {"tau0": 0.1}, {"tau0": 5.0, "alpha0": 0.3})
    assert (got.gamma, got.tau0, got.alpha0, got.lam) == (0.5, 0.1, 0.3, 0.9)
    with pytest.raises(ConfigError, match="unknown method 'x'; choose one of dcob, wfdcob, wf, nac"):
        schema.method_config("x", {})


@pytest.mark.parametrize("method, aset_type", [("dcob", "DCOB"), ("wfdcob", "WFDCOB"), ("wf", "WireFitting")])
def test_build_gives_a_typed_config_and_the_method_builds_its_action_set(method, aset_type):
    from wfjax.core.action_sets import ACTION_SETS
    from wfjax.cli.train import compose
    from wfjax.cli.config import build

    c = build(compose([f"method={method}", "learner.alpha0=0.5"]))
    assert isinstance(c.method, schema.METHODS[method]) and type(c.aset).__name__ == aset_type
    assert type(c.aset) is ACTION_SETS[method]
    assert c.learner.alpha0 == 0.5 and c.learner.grad_clip == c.method.grad_clip and c.loop.episodes == c.run.episodes
    assert c.loop.microbatch == 0  # auto: off for the maze
    assert c.resolved["method"] == {"name": method, **c.method.as_dict()} and c.resolved["learner"]["alpha0"] == 0.5
    if method == "wf":  # the nav wf learner's own tau0, a symmetric control box of half-width u_range
        assert c.learner.tau0 == 0.1 and c.aset.u_low == (-0.03, -0.03) and c.aset.u_high == (0.03, 0.03)
    else:
        assert c.learner.tau0 == schema.LearnerConfig().tau0


def test_every_method_has_a_yaml_a_section_and_an_action_set():
    from wfjax.core.action_sets import ACTION_SETS

    assert set(ACTION_SETS) == set(schema.METHODS) == set(choices("method"))


def test_run_train_checkpoint_mapping_takes_the_schema_defaults():
    """Run.train's ``checkpoint`` mapping has no defaults of its own: missing keys are the schema's
    (the CLI's), unknown keys are refused, ``enabled: false`` means none."""
    checkpoint_config = schema.checkpoint_config
    c = checkpoint_config({"every_episodes": 7})
    assert c == schema.CheckpointConfig(every_episodes=7)
    assert (c.keep, c.min_interval_s) == (3, 30.0) == (schema.CheckpointConfig().keep,
                                                       schema.CheckpointConfig().min_interval_s)
    assert checkpoint_config(schema.CheckpointConfig(keep=None)).keep is None
    assert checkpoint_config({"enabled": False}) is None and checkpoint_config(None) is None
    with pytest.raises(ConfigError, match="unknown checkpoint setting 'every'; choose from"):
        checkpoint_config({"every": 5})
