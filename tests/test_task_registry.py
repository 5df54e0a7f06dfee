"""Tasks by name (wfjax.envs, wfjax.cli.config.check_task): the built-ins, ``module:Class`` of a user's
module, entry points of group ``wfjax.tasks``; every bad name is a one-line error before anything is
compiled."""

from __future__ import annotations

import re
import sys
import textwrap
from pathlib import Path

import pytest

from wfjax.cli.config import ConfigError
from wfjax.cli.train import compose
from wfjax.envs import env_class, env_options, task_section

REPO = Path(__file__).resolve().parents[1]

GOOD = '''
import dataclasses
from typing import ClassVar
from wfjax.envs.options import option
from wfjax.envs.base import Capabilities

class Env:
    obs_dim, q_dim, control_dt, cpu_microbatch = 2, 1, 0.1, 0
    capabilities: ClassVar[Capabilities] = Capabilities()
    reward_terms = ("a",)
    defaults = {"bf": {"kind": "grid", "per_axis": 3}, "seeds": 3, "per_method": {"dcob": {"intervals": [0.2]}}}

    def __init__(self, gain: float = 2.0, steps: int = 5, label="x", flag: bool = False, anything=None):
        self.gain, self.max_steps = gain, steps

    def reset(self, key): ...
    def step(self, state, command): ...
    def observe(self, state): ...
    def cp(self, x): ...
    def cd(self, x): ...
    def start_action(self, state): ...

class Lacking:
    obs_dim = 2
    def reset(self, key): ...

class NoDefaults(Env):
    defaults = None

@dataclasses.dataclass(frozen=True)
class WithOptionsOptions:
    start: tuple[float, float] = option((0.5, -0.5), "where it starts")
    scale: float | None = option(None, "a scale (null: its own)")
    mode: str = option("a", "a mode", ("a", "b"))

class WithOptions(Env):
    """An env whose options are a dataclass. More text."""
    Options = WithOptionsOptions

    def __init__(self, **options):
        self.options = WithOptionsOptions(**options)

not_a_class = 3
'''


@pytest.fixture
def usermod(tmp_path, monkeypatch):
    (tmp_path / "usertasks.py").write_text(textwrap.dedent(GOOD))
    (tmp_path / "broken.py").write_text("import a_module_that_is_not_there\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    yield "usertasks"
    for m in ("usertasks", "broken"):
        sys.modules.pop(m, None)


def test_builtin_names_still_resolve():
    assert env_class("nav").__name__ == "Navigation" and env_class("jump").__name__ == "Humanoid"


def test_a_class_of_ones_own_module_is_a_task_with_its_options_and_defaults(usermod):
    cls = env_class("usertasks:Env")
    assert env_options(cls) == {"gain": (float, 2.0), "steps": (int, 5), "label": (str, "x"),
                                "flag": (bool, False), "anything": (None, None)}
    section = task_section("usertasks:Env")
    assert section["name"] == "usertasks:Env" and section["seeds"] == 3 and section["bf"]["per_axis"] == 3
    assert section["env"] == {"gain": 2.0, "steps": 5, "label": "x", "flag": False, "anything": None}
    cfg = compose(["task=usertasks:Env", "task.env.gain=3.5", "method=dcob"])
    assert cfg["task"]["name"] == "usertasks:Env" and cfg["task"]["env"]["gain"] == 3.5
    assert cfg["task"]["per_method"]["dcob"]["intervals"] == [0.2]


def test_a_plugin_class_with_an_options_dataclass_takes_its_options_from_it(usermod):
    """Options from the class's ``Options`` dataclass (not its ``**options`` constructor): types,
    defaults, help; a value checked for its field's type before the env is built."""
    from wfjax.cli import options
    from wfjax.cli.config import env_option_types, make_env

    cls = env_class("usertasks:WithOptions")
    assert env_options(cls) == {"start": ("tuple[float, float]", [0.5, -0.5]), "scale": (float, None),
                                "mode": (str, "a")}
    assert task_section("usertasks:WithOptions")["env"] == {"start": [0.5, -0.5], "scale": None, "mode": "a"}
    assert env_option_types("usertasks:WithOptions") == {"start": "tuple[float, float]", "scale": float, "mode": str}
    cfg = compose(["task=usertasks:WithOptions", "task.env.start=[1,2]", "task.env.scale=3"])
    env = make_env(cfg["task"])
    assert env.options.start == (1.0, 2.0) and env.options.scale == 3.0 and env.options.mode == "a"
    with pytest.raises(ConfigError, match=r"task.env.start"):
        make_env(compose(["task=usertasks:WithOptions", "task.env.start=[1,2,3]"])["task"])
    text = options.help_text("train", ["task=usertasks:WithOptions"])
    assert "task.env (usertasks:WithOptions): An env whose options are a dataclass." in text
    assert "task.env.start=[0.5, -0.5]" in text and "where it starts" in text


def test_help_lists_a_plugin_tasks_constructor_keywords(usermod):
    from wfjax.cli import options

    text = options.help_text("train", ["task=usertasks:Env", "task.env.gain=3"])
    assert re.search(r"task\.env\.gain=3 +keyword of Env \[default: 2\.0\]", text), text
    assert re.search(r"task\.env\.steps=5 +keyword of Env\n", text)


@pytest.mark.parametrize("spec, message", [
    ("broken:Env", r"task 'broken:Env': module 'broken' does not import \(ModuleNotFoundError: No module named "
                   r"'a_module_that_is_not_there'\)"),
    ("no_such_module_here:Env", "module 'no_such_module_here' does not import"),
    ("usertasks:Missing", "module 'usertasks' has no attribute 'Missing'"),
    ("usertasks:not_a_class", "is a int object, not an env class"),
    ("usertasks:Lacking", "Lacking is not an env class: it lacks step, observe, cp, cd, start_action, q_dim, "
                          "control_dt, capabilities, reward_terms, cpu_microbatch"),
    ("usertasks:NoDefaults", "NoDefaults.defaults must be a dict"),
    ("usertasks:", "a plug-in task is module:Class"),
    ("no_such_task", "unknown task 'no_such_task'; choose one of crawl, halfcheetah, hopper, jump, nav, walker2d"),
])
def test_bad_task_names_are_one_line_errors(usermod, spec, message):
    with pytest.raises(ConfigError, match=message) as e:
        compose([f"task={spec}"])
    assert "\n" not in str(e.value)


def test_an_unknown_option_of_a_plugin_task_names_its_valid_keys(usermod):
    with pytest.raises(ConfigError, match=r"unknown option 'task.env.gian'.*valid keys at task.env: anything, flag"):
        compose(["task=usertasks:Env", "task.env.gian=1"])


def test_an_entry_point_names_a_task(usermod, monkeypatch):
    import importlib.metadata as md

    ep = md.EntryPoint(name="mine", value="usertasks:Env", group="wfjax.tasks")
    monkeypatch.setattr(md, "entry_points", lambda group=None: [ep] if group == "wfjax.tasks" else [])
    assert env_class("mine").__name__ == "Env"
    assert compose(["task=mine"])["task"]["name"] == "mine"


def test_a_module_of_the_current_folder_imports_without_pythonpath(tmp_path, monkeypatch):
    """As ``python -m`` would: a module not on sys.path is looked for in the current folder."""
    (tmp_path / "cwdtasks.py").write_text(textwrap.dedent(GOOD))
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "path", [p for p in sys.path if p not in ("", str(tmp_path))])
    try:
        assert env_class("cwdtasks:Env").__name__ == "Env" and sys.path[-1] == str(tmp_path)
    finally:
        sys.modules.pop("cwdtasks", None)
