"""Packaging and start-up: the configs are package data, the console commands exist and start
without JAX, heavy modules are imported where they are needed (the wheel itself is built, installed
and trained from another directory by ``.ci/wheel_check``)."""

from __future__ import annotations

import ast
import os
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def python(code: str, **env) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO,
                          env=dict(os.environ, **env))


def test_configs_are_at_the_top_of_the_checkout_and_package_data_of_the_wheel():
    """configs/ is what a checkout composes; pyproject.toml maps it into the wheel as wfjax/configs
    (.ci/wheel_check trains from an installed wheel), and lists every package."""
    from wfjax.cli import config

    assert config.CONFIG_DIR == REPO / "configs" and (config.CONFIG_DIR / "config.yaml").is_file()
    assert not (REPO / "wfjax" / "configs").exists()
    tool = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]
    assert tool["package-dir"] == {"wfjax.configs": "configs"}
    patterns = tool["package-data"]["wfjax.configs"]
    yamls = set(config.CONFIG_DIR.rglob("*.yaml"))
    covered = {p for pat in patterns for p in config.CONFIG_DIR.glob(pat)}
    assert yamls and yamls <= covered, yamls - covered
    packages = {"wfjax", *(f"wfjax.{p.name}" for p in (REPO / "wfjax").iterdir() if (p / "__init__.py").exists())}
    assert set(tool["packages"]) == packages | {"wfjax.configs", "wfjax.assets", "wfjax.data"}


LAYERS = ["core", "envs", "train", "io", "cli"]  # each imports only those before it (core and envs: only themselves)


def wfjax_imports(path: Path) -> set[str]:
    """The wfjax sub-packages that module ``path`` imports (absolute or relative, at any depth)."""
    here = path.relative_to(REPO).with_suffix("").parts  # ("wfjax", layer, module)
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        names = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = list(here[:-node.level]) if node.level else []
            module = base + (node.module.split(".") if node.module else [])
            names = [".".join(module + ([a.name] if len(module) < 2 else [])) for a in node.names]
        found |= {n.split(".")[1] for n in names if n.startswith("wfjax.")}
    return found


def test_layers_import_only_the_layers_below():
    top = sorted(p.name for p in (REPO / "wfjax").glob("*.py"))
    assert top == ["__init__.py"], top  # every module lives in a layer
    assert sorted(p.name for p in (REPO / "wfjax").iterdir() if (p / "__init__.py").exists()) == sorted(LAYERS)
    for i, layer in enumerate(LAYERS):
        allowed = {layer} if layer in ("core", "envs") else set(LAYERS[:i + 1])
        for path in sorted((REPO / "wfjax" / layer).glob("*.py")):
            assert wfjax_imports(path) <= allowed, (path.name, wfjax_imports(path) - allowed)


def test_console_commands_point_at_functions():
    from wfjax.cli import commands

    scripts = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["scripts"]
    assert set(scripts) == {"wfjax-train", "wfjax-evaluate", "wfjax-plot", "wfjax-make-basis"}
    for target in scripts.values():
        module, name = target.split(":")
        assert module == "wfjax.cli.commands" and callable(getattr(commands, name))
    for script in ("train", "evaluate", "plot", "make_basis"):  # the thin wrappers
        assert f"from wfjax.cli.commands import {script}" in (REPO / "scripts" / f"{script}.py").read_text()


def test_benchmarks_are_a_package_of_the_checkout_not_of_the_wheel():
    packages = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"]
    assert "wfjax.envs" in packages and not [p for p in packages if p.startswith("benchmarks")]
    modules = sorted(p.stem for p in (REPO / "benchmarks").glob("*.py") if p.stem != "__init__")
    assert "bench" in modules and "results_fingerprint" in modules and not (REPO / "wfjax" / "bench.py").exists()
    assert not [m for m in modules if "sys.path" in (REPO / "benchmarks" / f"{m}.py").read_text()]
    p = python("import importlib, sys; " + "; ".join(f"importlib.import_module('benchmarks.{m}')" for m in modules)
               + "; assert sys.modules['benchmarks.bench'].main")  # as `python -m benchmarks.X` from the root
    assert p.returncode == 0, p.stderr[-2000:]


def test_bench_script_runs_from_any_directory_of_a_checkout(tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}  # the checkout, not an installed copy
    p = subprocess.run([sys.executable, str(REPO / "scripts" / "bench.py"), "throughput", "--task", "walk"],
                       capture_output=True, text=True, cwd=tmp_path, env=env)
    assert p.returncode == 2 and "invalid choice: 'walk'" in p.stderr and "'nav', 'crawl', 'jump'" in p.stderr, p.stderr
    p = subprocess.run([sys.executable, "-m", "benchmarks.bench", "nav", "--methods", "dcob,wf7"],
                       capture_output=True, text=True, cwd=REPO, env=env)
    assert p.returncode == 1 and "unknown methods ['wf7']" in p.stderr, p.stderr


def test_help_needs_no_jax():
    p = python("import sys; from wfjax.cli.commands import train, evaluate; "
               "assert train(['--help']) == 0 and evaluate(['-h']) == 0; "
               "assert 'jax' not in sys.modules, 'jax imported'")
    assert p.returncode == 0, p.stderr[-2000:]
    assert "key=value" in p.stdout


