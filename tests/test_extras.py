"""The optional extras: without MuJoCo, matplotlib and Rich (``phforce[sim]``, ``phforce[plot]``)
phforce imports, derives, builds and binds a controller and runs verify's other sections; a
feature that needs a missing one refuses with one line naming the extra (exit 2 on the command
line). Each case runs in a subprocess whose import system cannot find the blocked modules."""

from __future__ import annotations

import io
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from phforce.core.console import PlainConsole, PlainProgress, PlainTable, plain_escape, strip_markup
from phforce.core.errors import PhforceError
from phforce.core.extras import EXTRAS, MissingExtra, pyplot, require

ALL = ("mujoco", "matplotlib", "rich")

#: Makes ``import X`` fail for the top-level names in BLOCKED, as if they were not installed.
HOOK = textwrap.dedent(
    """
    import importlib.abc, sys
    BLOCKED = {blocked!r}
    class _Missing(importlib.abc.MetaPathFinder):
        def find_spec(self, name, path, target=None):
            if name.split(".")[0] in BLOCKED:
                raise ModuleNotFoundError(f"No module named {{name!r}}", name=name)
            return None
    sys.meta_path.insert(0, _Missing())
    """
)


def _python(code: str, cwd: Path, blocked: tuple[str, ...] = ALL) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-c", HOOK.format(blocked=set(blocked)) + textwrap.dedent(code)],
        capture_output=True, text=True, cwd=cwd, timeout=600,
    )  # fmt: skip


def _cli(args: list[str], cwd: Path, blocked: tuple[str, ...] = ALL) -> subprocess.CompletedProcess:
    code = f"from phforce.apps.cli import main\nsys.exit(main({args!r}))\n"
    return _python(code, cwd, blocked)


