"""Rendering of ``phforce verify``'s JSON document (computed by
:func:`phforce.check.verify.run_verify`): the console summary (:func:`print_summary`), the JSON file
(:func:`write_json`) and the Markdown design-review report (:func:`markdown_report`,
:func:`write_report`). Nothing here computes a check: every table is read from the one document.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from phforce.core.console import Console, Table, escape
from phforce.core.schema import versioned


def _g(x: object, fmt: str = ".2e") -> str:
    if x is None:
        return "-"
    if isinstance(x, float) and not math.isfinite(x):
        return str(x)
    return format(x, fmt) if isinstance(x, int | float) else str(x)


def _cell(text: object) -> str:
    """Text for a Markdown table cell (pipes escaped, one line)."""
    return str(text).replace("|", "\\|").replace("\n", " ")


def _scale_factor(c: dict) -> str:
    """c of a scaled tolerance max(floor, c cond(A) eps) (from its rule), "-" for a fixed one."""
    rule = str(c.get("tolerance_rule", "fixed"))
    if rule.startswith("max(") and "," in rule:
        return rule.split(",")[1].split("cond")[0].strip()
    return "-"


def _tolerance(c: dict) -> str:
    """A check's tolerance for the report: ``1e-08`` (fixed) or its rule (scaled)."""
    rule = str(c.get("tolerance_rule", "fixed"))
    return rule if rule.startswith("max(") else _g(c["tolerance"], ".0e")


def _margin_at(c: dict) -> str:
    """Where a check's margin occurs: the state's index and cond(A)."""
    state = c.get("margin_state")
    if not state:
        return "-"
    cond = c.get("margin_cond_A")
    return f"#{state['index']}" + (f", cond(A) {cond:.2g}" if cond is not None else "")


def _ratio(a: float, b: float) -> float:
    """a / b, NaN when b is 0 (a run that diverged before its energy could be evaluated)."""
    return a / b if b else math.nan


def _ms(x: float | None) -> str:
    return "-" if x is None else f"{x * 1e3:.3f} ms"