def test_own_process_commands_tune_and_freeze_the_collector():
    """wfjax-train / wfjax-evaluate as their process's own command (no argv: the console scripts,
    scripts/*.py) raise the collector's first threshold and freeze the heap when they return, so the
    interpreter's exit does not rescan it; called from Python with an argv they leave it alone."""
    for command in ("train", "evaluate"):
        p = python("import gc, sys; from wfjax.cli.commands import GC_THRESHOLDS, " + command + " as cmd; "
                   "before = gc.get_threshold(); "
                   "assert cmd(['no-equals-sign']) == 2, 'exit code'; "
                   "assert gc.get_threshold() == before and gc.get_freeze_count() == 0, 'touched with an argv'; "
                   "sys.argv = ['wfjax-cmd', 'no-equals-sign']; "
                   "assert cmd() == 2, 'exit code'; "
                   "assert gc.get_threshold() == GC_THRESHOLDS != before, gc.get_threshold(); "
                   "assert gc.get_freeze_count() > 0, 'not frozen'")
        assert p.returncode == 0, (command, p.stderr[-2000:])


def test_heavy_modules_imported_where_needed():
    p = python("import sys; import wfjax.cli.train, wfjax.cli.run, wfjax.io.checkpoint, wfjax.io.plotting, wfjax.cli.evaluate; "
               "heavy = [m for m in ('matplotlib', 'orbax', 'mujoco', 'hydra') if m in sys.modules]; "
               "assert not heavy, heavy")
    assert p.returncode == 0, p.stderr[-2000:]


FLAG = "--xla_force_host_platform_device_count"


@pytest.mark.parametrize("argv, env_count, default, expected", [
    (["cpu_devices=3"], 7, "auto", 3),  # an explicit count wins over XLA_FLAGS
    (["cpu_devices=auto"], 7, "auto", "cores"),
    ([], None, "auto", "cores"),  # the training default
    ([], 7, "auto", 7),  # ... keeps a count already in XLA_FLAGS
    ([], None, None, None),  # no default (benchmarks, evaluation): XLA's own single device
    (["cpu_devices=null"], None, "auto", None),
    (["cpu_devices=null"], 7, "auto", 7),
])
def test_cpu_devices_flag(monkeypatch, argv, env_count, default, expected):
    from wfjax.envs import usable_cores
    from wfjax.train.devices import configure_from_argv

    monkeypatch.setenv("XLA_FLAGS", f"--xla_cpu_foo=1 {FLAG}={env_count}" if env_count else "--xla_cpu_foo=1")
    count = configure_from_argv(argv, default=default)
    want = usable_cores() if expected == "cores" else expected
    assert count == want
    flags = os.environ["XLA_FLAGS"].split()
    assert flags[0] == "--xla_cpu_foo=1" and flags[1:] == ([f"{FLAG}={want}"] if want else [])


@pytest.mark.parametrize("recorded, given, expected", [
    ("cpu_devices: 3", [], 3),  # the count the run was trained with (its padded batch)
    ("cpu_devices: null", [], None),  # runs of one device (before the auto default)
    ("cpu_devices: auto", [], "cores"),
    ("seeds: 3", [], None),  # no record
    ("cpu_devices: 3", ["cpu_devices=2"], 2),  # an explicit count still wins
])
@pytest.mark.parametrize("key, default", [("resume", "auto"), ("run", None)])
def test_cpu_devices_of_a_resumed_or_evaluated_run(tmp_path, monkeypatch, recorded, given, expected, key, default):
    from wfjax.envs import usable_cores
    from wfjax.train.devices import configure_from_argv

    monkeypatch.setenv("XLA_FLAGS", "")  # recorded, so the teardown restores it (a delenv of an absent
    monkeypatch.delenv("XLA_FLAGS")      # variable records nothing: the count set below would leak)
    (tmp_path / "config.yaml").write_text(f"method:\n  name: dcob\n{recorded}\n")
    count = configure_from_argv([f"{key}={tmp_path}", *given], default=default, run_key=key)
    assert count == (usable_cores() if expected == "cores" else expected)
    monkeypatch.delenv("XLA_FLAGS", raising=False)
    assert configure_from_argv([f"{key}={tmp_path / 'absent'}"], default=default, run_key=key) is None


def test_compile_cache_default_and_override(tmp_path):
    code = "import os; from wfjax.train.devices import configure_compile_cache; configure_compile_cache(); " \
           "print(os.environ['JAX_COMPILATION_CACHE_DIR'])"
    env = {k: v for k, v in os.environ.items() if not k.startswith("JAX_")}
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO,
                       env=dict(env, XDG_CACHE_HOME=str(tmp_path)))
    assert p.stdout.strip() == str(tmp_path / "wfjax" / "xla")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO,
                       env=dict(env, JAX_COMPILATION_CACHE_DIR="/elsewhere"))
    assert p.stdout.strip() == "/elsewhere"


def test_run_sh_usage():
    p = subprocess.run([str(REPO / "run.sh"), "nonsense"], capture_output=True, text=True)
    assert p.returncode == 2 and "./run.sh train" in p.stderr
