"""Options you can list (issue 36, item 4) from their one definition (issue 35, item 2): every option
of the schema and of the envs' options has a one-line help and a default among its allowed values;
``--help`` lists each with its default (or, for a chosen task and method, the value it resolves to);
``--cfg`` prints the resolved config; docs/configuration.md is what the generator writes; the envs
take their keywords from their options dataclasses."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from wfjax.cli import options
from wfjax.cli.train import compose
from wfjax.core import schema
from wfjax.envs import env_class
from wfjax.envs.options import TASK_OPTIONS, option_fields

REPO = Path(__file__).resolve().parents[1]
SECTIONS = (schema.RunConfig, schema.Session, schema.LearnerConfig, schema.LoopConfig, schema.CheckpointConfig,
            schema.DistributedConfig, schema.EvalConfig, *schema.METHODS.values())


def all_fields():
    for cls in SECTIONS:
        yield from ((cls, f) for f in dataclasses.fields(cls))
    for cls in set(TASK_OPTIONS.values()):
        yield from ((cls, f) for f in option_fields(cls))


def test_every_option_has_a_one_line_help_and_a_default_it_allows():
    for cls, f in all_fields():
        text = f.metadata.get("help")
        assert text and "\n" not in text and len(text) < 200, (cls.__name__, f.name, text)
        allowed = f.metadata.get("choices")
        if allowed is not None and f.default is not dataclasses.MISSING:
            assert f.default in allowed, (cls.__name__, f.name)


@pytest.mark.parametrize("cls, key, bad", [(schema.DCOBConfig, "norm", "l3"), (schema.Session, "on_nonfinite", "go"),
                                           (schema.WFDCOBConfig, "project_norm", "l1"),
                                           (schema.EvalConfig, "video_format", "avi")])
def test_a_value_outside_the_choices_is_a_one_line_error_listing_them(cls, key, bad):
    extra = {"run": "r"} if cls is schema.EvalConfig else {}
    with pytest.raises(schema.ConfigError) as e:
        cls(**extra, **{key: bad})
    allowed = dict((f.name, f.metadata["choices"]) for f in dataclasses.fields(cls))[key]
    msg = str(e.value)
    assert "\n" not in msg and msg.endswith(f"got {bad!r}") and all(options.show(c) in msg for c in allowed)


def test_physics_values_are_the_engines_and_checked_before_anything_is_built():
    from wfjax.envs import humanoid_physics

    assert humanoid_physics.PHYSICS is options.PHYSICS
    with pytest.raises(schema.ConfigError, match=r"^physics must be one of auto, mujoco, mjx, got 'gpu'$"):
        options.sections(compose(["physics=gpu"]))


def test_sweepable_is_the_learner_fields_marked_so_and_the_hyper_record():
    from wfjax.core.learner import SWEEPABLE, Hyper

    assert SWEEPABLE == schema.LearnerConfig.SWEEPABLE == tuple(Hyper.__dataclass_fields__)
    assert not hasattr(schema.LearnerConfig, "traced")  # no config object carries traced values


@pytest.mark.parametrize("task", list(TASK_OPTIONS))
def test_each_env_takes_its_keywords_from_its_options(task):
    cls = env_class(task)
    assert cls.Options is TASK_OPTIONS[task]
    assert set(compose([f"task={task}"])["task"]["env"]) == {f.name for f in option_fields(cls.Options)}


def test_the_humanoid_choices_are_those_its_model_loads():
    from wfjax.envs import humanoid_model as hm
    from wfjax.envs.options import CONES, GAINS, PhysicsConfig

    assert set(GAINS) == set(hm.GAINS)
    for cone in CONES:
        hm.load_mj_model(PhysicsConfig(cone=cone))
    with pytest.raises(ValueError, match="cone"):
        hm.load_mj_model(PhysicsConfig(cone="round"))
    with pytest.raises(TypeError, match="colide_all"):
        env_class("crawl")(task="crawl", colide_all=True)


def test_help_lists_every_option_with_its_default():
    text = options.help_text("train", [])
    for title, _, opts in options.train_groups("wfdcob", "nav"):
        assert f"\n{title}: " in text
        for o in opts:
            assert f"\n  {o.key}={options.show(o.default)} " in text, o.key
    assert "\n  learner.tau0=0.03 " in text and "method.intervals" not in text  # the chosen method only
    text = options.help_text("evaluate", [])
    assert all(f"\n  {k}=" in text for k in schema.EvalConfig.keys())


def test_help_for_a_task_and_method_shows_the_values_they_resolve_to():
    text = options.help_text("train", ["task=jump", "method=wfdcob"])
    assert "\n  learner.tau0=5.0 " in text and "[default: 0.03]" in text
    assert "\n  episodes=300 " in text and "\n  task.env.friction=100 " in text
    assert "method.interval_ranges=[[0.05, 0.1], [0.1, 0.2], [0.2, 0.3]]" in text


def test_cfg_prints_the_resolved_config():
    from wfjax.cli.config import build

    argv = ["task=nav", "method=wf", "seeds=3", "sweep.alpha0=[0.3,0.5]"]
    printed = yaml.safe_load(options.cfg_text("train", argv))
    assert printed == yaml.safe_load(yaml.safe_dump(options.resolved(compose(argv))))
    c = build(compose(argv))
    for key in ("method", "learner", "sweep", "seeds", "episodes", "chunk", "seed", "pad"):
        assert printed[key] == c.resolved[key], key
    assert printed["task"]["env"] == c.resolved["task"]["env"] and printed["learner"]["tau0"] == 0.1


@pytest.mark.parametrize("argv, out, code", [(["--help", "task=jump", "method=wfdcob"], "learner.tau0=5.0", 0),
                                             (["--cfg", "job", "task=crawl"], "name: crawl", 0),
                                             (["--cfg"], "method:", 0),
                                             (["--help", "task=nope"], "unknown task 'nope'", 2)])
def test_the_commands_take_help_and_cfg_without_jax(argv, out, code):
    p = subprocess.run([sys.executable, "-c", "import sys; from wfjax.cli.commands import train; "
                        f"c = train({argv!r}); assert 'jax' not in sys.modules; sys.exit(c)"],
                       capture_output=True, text=True, cwd=REPO)
    assert p.returncode == code, p.stderr[-2000:]
    assert out in (p.stdout + p.stderr)


def test_the_configuration_reference_is_current():
    """docs/configuration.md is generated: `python -m wfjax.cli.options --markdown > docs/configuration.md`."""
    committed = (REPO / "docs" / "configuration.md").read_text()
    assert committed == options.markdown(), "docs/configuration.md is stale: run " \
                                            "python -m wfjax.cli.options --markdown > docs/configuration.md"
    for cls, f in all_fields():
        if cls is not schema.LearnerConfig or f.name not in ("grad_clip", "trace_max"):
            assert f"`{f.name}`" in committed or f".{f.name}`" in committed, f.name