def print_summary(doc: dict, console: Console) -> None:
    """The report's tables on the console."""
    gen = doc.get("generated")
    if gen:
        bad = [it for it in gen["descriptor"] if not it["passed"]]
        t = Table(title=f"generated C against the reference ({gen['samples']} states)")
        for col in ("function", "outputs (worst relative error)", "margin", ""):
            t.add_column(col, justify="right" if col == "margin" else "left")
        for fn, e in gen["functions"].items():
            outs = ", ".join(f"{k} {_g(v)}" for k, v in e["outputs"].items())
            ok = "[green]ok[/green]" if e["passed"] else "[red]FAIL[/red]"
            t.add_row(fn, outs, _g(e["margin"]), ok)
        console.print(t)
        if gen.get("error"):
            console.print(f"[red]generated C: functions not compared[/red]: {gen['error']}")
        console.print(
            f"descriptor: {len(gen['descriptor']) - len(bad)} of {len(gen['descriptor'])} values "
            "equal the spec"
            + "".join(f"; [red]{it['name']}[/red] {it['compiled']} != {it['spec']}" for it in bad)
        )
    if "checks" in doc:
        t = Table(title=f"proof checks on {doc['samples']} states (compiled C vs reference)")
        cols = ("check", "eq", "worst", "median", "tol", "c", "margin", "state", "cond(A)", "")
        for col in cols:
            t.add_column(col, justify="left" if col in ("check", "eq", "") else "right")
        for name, c in doc["checks"].items():
            state = c.get("margin_state")
            t.add_row(
                name,
                c["equations"],
                _g(c["worst"]),
                _g(c["median"]),
                _g(c["tolerance"], ".0e"),
                _scale_factor(c),
                _g(c["margin"]),
                "-" if not state else str(state["index"]),
                _g(c.get("margin_cond_A"), ".2g"),
                "[green]ok[/green]" if c["passed"] else "[red]FAIL[/red]",
            )
        console.print(t)
        console.print(
            "tol: the fixed tolerance, or with c the floor of the per-state tolerance "
            "max(tol, c cond(A) eps), A = J M^-1 J'; margin: the worst residual / its state's "
            "tolerance (pass <= 1), at that state (index, cond(A))"
        )
        diag = doc.get("closed_loop_diagnosis")
        if diag:
            console.print(
                f"closed-loop residual by block: {diag['blocks']}; "
                f"{diag['explanation'] or 'not explained by a single term of eq 31'}"
            )
    sym = doc.get("symbolic")
    if sym and sym.get("results"):
        t = Table(title="SymPy proofs (n = 2)")
        for col in ("identity", "scope", ""):
            t.add_column(col)
        for r in sym["results"]:
            t.add_row(
                r["name"],
                escape(r["scope"]),
                "[green]proven[/green]" if r["proven"] else "[red]NOT proven[/red]",
            )
        console.print(t)
    elif sym:
        console.print(f"SymPy proofs: {sym['status']}")
    audit = doc.get("audit")
    if audit:
        t = Table(title="paper audit (residual of the paper's claim, read literally)")
        for col in ("item", "eqs", "worst", "median", "claim"):
            t.add_column(col, justify="right" if col in ("worst", "median") else "left")
        for it in audit["items"]:
            t.add_row(
                it["name"],
                it["equations"],
                _g(it["worst"]),
                _g(it["median"]),
                "[green]holds[/green]" if it["holds"] else "[yellow]fails[/yellow]",
            )
        console.print(t)
    disc = doc.get("discrete")
    if disc:
        t = Table(title=f"sampled data (period {disc['period_s'] * 1e3:g} ms, MuJoCo plant)")
        for col in (
            "law",
            f"J decreases at {disc['period_s'] * 1e3:g} ms",
            "largest stable",
            "first unstable",
            "steps with J up",
            "energy injected / J0",
        ):
            t.add_column(col)
        for law, v in disc["laws"].items():
            eb = v["energy_balance_at_period"]
            t.add_row(
                law,
                "yes"
                if v["stable_at_period"]
                else "[red]no[/red]" + (" (diverged)" if v.get("diverged_at_period") else ""),
                _ms(v["largest_stable_period_s"]),
                _ms(v["smallest_unstable_period_s"]),
                f"{eb['fraction_steps_increasing']:.1%}",
                f"{_ratio(eb['injected'], eb['J0']):.3g}",
            )
        for law, v in disc.get("laws_without_limits", {}).items():
            eb = v["energy_balance_at_period"]
            t.add_row(
                f"{law} (law alone)",
                "yes" if v["stable_at_period"] else "[red]no[/red]",
                "",
                "",
                f"{eb['fraction_steps_increasing']:.1%}",
                f"{_ratio(eb['injected'], eb['J0']):.3g}",
            )
        console.print(t)
    env = doc.get("envelope")
    if env:
        console.print(
            f"robustness envelope: {env['converged']}/{env['runs']} runs converged with the "
            f"limits; of the others {env.get('converged_without_limits', 0)} converge with the "
            f"law alone, {env.get('limits_regressions', 0)} of them with the bound acting "
            f"transiently (destabilised by the limits) ({env['executor']}, "
            f"{env['wall_s']:.1f} s); plot {env['plot']}"
        )
    if doc["passed"]:
        console.print("[bold green]verify passed[/bold green]")
    else:
        console.print(f"[bold red]verify FAILED[/bold red]: {', '.join(doc['failed'])}")


def write_json(doc: dict, path: Path) -> None:
    """Write the document (NaN and infinities as null)."""

    def clean(v: Any) -> Any:
        if isinstance(v, float):
            return v if math.isfinite(v) else None
        if isinstance(v, dict):
            return {k: clean(x) for k, x in v.items()}
        if isinstance(v, list | tuple):
            return [clean(x) for x in v]
        if isinstance(v, np.generic):
            return clean(v.item())
        return v

    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(clean(versioned(doc)), indent=2) + "\n")


