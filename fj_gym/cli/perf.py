"""`fj-perf`: simulator speed, single core, against a naive reference.

Scenario (the step-convergence scenario): the paper arm, c = 0.25 mm in all
six joints, seated at a pose, a voltage step that spins joint 1 (loading its
journal radially) and a 200 N tool impact; the other five journals carry
gravity. Measured: accepted integration steps per wall second at the default
step control, and the wall time of one default-length (5 s) episode.

Naive reference: the same right-hand side run as plain Python/NumPy
(numba disabled, NUMBA_DISABLE_JIT=1, in a subprocess) and integrated by
scipy's solve_ivp(method="Radau") at rtol 1e-6 / atol 1e-9 (its joint-angle
error is of the same order as the default step control's, see docs/model.md),
over a short window; the ratio compares wall seconds per simulated second.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import time

import numpy as np

from ..constants import DEMO_IMPACT, DEMO_POSE, DEMO_VOLTAGE_STEP, PAPER_GAINS

EPISODE_S = 5.0
NAIVE_WINDOW_S = 0.004
CONTROL_PERIOD_S = 1e-3  # simulate_open_loop's default; the episode is a whole number of them


def _scenario_voltage(arm):
    from ..sim import seated_state

    _, _, hold_voltage, _ = seated_state(arm, DEMO_POSE)
    return hold_voltage + DEMO_VOLTAGE_STEP


def measure_compiled(duration: float = EPISODE_S) -> dict:
    from ..presets import paper_arm
    from ..sim import StepControl, simulate_open_loop

    arm = paper_arm()
    voltage = _scenario_voltage(arm)
    step = StepControl()
    simulate_open_loop(arm, 0.01, voltage=voltage, q0=DEMO_POSE, step=step)  # compile / load cache
    traj = simulate_open_loop(arm, duration, voltage=voltage, q0=DEMO_POSE, step=step, impact=DEMO_IMPACT,
                              output_period=1e-3)
    in_contact = (traj.penetration > 0).mean(axis=0)
    return {
        "dt_s": step.base_step,
        "max_refinement": 2 ** step.max_level,
        "steps": traj.steps,
        "rejected_steps": traj.rejected_steps,
        "newton_iterations_per_step": traj.newton_iterations / max(traj.steps, 1),
        "episode_s": duration,
        "episode_wall_s": traj.wall_s,
        "steps_per_s": traj.steps / traj.wall_s,
        "us_per_step": 1e6 * traj.wall_s / traj.steps,
        "wall_per_sim_s": traj.wall_s / duration,
        "contact_events": traj.contact_events.tolist(),
        "fraction_of_time_in_contact": in_contact.round(3).tolist(),
        "failed": traj.failed,
    }


def measure_closed_loop(repeats: int = 3) -> dict:
    """One default `paper` closed-loop evaluation (no PID and paper gains), one core.

    Median over `repeats` runs of the compiled loop's wall time and of the
    process (CPU) time of the whole `run_scenario` call; CPU time is the
    figure to compare on a shared machine.
    """
    from ..task.episode import run_scenario
    from ..task.scenario import make_scenario
    from .perf_profile import controller_microseconds

    scenario = make_scenario("paper")
    run_scenario(scenario.replace(duration_s=0.1, impact_time_s=0.05, ramp_s=0.04), None)  # compile / load
    walls, cpus, steps = [], [], []
    for gains in (None, PAPER_GAINS):
        wall, cpu = [], []
        for _ in range(repeats):
            started = time.process_time()
            traj = run_scenario(scenario, gains)
            cpu.append(time.process_time() - started)
            wall.append(traj.wall_s)
        walls.append(float(np.median(wall)))
        cpus.append(float(np.median(cpu)))
        steps.append(traj.steps)
    controller_us = controller_microseconds()
    ticks = scenario.n_ticks
    return {"closed_loop_episode_s": scenario.duration_s, "closed_loop_repeats": repeats,
            "closed_loop_wall_s_no_pid": walls[0], "closed_loop_wall_s_paper_gains": walls[1],
            "closed_loop_cpu_s_no_pid": cpus[0], "closed_loop_cpu_s_paper_gains": cpus[1],
            "closed_loop_steps": steps, "closed_loop_steps_per_s": steps[1] / walls[1],
            "controller_us_per_tick": controller_us,
            "controller_share": controller_us * 1e-6 * ticks / walls[0]}


def measure_naive(window: float = NAIVE_WINDOW_S) -> dict:
    """Run in a subprocess with NUMBA_DISABLE_JIT=1."""
    from ..presets import paper_arm
    from ..radau.radau import simulate_radau

    arm = paper_arm()
    voltage = _scenario_voltage(arm)
    started = time.perf_counter()
    simulate_radau(arm, window, voltage=voltage, q0=DEMO_POSE, rtol=1e-6, atol=1e-9)
    wall = time.perf_counter() - started
    return {"naive_window_s": window, "naive_wall_s": wall, "naive_wall_per_sim_s": wall / window}


def _naive_in_subprocess(window: float) -> dict:
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    code = f"import json; from fj_gym.cli.perf import measure_naive; print(json.dumps(measure_naive({window!r})))"
    output = subprocess.run([sys.executable, "-c", code], env=env, check=True, capture_output=True, text=True)
    return json.loads(output.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    """Run the CLI; 0 on success, 2 (one line on stderr) on a bad argument or configuration."""
    from ..sim.stepping import whole_multiple
    from .args import OneLineArgumentParser, finite_positive, output_path

    parser = OneLineArgumentParser(prog="fj-perf", description="Simulator speed on one core.")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--episode", type=float, default=EPISODE_S, help="simulated seconds [s]")
    parser.add_argument("--naive-window", type=float, default=NAIVE_WINDOW_S,
                        help="simulated seconds for the naive reference [s]")
    parser.add_argument("--no-naive", action="store_true", help="skip the (slow) naive reference")
    parser.add_argument("--profile", action="store_true", help="also time each piece of a Newton step")
    parser.add_argument("--write", metavar="PATH", help="also write the figures as Markdown to PATH")
    parser.add_argument("--vector", type=int, default=0, metavar="N",
                        help="also time N `paper` evaluations through the vector env against N serial ones")
    parser.add_argument("--tuning", type=int, default=0, metavar="N",
                        help="also time N training evaluations of the tuning objective (8 draws each)")
    args = parser.parse_args(argv)
    if args.vector < 0:
        parser.error("--vector must be >= 0")
    if args.tuning < 0:
        parser.error("--tuning must be >= 0")
    for option, value in (("--episode", args.episode), ("--naive-window", args.naive_window)):
        finite_positive(parser, option, value)
    try:
        whole_multiple(args.episode, CONTROL_PERIOD_S, "--episode", "the control period")
    except ValueError as error:
        parser.error(str(error))
    if args.write:
        output_path(parser, "--write", args.write)
    try:
        result = _measure(args)
    except ValueError as error:  # a configuration the checks above could not see
        parser.error(str(error))
    if args.json:
        print(json.dumps(result))
        return 0
    print(f"full model, default step {result['dt_s']:g} s (refined up to 1/{result['max_refinement']}), "
          f"contact in all six joints")
    print(f"  steps/s           {result['steps_per_s']:,.0f}   ({result['us_per_step']:.1f} µs/step, "
          f"{result['newton_iterations_per_step']:.2f} Newton iterations/step)")
    print(f"  episode wall      {result['episode_wall_s']:.3f} s for {result['episode_s']:g} s simulated "
          f"({result['steps']} steps, {result['rejected_steps']} rejected)")
    print(f"  contact events    {result['contact_events']}; time in contact {result['fraction_of_time_in_contact']}")
    if result["naive_ratio"] is not None:
        print(f"  naive reference   {result['naive_wall_per_sim_s']:.1f} s wall per simulated s "
              f"(plain NumPy RHS + solve_ivp Radau, {result['naive_window_s']:g} s window)")
        print(f"  speed-up          {result['naive_ratio']:,.0f}x")
    print(f"  closed loop       paper episode ({result['closed_loop_episode_s']:g} s, median of "
          f"{result['closed_loop_repeats']}): {result['closed_loop_wall_s_no_pid']:.2f} s wall "
          f"({result['closed_loop_cpu_s_no_pid']:.2f} s CPU) without PID, "
          f"{result['closed_loop_wall_s_paper_gains']:.2f} s wall ({result['closed_loop_cpu_s_paper_gains']:.2f} s CPU) "
          f"with (10, 23, 25); controller "
          f"{result['controller_us_per_tick']:.1f} µs/tick = {100 * result['controller_share']:.1f}% of the episode")
    for name, micros in result.get("profile_us", {}).items():
        print(f"  {name:<36} {micros:6.2f} µs/call")
    if "vector_env" in result:
        from .perf_vector import markdown

        print(markdown(result["vector_env"]))
    if "tuning_objective" in result:
        from .perf_tuning import markdown as tuning_markdown

        print(tuning_markdown(result["tuning_objective"], result["closed_loop_wall_s_paper_gains"]))
    return 0


def _measure(args) -> dict:
    """Every figure the arguments ask for (and the Markdown file, with --write)."""
    result = measure_compiled(args.episode)
    if not args.no_naive:
        result.update(_naive_in_subprocess(args.naive_window))
        result["naive_ratio"] = result["naive_wall_per_sim_s"] / result["wall_per_sim_s"]
    else:
        result["naive_ratio"] = None
    if args.profile or args.write:
        result["profile_us"] = _profile()
    result.update(measure_closed_loop())
    if args.vector:
        from .perf_vector import vector_figures

        result["vector_env"] = vector_figures(args.vector)
    if args.tuning:
        from .perf_tuning import tuning_figures

        result["tuning_objective"] = tuning_figures(args.tuning)
    if args.write:
        _write_markdown(result, args.write)
    return result


def _profile() -> dict:
    from ..dynamics.arm_system import make_arm_system
    from ..presets import paper_arm
    from ..sim import seated_state
    from .perf_profile import profile_components

    arm = paper_arm()
    system = make_arm_system(arm)
    x, v, hold_voltage, _ = seated_state(arm, DEMO_POSE, system)
    system.inputs.command[:] = hold_voltage
    return profile_components(system, x, v)


def _write_markdown(result: dict, path: str) -> None:
    from pathlib import Path

    lines = [
        "# Simulator performance (`fj-perf`)",
        "",
        "Command: `fj-perf --profile --vector 50 --tuning 25 --write results/perf.md` (one core, except the "
        "vector-env and tuning-objective figures, which use every core; numbers from the machine that ran it).",
        "",
        "| figure | value |",
        "|---|---|",
        f"| base step dt | {result['dt_s']:g} s (dyadic refinement down to dt/{result['max_refinement']}) |",
        f"| steps per second | {result['steps_per_s']:,.0f} |",
        f"| µs per step | {result['us_per_step']:.1f} |",
        f"| Newton iterations per step | {result['newton_iterations_per_step']:.2f} |",
        f"| episode ({result['episode_s']:g} s simulated) wall | {result['episode_wall_s']:.3f} s |",
        f"| steps / rejected | {result['steps']} / {result['rejected_steps']} |",
        f"| contact events per joint | {result['contact_events']} |",
        f"| fraction of time in contact per joint | {result['fraction_of_time_in_contact']} |",
    ]
    if result.get("naive_ratio"):
        lines += [
            f"| naive reference (NumPy RHS + Radau) | {result['naive_wall_per_sim_s']:.1f} s wall per simulated s "
            f"({result['naive_window_s']:g} s window) |",
            f"| speed-up over naive | {result['naive_ratio']:,.0f}x |",
        ]
    lines += [
        f"| closed-loop `paper` episode ({result['closed_loop_episode_s']:g} s), no PID, median of "
        f"{result['closed_loop_repeats']} | {result['closed_loop_wall_s_no_pid']:.2f} s wall, "
        f"{result['closed_loop_cpu_s_no_pid']:.2f} s CPU |",
        f"| closed-loop `paper` episode, gains (10, 23, 25), median of {result['closed_loop_repeats']} | "
        f"{result['closed_loop_wall_s_paper_gains']:.2f} s wall, {result['closed_loop_cpu_s_paper_gains']:.2f} s CPU "
        f"({result['closed_loop_steps'][1]} steps, {result['closed_loop_steps_per_s']:,.0f} steps/s) |",
        f"| controller (backstepping + PID) per tick | {result['controller_us_per_tick']:.1f} µs "
        f"({100 * result['controller_share']:.1f}% of the no-PID episode) |",
    ]
    if "profile_us" in result:
        lines += ["", "## Where a step's time goes", "", "| piece | µs per call |", "|---|---|"]
        lines += [f"| {name} | {micros:.2f} |" for name, micros in result["profile_us"].items()]
    if "vector_env" in result:
        from .perf_vector import markdown

        lines += ["", markdown(result["vector_env"])]
    if "tuning_objective" in result:
        from .perf_tuning import markdown as tuning_markdown

        lines += ["", tuning_markdown(result["tuning_objective"], result["closed_loop_wall_s_paper_gains"])]
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    Path(path).write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    raise SystemExit(main())
