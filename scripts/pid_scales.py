"""Derive the controller's arm-dependent constants and the PID term scales κ_P, κ_I, κ_D for a task.

    python scripts/pid_scales.py                                   # `paper`, both error references
    python scripts/pid_scales.py --task-file my_arm.toml [--reference demand] [--bisections 3]

Step 1 derives v_ref, a_ref, pid_limit, b1, b2 (fj_gym.analysis.controller_constants: each scaled
from the paper arm's value by the quantity it normalises or bounds); step 2 measures each PID
term's stability limit with those constants and gives the κ's of the rule
(fj_gym.analysis.pid_scales). Prints and writes (--out; default results/pid_scales.md for
`paper`, results/pid_scales/<task name>.md for a task file) the measurements, every episode of
the search, and the `[controller]` table to paste into the task file (or the `ControllerGains`
keywords). Fewer --bisections is a cheaper, coarser search (the bracket is 2^(1/2^n) wide).
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from fj_gym.analysis.controller_constants import DERIVED, derive_controller_constants
from fj_gym.analysis.pid_scales import DEFAULT_BISECTIONS, DEFAULT_BLOWUP, DEFAULT_FACTOR, TERMS, derive_pid_scales
from fj_gym.constants import PID_HIGH
from fj_gym.control.backstepping import CONTROLLER_UNITS, PID_REFERENCES, ControllerGains
from fj_gym.task.scenario import make_scenario
from fj_gym.task.task_file import load_task

UNITS = ("-", "1/s", "s")
KAPPAS = ("kappa_p", "kappa_i", "kappa_d")


def _setup(parser, args):
    """(scenario, base ControllerGains, box edges, label, output path) of the arguments."""
    if args.task_file is not None and args.scenario is not None:
        parser.error("--task-file and --scenario exclude each other")
    if args.bisections < 0:
        parser.error(f"--bisections: expected an integer >= 0, got {args.bisections}")
    if args.task_file is None:
        try:
            scenario = make_scenario(args.scenario or "paper")
        except (KeyError, ValueError) as error:
            parser.error(f"--scenario: {error}")
        return scenario, ControllerGains(), PID_HIGH.tolist(), f"`{scenario.name}`", Path(args.out or "results/pid_scales.md")
    try:
        task = load_task(args.task_file)
    except ValueError as error:
        parser.error(f"--task-file: {error}")
    if task.gain_high.size != 3:
        parser.error("--task-file: the rule needs a shared 3-value gain box ([gains] high)")
    out = Path(args.out or f"results/pid_scales/{task.name}.md")
    return task.scenario, task.controller, task.gain_high.tolist(), f"the task file `{args.task_file}`", out


def _controller_table(constants, scales, reference: str) -> list:
    lines = ["[controller]"]
    lines += [f"{name} = {constants.values[name]:g}    # [{CONTROLLER_UNITS[name]}]" for name in DERIVED]
    lines.append(f'pid_reference = "{reference}"')
    lines += [f"{name} = {kappa:.4g}" + ("    # a lower bound: stable through the whole scan" if open_ else "")
              for name, kappa, open_ in zip(KAPPAS, scales.kappa, scales.unbounded)]
    return lines


def _report(args, argv, label, edges, constants, results, wall) -> list:
    command = f"python scripts/pid_scales.py{' ' + ' '.join(argv) if argv else ''}"
    lines = [
        "# Controller constants and PID term scales: the rules and their measurement", "",
        f"Command: `{command}` ({wall:.0f} s on 2 cores), on {label}.", "",
        "## 1. Design constants (fj_gym.analysis.controller_constants)", "",
        "Each scaled from the paper arm's value by the quantity it normalises or bounds: X = X_paper · "
        "(measure / measure on `paper`), 2 significant digits.", "",
        "| constant | measure here | measure on `paper` | derived value | paper value |", "|---|---|---|---|---|",
    ]
    defaults = ControllerGains()
    for name in DERIVED:
        lines.append(f"| {name} [{CONTROLLER_UNITS[name]}] | {constants.measures[name]:.4g} | "
                     f"{constants.anchor_measures[name]:.4g} | {constants.values[name]:g} | {getattr(defaults, name):g} |")
    lines += [
        "", "Measures: v_ref peak |ẋ_d| [rad/s], a_ref peak |ẍ_d| [rad/s²], pid_limit peak |τ_pre| [N·m] "
        "(the reference), b1 max ‖z₁‖ [rad] and b2 max ‖z₂‖ [rad/s] of the untuned run.", "",
        "## 2. PID term scales (fj_gym.analysis.pid_scales)", "",
        "The scaled PID is u = κ_P Kp e + κ_I Ki T_s Σe + κ_D Kd Δe/T_s [N·m], so κ_P Kp, κ_I Ki [1/s] and "
        "κ_D Kd [s] are the effective gains. **Rule: each term alone (the other two gains 0) reaches its "
        f"stability limit at {args.factor:g}× the box edge** ({', '.join(f'{e:g}' for e in edges)}): κ_X = "
        f"g*_X / ({args.factor:g} · edge_X), with the constants of step 1. g*_X: the smallest effective gain "
        f"whose single-term episode diverges or whose ripple term mean_j A_j/A⁰_j reaches {DEFAULT_BLOWUP:g}, "
        f"by a doubling scan and {args.bisections} log-space bisections (bracket factor "
        f"{2 ** (1 / 2 ** args.bisections):.4g}).", "",
        "| error e | term | stable at | unstable at g* | κ = g*/(factor·edge) |", "|---|---|---|---|---|",
    ]
    for ref, result in results.items():
        for k in range(3):
            if result.unbounded[k]:
                lines.append(f"| {ref} | {TERMS[k]} | {result.stable_gain[k]:.4g} {UNITS[k]} (the scan's end) | "
                             f"none found | ≥ {result.kappa[k]:.4g} (a lower bound) |")
            else:
                lines.append(f"| {ref} | {TERMS[k]} | {result.stable_gain[k]:.4g} {UNITS[k]} | "
                             f"{result.critical_gain[k]:.4g} {UNITS[k]} | {result.kappa[k]:.4g} |")
    for ref, result in results.items():
        lines += ["", f"To use them (error `{ref}`), in the task file:", "", "```toml",
                  *_controller_table(constants, result, ref), "```", "",
                  "or `ControllerGains(" + ", ".join(
                      [f"{n}={constants.values[n]:g}" for n in DERIVED] + [f'pid_reference="{ref}"']
                      + [f"{n}={kappa:.4g}" for n, kappa in zip(KAPPAS, result.kappa)]) + ")`."]
    lines += ["", "## Every episode of the search (effective gain, ripple term, diverged)", ""]
    for ref, result in results.items():
        for k in range(3):
            runs = ", ".join(f"{g:.3g}: {r:.2f}{' (div)' if d else ''}" for g, r, d in result.scan[k])
            lines.append(f"- {ref}, {TERMS[k]} [{UNITS[k]}]: {runs}")
    return lines


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task-file", metavar="TASK.toml", help="a task file (docs/task-file.md)")
    parser.add_argument("--scenario", help="a registered scenario (default paper; not with --task-file)")
    parser.add_argument("--reference", choices=(*PID_REFERENCES, "both"), default=None,
                        help="the PID error: demand (τ_d − τ_s), pre (τ_pre − τ_s) or both (default: both "
                             "without --task-file, the task's controller's reference with it)")
    parser.add_argument("--factor", type=float, default=DEFAULT_FACTOR)
    parser.add_argument("--bisections", type=int, default=DEFAULT_BISECTIONS)
    parser.add_argument("--out", help="the report (Markdown)")
    argv = sys.argv[1:] if argv is None else list(argv)
    args = parser.parse_args(argv)
    scenario, base, edges, label, out = _setup(parser, args)
    reference = args.reference or ("both" if args.task_file is None else base.pid_reference)
    references = PID_REFERENCES[::-1] if reference == "both" else (reference,)
    started = time.perf_counter()
    try:
        constants = derive_controller_constants(scenario, base)
        results = {ref: derive_pid_scales(ref, scenario, args.factor, bisections=args.bisections,
                                          base=constants.gains(base), edges=edges) for ref in references}
    except (ValueError, RuntimeError) as error:
        parser.exit(2, f"pid_scales.py: {error}\n")
    lines = _report(args, argv, label, edges, constants, results, time.perf_counter() - started)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text("\n".join(lines) + "\n")
    first = next(iter(results))
    print("\n".join(_controller_table(constants, results[first], first)))
    print(f"wrote {out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