def test_the_package_and_its_api_import_without_the_extras(tmp_path):
    proc = _python(
        """
        import phforce, phforce.apps.cli, phforce.check.verify, phforce.core.console
        for name in ("load_spec", "build", "Controller", "verify", "VerifyOptions"):
            getattr(phforce, name)
        assert not phforce.core.console.HAVE_RICH
        assert not any(m.split(".")[0] in BLOCKED for m in sys.modules), sorted(sys.modules)
        print("ok")
        """,
        tmp_path,
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "ok"


@pytest.mark.parametrize(
    ("args", "blocked", "extra"),
    [
        (["demo"], ALL, "sim"),
        (["demo"], ("matplotlib",), "plot"),
        (["simulate", "planar_elbow"], ALL, "sim"),
        (["simulate", "planar_elbow", "--plot", "p.png"], ("matplotlib",), "plot"),
        (["estimators"], ("mujoco",), "sim"),
        (["export-plant", "planar_elbow", "plant.xml"], ALL, "sim"),
        (["tune", "planar_elbow"], ALL, "sim"),
        (["verify", "planar_elbow"], ALL, "sim"),
        (["verify", "planar_elbow", "--skip", "discrete"], ("matplotlib",), "plot"),
    ],
)
def test_a_command_that_needs_a_missing_extra_names_it(args, blocked, extra, tmp_path):
    proc = _cli(args, tmp_path, blocked)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert f'pip install "phforce[{extra}]"' in lines[0]
    assert list(tmp_path.iterdir()) == []  # refused before anything ran


def test_verify_names_the_sections_to_skip(tmp_path):
    proc = _cli(["verify", "planar_elbow", "--skip", "envelope"], tmp_path, ("mujoco",))
    assert proc.returncode == 2
    assert "verify's section discrete: mujoco is not installed" in proc.stderr
    assert proc.stderr.strip().endswith("--skip discrete")


def test_the_api_raises_missing_extra(tmp_path):
    proc = _python(
        """
        import phforce
        from phforce.core.errors import PhforceError
        try:
            phforce.simulate("planar_elbow", backend="numpy")
        except PhforceError as exc:
            assert isinstance(exc, ImportError) and exc.extra == "sim", exc
            print(exc)
        """,
        tmp_path,
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == (
        'the MuJoCo plant: mujoco is not installed; pip install "phforce[sim]"'
    )


def test_derive_build_controller_and_verify_without_the_extras(tmp_path):
    """The whole path that needs no extra, in one process: derive (CLI), build + Controller (API,
    the law against the NumPy reference), verify without its MuJoCo sections (plain output)."""
    proc = _cli(["derive", "planar_elbow", "--out", "d"], tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert proc.stdout.splitlines()[-1].startswith("ok planar_elbow: ")
    assert (tmp_path / "d" / "libplanar_elbow.so").is_file()
    proc = _python(
        """
        import numpy as np
        import phforce
        from phforce.reference.model import Reference
        built = phforce.build("planar_elbow", "d")
        ctrl = phforce.Controller(built.library, "planar_elbow")
        q, qdot, f, z = np.array([0.3, 1.6]), np.zeros(2), np.array([9.0]), np.zeros(1)
        tau, _ = ctrl.law(q, qdot, f, fdot=z, sigma=z)
        ref = Reference(phforce.load_spec("planar_elbow"))
        tau_ref, _ = ref.law_robust(q, qdot, f, z, z, ctrl.params)
        assert np.allclose(tau, tau_ref, rtol=1e-9, atol=0.0), (tau, tau_ref)
        print("law ok")
        """,
        tmp_path,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert proc.stdout.strip() == "law ok"
    proc = _cli(
        ["verify", "planar_elbow", "--samples", "100", "--out", "v", "--lib",
         str(tmp_path / "d" / "libplanar_elbow.so"), "--skip", "discrete", "--skip", "envelope",
         "--skip", "symbolic"],
        tmp_path,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert "== phforce verify: planar_elbow ==" in proc.stdout
    assert proc.stdout.strip().endswith("verify passed")
    assert "\x1b[" not in proc.stdout  # plain text, no terminal codes


# ------------------------------------------------------------------------------ in process
def test_missing_extra_is_an_import_error_and_a_phforce_error(monkeypatch):
    exc = MissingExtra("matplotlib", "a plot")
    assert isinstance(exc, ImportError) and isinstance(exc, PhforceError)
    assert str(exc) == 'a plot: matplotlib is not installed; pip install "phforce[plot]"'
    assert {EXTRAS[m][0] for m in ALL} == {"sim", "plot"}
    assert require("mujoco", "x").__name__ == "mujoco"
    monkeypatch.setitem(sys.modules, "mujoco", None)  # import mujoco now raises ImportError
    message = r'^x: mujoco is not installed; pip install "phforce\[sim\]", or y$'
    with pytest.raises(MissingExtra, match=message):
        require("mujoco", "x", "or y")


def test_pyplot_uses_the_agg_backend():
    import matplotlib

    pyplot("a test plot")
    assert matplotlib.get_backend().lower() == "agg"


@pytest.mark.parametrize(
    "text",
    [
        "[bold green]ok[/bold green] wrote out/a.so",
        "[dim]·[/dim] phforce[dask] and \\[x] and [/]",
        "generic: A = [[a, b], [b, c]] at [0.3, 1.6]",
        "[red]NOT met[/red] (skipped)",
    ],
)
def test_plain_text_is_what_rich_shows(text):
    from rich.console import Console
    from rich.markup import escape

    out = io.StringIO()
    Console(file=out, width=400, color_system=None, highlight=False).print(text)
    assert strip_markup(text) == out.getvalue().rstrip("\n")
    assert plain_escape(text) == escape(text)
    assert strip_markup(plain_escape(text)) == text


def test_plain_console_table_status_and_progress():
    out = io.StringIO()
    console = PlainConsole(file=out)
    console.rule("title")
    table = PlainTable(title="[bold]results[/bold]")
    table.add_column("name")
    table.add_column("value", justify="right")
    table.add_row("alpha", "1")
    table.add_row("b", "[green]22[/green]")
    console.print(table)
    with console.status("working") as status:
        status.update("half way")
    with PlainProgress(console) as progress:
        task = progress.add_task("checks", total=10)
        progress.update(task, completed=5)
        progress.update(task, completed=10)
        progress.update(task, completed=10)
    PlainConsole(file=out, quiet=True).print("not shown")
    assert out.getvalue().splitlines() == [
        "== title ==",
        "results",
        "name   value",
        "-----  -----",
        "alpha      1",
        "b         22",
        "... working",
        "... half way",
        "... checks",
        "... checks: done",
    ]
