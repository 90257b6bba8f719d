"""The plugin registry: discovery from metadata alone, broken plugins reported (not fatal),
duplicate names resolved and warned about, and solve's errors for unknown names and bad options.

Installed packages are faked: a `NAME-VERSION.dist-info` folder (METADATA, entry_points.txt) and
the plugin module, on a temporary directory put first on sys.path.
"""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
import warnings
from pathlib import Path

import pytest
from typer.testing import CliRunner

import navopt
from navopt.algorithms.termination import StopRule
from navopt.cli import app
from navopt.registry import (
    FoundPlugin,
    LoadedPlugin,
    PluginError,
    ShadowedPluginWarning,
    find_plugins,
    load_plugin,
    survey,
)

FAKE_PREFIX = "navopt_fakeplugin_"
ENV2 = Path(__file__).resolve().parents[1] / "scenarios" / "env2.json"


@pytest.fixture
def registry(monkeypatch, tmp_path):
    """Fresh discovery for the test, and fake packages that vanish after it."""
    find_plugins.cache_clear()
    counter = iter(range(1000))

    def install(
        package: str,
        entry_points: dict[str, str],
        modules: dict[str, str] = {},  # noqa: B006
        group: str = "navopt.algorithms",
    ):
        site = tmp_path / f"site{next(counter)}"
        dist = site / f"{package.replace('-', '_')}-1.2.3.dist-info"
        dist.mkdir(parents=True)
        (dist / "METADATA").write_text(
            f"Metadata-Version: 2.1\nName: {package}\nVersion: 1.2.3\n", encoding="utf-8"
        )
        lines = "\n".join(f"{name} = {target}" for name, target in entry_points.items())
        (dist / "entry_points.txt").write_text(f"[{group}]\n{lines}\n", encoding="utf-8")
        for module, source in modules.items():
            (site / f"{module}.py").write_text(textwrap.dedent(source), encoding="utf-8")
        monkeypatch.syspath_prepend(str(site))
        find_plugins.cache_clear()
        return site

    yield install
    find_plugins.cache_clear()
    for name in [m for m in sys.modules if m.startswith(FAKE_PREFIX)]:
        del sys.modules[name]


GOOD = FAKE_PREFIX + "good"
GOOD_SOURCE = """
    from navopt.algorithms.annealing import BinaryAnnealingGA
    from navopt.registry import plugin

    def tiny(*, pop_size=10):
        '''A tiny GA, for the tests.

        More text that is not the description.'''
        return BinaryAnnealingGA(pop_size=pop_size)

    @plugin(multi_objective=True, description="marked by the decorator")
    def marked(**options):
        from pymoo.algorithms.moo.nsga2 import NSGA2
        return NSGA2(**options)

    def bare(**options):
        return BinaryAnnealingGA(**options)
"""


def _install_mixed(install):
    install(
        "fake-mixed",
        {
            "fake_tiny": f"{GOOD}:tiny",
            "fake_marked": f"{GOOD}:marked",
            "fake_bare": f"{GOOD}:bare",
            "fake_raises": f"{FAKE_PREFIX}raises:factory",
            "fake_notcallable": f"{FAKE_PREFIX}notcallable:factory",
            "fake_missing_attr": f"{GOOD}:no_such_factory",
            "fake_missing_module": f"{FAKE_PREFIX}absent:factory",
        },
        {
            GOOD: GOOD_SOURCE,
            f"{FAKE_PREFIX}raises": "raise RuntimeError('boom at import')\n",
            f"{FAKE_PREFIX}notcallable": "factory = 42\n",
        },
    )


BROKEN = {
    "fake_raises": "RuntimeError: boom at import",
    "fake_notcallable": "is not callable",
    "fake_missing_attr": "AttributeError",
    "fake_missing_module": "ModuleNotFoundError",
}


def test_discovery_reads_metadata_without_importing(registry):
    _install_mixed(registry)
    found = find_plugins()
    for name in ("ga", "sa", "hgsa", "nsga2", "fake_tiny", "fake_raises", *BROKEN):
        assert name in found
    assert found["fake_tiny"] == FoundPlugin("fake_tiny", f"{GOOD}:tiny", "fake-mixed", "1.2.3")
    assert found["ga"].package == "navopt" and found["ga"].target.endswith("builtin:ga")
    assert not [m for m in sys.modules if m.startswith(FAKE_PREFIX)]
    assert find_plugins() is found  # cached


