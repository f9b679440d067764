"""Speed of one run against its Drake floor, per default run, and of the default `stsmc run`.

    python benchmarks/bench_run.py [--params params.yaml] [--repeat 5] [--json FILE] [--skip-cli]

For each controller × condition of the parameter file (10 s at 1 kHz by default) it measures,
in this one process, the median over --repeat of:
  - simulation: `Simulator.Initialize` + `AdvanceTo` of the run (controller, plant, forces);
  - floor: the same diagram (same plant, forces, integrator, duration) with the controller
    replaced by a constant torque (`drake.simulate_floor`), timed in turn with the run;
    ratio = the median of the pairs' simulation / floor (robust to a machine's drift);
  - λ: the true lumped uncertainty after an uncertain run; log: writing its MCAP file.
It then times the floor's ingredients (the plant alone, viscous friction as joint damping, the
disturbance as a `Sine` source, Coulomb friction symbolic or compiled) to show where the
uncertain floor goes, and the wall time of the default `stsmc run` (six runs, two workers,
start-up included) as a user runs it. `--json FILE` writes
{"runs": {"hostsmc-uncertain": {"simulation_s", "floor_s", "ratio", "lambda_s", "log_s"}, …},
 "floor_parts": {…}, "stsmc_run_wall_s": …}. Timings, not assertions: a measurement script.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def median_of(repeat: int, function) -> float:
    return statistics.median(function() for _ in range(repeat))


def floor_parts(params, repeat: int) -> dict[str, float]:
    """The uncertain floor taken apart: each diagram is the uncertain plant at constant torque
    for the run's duration, with the same forces F(q̇) = B q̇ + F_c tanh(q̇/v_s) and τ_d(t)
    made one way or another (every way exact: the same expressions in double precision)."""
    import numpy as np
    from numba import njit
    from pydrake.multibody.plant import MultibodyPlant
    from pydrake.symbolic import Variable, sin, tanh
    from pydrake.systems.framework import BasicVector, DiagramBuilder, LeafSystem
    from pydrake.systems.primitives import ConstantVectorSource, SymbolicVectorSystem

    from stsmc.models.puma560 import add_puma
    from stsmc.pipeline.control.reference import Reference
    from stsmc.pipeline.sim.drake import add_friction, disturbance_source, make_simulator
    from stsmc.pipeline.sim.run import JointForces, compiled_model, plant_variation

    sim = params.simulation
    condition = params.conditions.get("uncertain")
    forces = JointForces(condition)
    q0 = Reference(params.reference).initial_position()
    hold = compiled_model().inverse_dynamics(q0, np.zeros(6), np.zeros(6))

    def symbolic_forces():
        """−F(q̇) − τ_d(t) as one SymbolicVectorSystem (what runs used before)."""
        t = Variable("t")
        x = [Variable(f"x{i}") for i in range(12)]
        out = [-(forces.viscous[i] * x[6 + i] + forces.coulomb[i] * tanh(x[6 + i] / forces.smoothing)
                 + forces.amplitude[i] * sin(forces.omega[i] * t + forces.phase[i])) for i in range(6)]
        dummy = Variable("unused")
        return SymbolicVectorSystem(time=t, state=[dummy], dynamics=[0.0 * dummy], input=x, output=out)

    @njit(cache=True)
    def compiled_forces(t, v, viscous, coulomb, smoothing, amplitude, omega, phase):
        return -(viscous * v + coulomb * np.tanh(v / smoothing) + amplitude * np.sin(omega * t + phase))

    class CompiledForces(LeafSystem):
        """The same forces from a Python output calling a compiled function."""

        def __init__(self):
            super().__init__()
            self.DeclareVectorInputPort("x", 12)
            self.DeclareVectorOutputPort("force", BasicVector(6), self._calc)

        def _calc(self, context, output):
            x = self.get_input_port(0).Eval(context)
            output.SetFromVector(compiled_forces(
                context.get_time(), x[6:], forces.viscous, forces.coulomb, forces.smoothing,
                forces.amplitude, forces.omega, forces.phase))

    def timed(kind: str) -> float:
        builder = DiagramBuilder()
        plant = MultibodyPlant(0.0)
        add_puma(plant, variation=plant_variation(condition))
        if kind.startswith("DoorHinge"):
            add_friction(plant, forces)
        plant.Finalize()
        plant = builder.AddSystem(plant)
        source = builder.AddSystem(ConstantVectorSource(hold))
        builder.Connect(source.get_output_port(0), plant.get_actuation_input_port())
        system = None
        if kind.startswith("SymbolicVectorSystem"):
            system = symbolic_forces()
        elif kind.startswith("Python output"):
            system = CompiledForces()
        elif kind.endswith("+ Sine (as runs)"):
            system = disturbance_source(forces)
        if system is not None:
            system = builder.AddSystem(system)
            if system.num_input_ports() > 0:
                builder.Connect(plant.get_state_output_port(), system.get_input_port(0))
            builder.Connect(system.get_output_port(0), plant.get_applied_generalized_force_input_port())
        simulator = make_simulator(builder.Build(), sim)
        plant.SetPositions(plant.GetMyMutableContextFromRoot(simulator.get_mutable_context()), q0)
        start = time.perf_counter()
        simulator.Initialize()
        simulator.AdvanceTo(sim.duration)
        return time.perf_counter() - start

    kinds = ("plant alone (no forces)", "SymbolicVectorSystem (before)",
             "Python output, compiled forces", "DoorHinge friction only",
             "DoorHinge + Sine (as runs)")
    timed("Python output, compiled forces")  # compile / load the kernel first
    return {kind: median_of(repeat, lambda kind=kind: timed(kind)) for kind in kinds}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--params", default=str(REPO / "params.yaml"))
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--json", type=Path, default=None, help="write the figures as JSON")
    parser.add_argument("--skip-cli", action="store_true", help="do not time the full `stsmc run`")
    args = parser.parse_args()

    from stsmc.pipeline.config import load_params
    from stsmc.pipeline.control.design import resolve_gains
    from stsmc.pipeline.interfaces import CONDITION_NAMES, CONTROLLER_NAMES
    from stsmc.pipeline.io.logs import write_run_log
    from stsmc.pipeline.io.provenance import provenance
    from stsmc.pipeline.sim.drake import simulate_floor, simulate_run

    params = load_params(args.params)
    start = time.perf_counter()
    gains = resolve_gains(params)
    print(f"gain design (bounds along the reference): {time.perf_counter() - start:.3f} s")
    metadata = {"params": params.simulation_dict(), "gains": gains, **provenance(params.hash())}
    duration = params.simulation.duration
    print(f"{duration:g} s per run at Ts = {params.simulation.control_period * 1e3:g} ms, "
          f"integrator {params.simulation.integrator}; median of {args.repeat}\n")
    # warm-up: load the compiled kernels from the disk cache (or compile them, once per machine)
    warm = time.perf_counter()
    simulate_run(params=params, controller_name="hostsmc", condition_name="uncertain", gains=gains)
    print(f"first run in this process (kernels loaded or compiled): {time.perf_counter() - warm:.2f} s\n")
    for controller in CONTROLLER_NAMES:  # the first runs of a process are ≈ 20 % slower: warm up
        simulate_run(params=params, controller_name=controller, condition_name="certain", gains=gains)
        simulate_floor(params=params, condition_name="uncertain")
    header = (f"{'run':<19}{'simulation':>11}{'floor':>8}{'ratio':>7}{'×RT':>7}"
              f"{'λ':>8}{'log':>8}  [s]")
    print(header)
    print("-" * len(header))
    runs: dict[str, dict[str, float]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for controller in CONTROLLER_NAMES:
            for condition in CONDITION_NAMES:
                simulation, lam, log = [], [], []
                floors, ratios = [], []
                for _ in range(args.repeat):  # run and floor in turn, the ratio pair by pair

                    outcome = simulate_run(params=params, controller_name=controller,
                                           condition_name=condition, gains=gains, metadata=metadata)
                    simulation.append(outcome.simulation_time)
                    lam.append(outcome.lambda_time)
                    begin = time.perf_counter()
                    write_run_log(Path(tmp) / "run.mcap", outcome.log)
                    log.append(time.perf_counter() - begin)
                    floors.append(simulate_floor(params=params, condition_name=condition))
                    ratios.append(simulation[-1] / floors[-1])
                row = {
                    "simulation_s": statistics.median(simulation),
                    "floor_s": statistics.median(floors),
                    "lambda_s": statistics.median(lam),
                    "log_s": statistics.median(log),
                }
                row["ratio"] = statistics.median(ratios)
                runs[f"{controller}-{condition}"] = row
                print(f"{controller + '-' + condition:<19}{row['simulation_s']:>11.3f}"
                      f"{row['floor_s']:>8.3f}{row['ratio']:>7.2f}{duration / row['simulation_s']:>7.1f}"
                      f"{row['lambda_s']:>8.3f}{row['log_s']:>8.3f}")
    parts = floor_parts(params, args.repeat)
    print("\nthe uncertain floor taken apart (constant torque, same plant and integrator):")
    for kind, seconds in parts.items():
        print(f"  {kind:<24}{seconds:>7.3f} s")
    print(
        "  Runs use the last: Drake's DoorHinge force element is exactly F(q̇) = B q̇ + F_c tanh(q̇/v_s)\n"
        "  (no static friction, spring or catch), evaluated inside the plant, and a Sine source is\n"
        "  exactly τ_d(t). What is left above the plant alone is the disturbance's extra system\n"
        "  (one more input port evaluated at every integrator stage); τ_d(t) cannot go into the plant\n"
        "  itself (no time-dependent force element) nor into the controller's held torque (it is not\n"
        "  constant over Ts), so no exact path is cheaper."
    )
    result = {"runs": runs, "floor_parts": parts}
    if not args.skip_cli:
        with tempfile.TemporaryDirectory() as tmp:
            begin = time.perf_counter()
            subprocess.run([str(Path(sys.executable).with_name("stsmc")), "run", "--params", args.params,
                            "--out", tmp, "--quiet"], check=True, cwd=REPO)
            wall = time.perf_counter() - begin
            result["stsmc_run_wall_s"] = wall
            print(f"\ndefault `stsmc run` (6 runs, 2 workers, incl. start-up): {wall:.2f} s wall")
    if args.json is not None:
        from machine import describe, figure

        summary = [figure(f"Drake run with the compiled control step, a default {duration:g} s run",
                          [r["simulation_s"] for r in runs.values()], "s"),
                   figure("run / its floor (paired)", [r["ratio"] for r in runs.values()], "-"),
                   figure("MCAP log write", [r["log_s"] for r in runs.values()], "s")]
        if "stsmc_run_wall_s" in result:
            summary.append(figure("default `stsmc run` wall time", result["stsmc_run_wall_s"], "s"))
        result = {"machine": describe(), "summary": summary, **result}
        args.json.write_text(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
