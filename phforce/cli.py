"""The ``phforce`` command line: derive, regenerate, demo.

Exit codes: 0 success, 1 a check failed, 2 bad input (spec, arguments) or a build error.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from rich.console import Console

from phforce.errors import CheckFailed, PhforceError

console = Console(stderr=False, highlight=False, soft_wrap=True)
err_console = Console(stderr=True, highlight=False)


def _log(msg: str) -> None:
    console.print(f"[dim]·[/dim] {msg}")


def cmd_derive(args: argparse.Namespace) -> int:
    """Derive, emit and compile one spec into --out."""
    from phforce.pipeline import build_robot
    from phforce.spec import load_spec

    spec = load_spec(args.spec)
    out = Path(args.out) if args.out else Path("phforce-out") / spec.name
    result = build_robot(spec, out, _log)
    console.print(f"[bold green]ok[/bold green] {spec.name}: {result.gen_dir} and {result.library}")
    return 0


def cmd_regenerate(args: argparse.Namespace) -> int:
    """Re-emit generated/ for the shipped robots (or the named ones)."""
    from phforce.pipeline import regenerate

    for path in regenerate(args.robots or None, log=_log):
        console.print(f"[bold green]ok[/bold green] regenerated {path}")
    return 0


def cmd_demo(args: argparse.Namespace) -> int:
    """The built-in demo: planar_elbow end to end with the C backend."""
    from phforce.demo import run_demo

    ok = run_demo(
        robot=args.robot,
        out_dir=Path(args.out),
        json_path=Path(args.json) if args.json else None,
        samples=args.samples,
        console=console,
    )
    return 0 if ok else 1


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``phforce``."""
    p = argparse.ArgumentParser(
        prog="phforce",
        description="Robot description -> verified, real-time-ready port-Hamiltonian force "
        "controller (Navarro-Alarcon et al., IEEE TCST 2014).",
    )
    sub = p.add_subparsers(dest="command", required=True)
    d = sub.add_parser("derive", help="derive, emit and compile the controller of one spec")
    d.add_argument("spec", help="spec file (TOML) or the name of a shipped robot")
    d.add_argument("--out", help="output folder (default phforce-out/<robot>)")
    d.set_defaults(func=cmd_derive)
    r = sub.add_parser("regenerate", help="re-emit generated/ from the current code")
    r.add_argument("robots", nargs="*", help="shipped robots (default: all)")
    r.set_defaults(func=cmd_regenerate)
    m = sub.add_parser("demo", help="derive, emit, compile, check and simulate planar_elbow")
    m.add_argument("--robot", default="planar_elbow", help="shipped robot (default planar_elbow)")
    m.add_argument("--out", default="phforce-out/demo", help="output folder")
    m.add_argument("--json", help="write the results as JSON to this file")
    m.add_argument("--samples", type=int, default=1000, help="states sampled by the checks")
    m.set_defaults(func=cmd_demo)
    return p


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit code."""
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args))
    except CheckFailed as exc:
        err_console.print(f"[bold red]check failed:[/bold red] {exc}")
        return 1
    except PhforceError as exc:
        err_console.print(f"[bold red]error:[/bold red] {exc}", soft_wrap=True)
        return 2
    except KeyboardInterrupt:
        err_console.print("interrupted")
        return 130


if __name__ == "__main__":
    sys.exit(main())