def test_discovery_imports_no_plugin_module_in_a_fresh_interpreter():
    code = (
        "import sys, navopt.registry as r\n"
        "found = r.find_plugins()\n"
        "assert {'ga', 'sa', 'hgsa', 'nsga2'} <= set(found), found\n"
        "loaded = [m for m in ('navopt.algorithms.builtin', 'navopt_extras',"
        " 'pymoo.algorithms.moo.nsga2') if m in sys.modules]\n"
        "print(loaded)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out.stdout + out.stderr


def test_broken_plugins_are_reported_and_the_others_still_load(registry):
    _install_mixed(registry)
    entries = {(e.name if isinstance(e, LoadedPlugin) else e[0].name): e for e in survey()}
    for name, reason in BROKEN.items():
        entry = entries[name]
        assert isinstance(entry, tuple), name
        found, message = entry
        assert found.name == name and found.package == "fake-mixed"
        assert "broken" in message and reason in message and found.target in message, message
        with pytest.raises(PluginError, match=reason):
            load_plugin(name)
    for name in ("ga", "sa", "hgsa", "nsga2", "fake_tiny", "fake_marked", "fake_bare"):
        assert isinstance(entries[name], LoadedPlugin), entries[name]


def test_plugin_attributes_from_decorator_or_docstring(registry):
    _install_mixed(registry)
    tiny = load_plugin("fake_tiny")
    assert tiny.description == "A tiny GA, for the tests."  # the docstring's first line
    assert tiny.multi_objective is False  # the default
    marked = load_plugin("fake_marked")
    assert marked.description == "marked by the decorator" and marked.multi_objective is True
    bare = load_plugin("fake_bare")
    assert bare.description == "" and bare.multi_objective is False
    assert load_plugin("hgsa").description.startswith("HGSA")
    assert load_plugin("nsga2").multi_objective is True


def test_a_working_third_party_plugin_runs_through_solve(registry, env2):
    _install_mixed(registry)
    result = navopt.solve(
        env2, "fake_tiny", seed=0, options={"pop_size": 12}, stop=StopRule(max_evals=120)
    )
    assert result.algorithm == "fake_tiny" and result.options == {"pop_size": 12}
    assert 120 <= result.evaluations < 132


def test_a_broken_plugin_makes_solve_raise_plugin_error(registry, env2):
    _install_mixed(registry)
    for name, reason in BROKEN.items():
        with pytest.raises(PluginError, match=reason):
            navopt.solve(env2, name, seed=0)


def test_duplicate_names_warn_and_resolve(registry):
    # zzz is first on sys.path, yet among third parties the first by package name wins.
    registry(
        "aaa-dup",
        {"fake_dup": f"{FAKE_PREFIX}aaa:f", "ga": f"{FAKE_PREFIX}aaa:f"},
        {f"{FAKE_PREFIX}aaa": "def f():\n    '''aaa'''\n"},
    )
    registry(
        "zzz-dup",
        {"fake_dup": f"{FAKE_PREFIX}zzz:f"},
        {f"{FAKE_PREFIX}zzz": "def f():\n    '''zzz'''\n"},
    )
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        found = find_plugins()  # discovery says nothing: only using a shadowed name does
        assert load_plugin("hgsa").name == "hgsa"  # nor does using another one
    assert found["fake_dup"].package == "aaa-dup"
    assert found["fake_dup"].shadows == (f"zzz-dup ({FAKE_PREFIX}zzz:f)",)
    assert found["ga"].package == "navopt"  # navopt's own wins, whatever the name order

    with pytest.warns(ShadowedPluginWarning) as caught:
        assert load_plugin("fake_dup").description == "aaa"
    assert [str(w.message) for w in caught] == [
        f"algorithm 'fake_dup' is registered by aaa-dup and by zzz-dup ({FAKE_PREFIX}zzz:f); "
        f"navopt uses aaa-dup's ({FAKE_PREFIX}aaa:f)"
    ]
    with pytest.warns(ShadowedPluginWarning, match="'ga' is registered by navopt and by aaa-dup"):
        assert load_plugin("ga").factory.__module__ == "navopt.algorithms.builtin"
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        load_plugin("ga")  # said once per discovery, from wherever it is loaded again
        navopt.solve(
            navopt.Scenario.load(ENV2),
            "ga",
            seed=0,
            options={"pop_size": 10},
            stop=StopRule(max_evals=20),
        )


def test_the_same_distribution_twice_on_sys_path_is_no_duplicate(registry, monkeypatch):
    site = registry(
        "fake-twice",
        {"fake_twice": f"{FAKE_PREFIX}twice:f"},
        {f"{FAKE_PREFIX}twice": "def f():\n    pass\n"},
    )
    monkeypatch.syspath_prepend(str(site))  # now on sys.path twice... and under another name
    monkeypatch.syspath_prepend(str(site) + "/.")
    find_plugins.cache_clear()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        found = find_plugins()
    assert found["fake_twice"].shadows == ()


def test_unknown_algorithm_lists_the_registered_ones(env2):
    find_plugins.cache_clear()
    with pytest.raises(PluginError, match="unknown algorithm 'nope'") as info:
        navopt.solve(env2, "nope")
    for name in ("ga", "sa", "hgsa", "nsga2"):
        assert name in str(info.value)
    with pytest.raises(PluginError, match=r"registered: .*ga.*hgsa.*nsga2.*sa"):
        load_plugin("GA")  # names are case-sensitive


@pytest.mark.parametrize(
    ("algo", "options", "match"),
    [
        ("ga", {"no_such_option": 1}, "no_such_option"),
        ("ga", {"pop_size": 3}, "pop_size"),
        ("ga", {"crossover_rate": 2.0}, "crossover_rate"),
        ("ga", {"bits": 40}, "bits"),
        ("sa", {"sa_moves": 0}, "sa_moves"),
        ("sa", {"crossover_rate": 0.5}, "crossover_rate"),  # SA has no crossover
        ("hgsa", {"cooling": 1.5}, "cooling"),
        ("hgsa", {"t0": -1.0}, "t0"),
        ("nsga2", {"pop_size": 10, "bogus": True}, "bogus"),
        # wrong types: one message naming the option and the expected type
        ("ga", {"pop_size": 4.0}, "pop_size must be an integer, got 4.0"),
        ("ga", {"pop_size": "abc"}, "pop_size must be an integer, got 'abc'"),
        ("hgsa", {"bits": True}, "bits must be an integer, got True"),
        ("sa", {"t0": "hot"}, "t0 must be a number or null, got 'hot'"),
        ("hgsa", {"cooling": "0.9"}, "cooling must be a number, got '0.9'"),
        ("nsga2", {"pop_size": 20.0}, "pop_size must be an integer >= 1, got 20.0"),
    ],
)
def test_bad_options_raise_plugin_error(env2, algo, options, match):
    with pytest.raises(PluginError, match=f"rejected its options.*{match}"):
        navopt.solve(env2, algo, options=options)


def test_plugin_error_is_a_value_error():
    assert issubclass(PluginError, ValueError)


def _cli(*args: str):
    return CliRunner().invoke(app, list(args), env={"COLUMNS": "300"})


def test_algos_shows_a_broken_plugins_reason_verbatim(registry):
    # "…_broken:x: RuntimeError" once came out as "…_broken❌ RuntimeError": rich read the
    # reason as markup and emoji codes.
    registry(
        "fake-markup",
        {"fake_markup": f"{FAKE_PREFIX}broken:x"},
        {f"{FAKE_PREFIX}broken": "raise RuntimeError('[bold]not bold[/bold] :smile:')\n"},
    )
    reason = f"{FAKE_PREFIX}broken:x: RuntimeError: [bold]not bold[/bold] :smile:"
    res = _cli("algos")
    assert res.exit_code == 0, res.output
    assert reason in res.stdout
    rows = {row["name"]: row for row in json.loads(_cli("algos", "--json").stdout)}
    assert rows["fake_markup"]["broken"] and reason in rows["fake_markup"]["description"]


def test_a_shadowed_plugin_is_one_line_in_navopts_words(registry, tmp_path):
    registry(
        "aaa-dup",
        {"fake_dup": f"{GOOD}:tiny"},
        {GOOD: GOOD_SOURCE},
    )
    registry("zzz-dup", {"fake_dup": f"{FAKE_PREFIX}zzz:f"})
    note = (
        f"algorithm 'fake_dup' is registered by aaa-dup and by zzz-dup ({FAKE_PREFIX}zzz:f); "
        f"navopt uses aaa-dup's ({GOOD}:tiny)"
    )
    scenario = str(ENV2)
    budget = ["--max-evals", "40", "--option", "pop_size=10"]

    res = _cli("solve", scenario, "--algo", "fake_dup", *budget)
    assert res.exit_code == 0, res.output
    assert res.stderr.splitlines() == [f"warning: {note}"]  # no UserWarning, no source line
    res = _cli("solve", scenario, "--algo", "ga", *budget)
    assert res.exit_code == 0 and res.stderr == ""  # a name that shadows nothing says nothing

    res = _cli("algos")
    assert res.exit_code == 0 and res.stderr == ""
    assert res.stdout.count(note) == 1
    rows = {row["name"]: row for row in json.loads(_cli("algos", "--json").stdout)}
    assert rows["fake_dup"]["shadows"] == [f"zzz-dup ({FAKE_PREFIX}zzz:f)"]
    assert rows["ga"]["shadows"] == []