def markdown_report(doc: dict) -> str:
    """The design-review report: what was checked, how well, and where the paper is wrong."""
    L: list[str] = []
    verdict_line = "**PASSED**" if doc["passed"] else f"**FAILED**: {', '.join(doc['failed'])}"
    L += [f"# phforce verify: {doc['robot']}", "", f"Verdict: {verdict_line}", ""]
    L += [
        f"- spec: `{doc['spec']}`",
        f"- controller: `{doc['library']['path']}` ({doc['library']['source']})",
        f"- samples: {doc['samples']} (seed {doc['seed']}); sections: "
        + ", ".join(doc["sections"]),
        "- versions: " + ", ".join(f"{k} {v}" for k, v in doc["versions"].items()),
        "",
    ]
    gen = doc.get("generated")
    if gen:
        L += [
            "## Generated C",
            "",
            f"The descriptor's values against the spec, and every function the generated C "
            f"exports against the reference on {gen['samples']} states (tolerance per state: "
            "c_vs_numpy's).",
            "",
            "| function | outputs (worst relative error) | margin | |",
            "|---|---|---:|---|",
        ]
        for fn, e in gen["functions"].items():
            outs = ", ".join(f"{k} {_g(v)}" for k, v in e["outputs"].items())
            L.append(f"| `{fn}` | {_cell(outs)} | {_g(e['margin'])} | "
                     f"{'ok' if e['passed'] else '**FAIL**'} |")  # fmt: skip
        if gen.get("error"):
            L += ["", f"Functions not compared: {_cell(gen['error'])}."]
        L += ["", "| descriptor value | compiled | spec | |", "|---|---|---|---|"]
        for it in gen["descriptor"]:
            L.append(f"| `{it['name']}` | {_cell(it['compiled'])} | {_cell(it['spec'])} | "
                     f"{'ok' if it['passed'] else '**FAIL**'} |")  # fmt: skip
        L.append("")
    if "checks" in doc:
        L += [
            "## Identities of the proof (compiled C)",
            "",
            "States: q uniform in the workspace, qdot ~ N(0, 1) rad/s, f uniform in f* +- s, "
            "the environment's local stiffness log-uniform in 0.1-10x the spec's (fdot = "
            "stiffness x rdot), sigma ~ N(0, s/2), d uniform in +-s/2 (s = max(1, |f*|)). "
            "Residuals are relative unless the description says otherwise. Tolerance: fixed, "
            "or per state max(floor, c cond(A) eps) with A = J M^-1 J' and eps the machine "
            "epsilon (floor and c shown). Margin: the worst ratio residual / that state's "
            "tolerance (the check passes when it is at most 1), at the state given.",
            "",
            "| check | eqs | what | worst | median | tolerance | margin | at state | |",
            "|---|---|---|---:|---:|---:|---:|---:|---|",
        ]
        for name, c in doc["checks"].items():
            L.append(
                f"| `{name}` | {c['equations']} | {_cell(c['description'])} | {_g(c['worst'])} | "
                f"{_g(c['median'])} | {_tolerance(c)} | {_g(c['margin'])} | "
                f"{_cell(_margin_at(c))} | {'ok' if c['passed'] else '**FAIL**'} |"
            )
        L += ["", f"CasADi second opinion: {doc.get('casadi')}.", ""]
        diag = doc.get("closed_loop_diagnosis")
        if diag:
            L += [
                "Closed-loop residual by block (norm over all samples): "
                + ", ".join(f"{k} {v:.3g}" for k, v in diag["blocks"].items())
                + ". "
                + (diag["explanation"] or "Not explained by a single term of eq 31."),
                "",
            ]
    sym = doc.get("symbolic")
    if sym is not None:
        L += ["## SymPy proofs (n = 2)", ""]
        if sym.get("results"):
            L += ["| identity | scope | result |", "|---|---|---|"]
            for r in sym["results"]:
                L.append(
                    f"| `{r['name']}` | {_cell(r['scope'])} | "
                    + ("proven" if r["proven"] else "**not proven**: " + _cell(r["residual"][:120]))
                    + " |"
                )
            L.append("")
        else:
            L += [str(sym.get("status")), ""]
    audit = doc.get("audit")
    if audit:
        L += [
            "## Paper audit",
            "",
            "Each claim of the paper is evaluated as printed on the same states; a residual above "
            f"{_g(audit['items'][0]['tolerance'], '.0e')} means the printed form is wrong "
            "(phforce implements the corrected form).",
            "",
            "| item | eqs | claim | measured | worst | median | verdict |",
            "|---|---|---|---|---:|---:|---|",
        ]
        for it in audit["items"]:
            L.append(
                f"| `{it['name']}` | {it['equations']} | {_cell(it['claim'])} | "
                f"{_cell(it['measured'])} | "
                f"{_g(it['worst'])} | {_g(it['median'])} | "
                f"{'holds' if it['holds'] else '**fails**'} |"
            )
        sab = audit.get("symbolic_appendix_b")
        if isinstance(sab, list):
            L += ["", "Exact (SymPy) check of Appendix B at a rational sample:", ""]
            L += ["| item | result |", "|---|---|"]
            for r in sab:
                res = "holds exactly" if r["proven"] else "fails: " + _cell(r["residual"][:200])
                L.append(f"| `{r['name']}` | {res} |")
        elif sab:
            L += ["", f"Exact check of Appendix B: {sab}."]
        L.append("")
    disc = doc.get("discrete")
    if disc:
        L += [
            "## Sampled-data loop",
            "",
            f"Plant: {disc['plant']}. Controller: {disc['controller']}. Horizon "
            f"{disc['horizon_s']:g} s, physics step <= {disc['max_physics_dt_s'] * 1e3:g} ms, "
            f'bisection to {disc["bisection_rel_tol"]:.0%}. "J decreases": {disc["criterion"]}.',
            "",
            f"| law | J decreases at {disc['period_s'] * 1e3:g} ms | largest stable period | "
            "first unstable | steps with J up | J_end / J0 | actual / predicted change | "
            "energy injected / J0 |",
            "|---|---|---:|---:|---:|---:|---:|---:|",
        ]
        for law, v in disc["laws"].items():
            eb = v["energy_balance_at_period"]
            ratio = _ratio(eb["actual_change"], eb["predicted_change"])
            stable = "yes" if v["stable_at_period"] else "**no**"
            if v.get("diverged_at_period"):
                stable += " (diverged)"
            L.append(
                f"| {law} | {stable} | "
                f"{_ms(v['largest_stable_period_s'])} | {_ms(v['smallest_unstable_period_s'])} | "
                f"{eb['fraction_steps_increasing']:.1%} | {_ratio(eb['J_end'], eb['J0']):.3g} | "
                f"{ratio:.3g} | {_ratio(eb['injected'], eb['J0']):.3g} |"
            )
        for law, v in disc.get("laws_without_limits", {}).items():
            eb = v["energy_balance_at_period"]
            ratio = _ratio(eb["actual_change"], eb["predicted_change"])
            stable = "yes" if v["stable_at_period"] else "**no**"
            L.append(
                f"| {law} (law alone) | {stable} | | | {eb['fraction_steps_increasing']:.1%} | "
                f"{_ratio(eb['J_end'], eb['J0']):.3g} | {ratio:.3g} | "
                f"{_ratio(eb['injected'], eb['J0']):.3g} |"
            )
        L.append("")
        if disc.get("laws_without_limits"):
            regress = disc.get("limits_regressions", [])
            L += [
                "Rows without a suffix run `phf_step` as shipped (the spec's limits on); "
                '"law alone" rows switch every limit off. '
                + (
                    f"**Stable alone but not with the limits: {', '.join(regress)}.**"
                    if regress
                    else "No law is stable alone and unstable with the limits."
                ),
                "",
            ]
        for law, v in disc["laws"].items():
            if v.get("diverged_at_period"):
                why = _cell(v["message_at_period"])
                L += [f"The {law} law diverged at the spec's period: {why}.", ""]
            runs = [e for e in v["evaluations"] if e.get("diverged")]
            if runs:
                L += [
                    f"{law} law: {len(runs)} of {len(v['evaluations'])} trial periods diverged "
                    "(counted as unstable): " + ", ".join(_ms(e["period_s"]) for e in runs) + ".",
                    "",
                ]
    env = doc.get("envelope")
    if env:
        L += [
            "## Robustness envelope",
            "",
            f"{env['converged']} of {env['runs']} runs converged with `phf_step` as shipped "
            f"(the spec's limits on; |f - f*| <= 1 % f* and |s - s*| <= 1 deg over the last "
            f"second of {env['duration_s']:g} s; executor {env['executor']}, "
            f"{env['wall_s']:.1f} s). Of the others {env.get('converged_without_limits', 0)} "
            f"converge with the law alone (every limit off), "
            f"{env.get('limits_regressions', 0)} of them with the law's torque beyond tau_max "
            'on at most 5 % of the steps: those fail verify. "law alone": - where the step '
            "as shipped converged (not run). Plot: "
            f"`{env['plot']}`.",
            "",
            "| stiffness x | noise (N) | delay | d (N) | push (N, s) | damping x | converged | "
            "law alone | limited / faulted steps | final abs(f - f*) (N) | "
            "final abs(s - s*) (deg) | note |",
            "|---:|---:|---:|---:|---:|---:|---|---|---:|---:|---:|---|",
        ]
        for r in env["rows"]:
            push = (
                f"{r.get('push_N', 0.0):g}, {r.get('push_duration_s', 0.0):g}"
                if r.get("push_N", 0.0)
                else ""
            )
            cw = r.get("converged_without_limits")
            alone = "-" if cw is None else ("yes" if cw else "no")
            if cw and not r["converged"]:
                sat = r.get("saturated_fraction_without_limits", math.nan)
                alone = f"**yes** (beyond tau_max on {sat:.0%} of steps)"
            L.append(
                f"| {r['stiffness_factor']:g} | {r['noise_N']:g} | {r['delay_samples']} | "
                f"{r['force_offset_N']:g} | {push} | {r.get('damping_factor', 1.0):g} | "
                f"{'yes' if r['converged'] else 'no'} | {alone} | "
                f"{r.get('limited_steps', 0)} / {r.get('faults', 0)} | "
                f"{_g(r['force_error_final_N'], '.3g')} | {_g(r['angle_error_final_deg'], '.3g')}"
                f" | {'diverged' if r['diverged'] else ''}"
                f"{'' if r['reachable'] else ' target out of reach'} |"
            )
        L.append("")
    L += [
        "## Timing",
        "",
        ", ".join(f"{k} {v:.1f} s" for k, v in doc["timing_s"].items()),
        "",
    ]
    return "\n".join(L)


def write_report(doc: dict, path: Path) -> None:
    """Write the Markdown report."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(markdown_report(doc))
