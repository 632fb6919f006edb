"""STL-guided MPC benchmark (issue 5): control-step latency and stlpy 0.3.0's problems.

Run::

    python bench/mpc_speed.py                       # everything ours, ~45 min on 2 shared cores
    python bench/mpc_speed.py --milp-time-limit 0   # without the mixed-integer section, ~28 min
    python bench/mpc_speed.py --quick               # 3 seeds, fewer problems
    python bench/mpc_speed.py --md /tmp/mpc.md --json /tmp/mpc.json   # tables recorded in bench/README.md
    bench/.venv-stlpy/bin/python bench/mpc_speed.py --stlpy   # also stlpy's own solvers

Not a timed test: it prints tables. Threads are pinned to 1 (the machine is shared).

1. Tabletop subtasks, closed loop at 50 Hz on the end-effector velocity model, H = 20: reach a
   pre-grasp pose while avoiding a keep-out circle, and place a held object at an offset from a
   reference inside a time window. Per optimizer: median / p90 control-step latency and whether
   the executed trace satisfies the subtask (exact robustness > 0).
2. stlpy's benchmark problems rebuilt in :mod:`stepstl.control.benchmarks`: per optimizer, over
   10 seeds of the optimizer's random initialization, success (exact robustness > 0 and every
   state / input bound held), robustness and time of a cold solve; for the default optimizer
   also the closed loop (shrinking horizon, warm-started from the shifted plan, the first action
   applied to the model each step) without noise and with velocity noise sigma = 0.05 (double
   integrators; the planner then tightens |v| <= 0.9 and, unless said otherwise, keeps a
   robustness margin of 4 sigma per conjunct; the check uses the true |v| <= 1).
3. The global optimum of each linear problem by stepstl's ``milp`` optimizer (HiGHS), once per
   problem, ``--milp-time-limit`` seconds at most (default 120; 0 skips it).
4. With ``--stlpy`` and stlpy importable: stlpy's ``DrakeSmoothSolver`` (SNOPT on stlpy's smooth
   robustness) on the same problems, same bounds and costs, once per problem.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import statistics
import sys
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np
import torch

from stepstl.errors import OutputExistsError, fresh_output
from stepstl.control import (
    MPC,
    CostConfig,
    DoubleIntegrator,
    EndEffectorConfig,
    EndEffectorKinematics,
    GradientConfig,
    MILPConfig,
    MILPOptimizer,
    MPCConfig,
    SamplingConfig,
)
from stepstl.control.benchmarks import PROBLEMS, BenchmarkProblem, get_problem
from stepstl.control.linearized import LinearizedConfig
from stepstl.stl import And, F, G, signal
from stepstl.stl.robustness import robustness

torch.set_num_threads(1)

# --------------------------------------------------------------------------------------------
# 1. Tabletop subtasks

DT = 0.02
EX, EY, EZ = signal("ee_x"), signal("ee_y"), signal("ee_z")


def _box(center, half) -> object:
    cx, cy, cz = center
    return And((EX >= cx - half, EX <= cx + half, EY >= cy - half, EY <= cy + half,
                EZ >= cz - half, EZ <= cz + half))


def tabletop_signals(obstacle_xy, radius):
    """Signal map: ee_x / ee_y / ee_z (metres) and clear = |p_xy - c| - r (metres)."""
    cx, cy = obstacle_xy

    def signals(states, actions):
        p = states[..., :3]
        d = torch.sqrt((p[..., 0] - cx) ** 2 + (p[..., 1] - cy) ** 2 + 1e-12) - radius
        return {"ee_x": p[..., 0], "ee_y": p[..., 1], "ee_z": p[..., 2], "clear": d}

    return signals


def tabletop_tasks():
    """(name, formula, signals, start state, steps to run)."""
    obstacle, radius = (0.20, -0.07), 0.10
    sig = tabletop_signals(obstacle, radius)
    clear = signal("clear") >= 0.0
    above = EZ >= 0.02
    # reach the pre-grasp pose (1 cm box) within 3 s, never entering the keep-out circle
    reach = And((F(_box((0.35, 0.25, 0.15), 0.01), 0, 3.0, dt=DT),
                 G(clear, 0, 3.0, dt=DT), G(above, 0, 3.0, dt=DT)))
    # place the held object 8 cm left of a mug at (0.30, 0.10): be inside the 1 cm box for
    # 0.2 s at some time in [1, 2] s after the subtask starts, clear of the circle throughout
    target = (0.30, 0.18, 0.06)
    place = And((F(G(_box(target, 0.01), 0, 0.2, dt=DT), 1.0, 2.0, dt=DT),
                 G(clear, 0, 2.2, dt=DT), G(above, 0, 2.2, dt=DT)))
    return [
        ("reach with avoid", reach, sig, np.array([0.0, -0.30, 0.30]), 150),
        ("place at offset in [1, 2] s", place, sig, np.array([0.02, -0.25, 0.20]), 111),
    ]


def tabletop_configs():
    cost = CostConfig(robustness_weight=10.0, action_weight=1e-3, beta=200.0)
    return {
        "slp": MPCConfig(horizon=20, optimizer="slp", cost=cost,
                         linearized=LinearizedConfig(warm_iters=1, trust_region=0.5, spread_weight=0.05,
                                                     keep_margin=0.005)),
        "sampling": MPCConfig(horizon=20, optimizer="sampling", cost=cost,
                              sampling=SamplingConfig(samples=128, iters=2)),
        "gradient": MPCConfig(horizon=20, optimizer="gradient", cost=cost,
                              gradient=GradientConfig(max_iters=4, min_iters=1, lr=0.05)),
    }


def run_tabletop(optimizers, seeds):
    model = EndEffectorKinematics(EndEffectorConfig(dt=DT, v_max=0.5))
    rows = []
    for name, phi, sig, x0, steps in tabletop_tasks():
        for opt in optimizers:
            cfg = tabletop_configs()[opt]
            lat, ok, rhos = [], [], []
            for seed in range(seeds):
                mpc = MPC(model, phi, sig, cfg, generator=torch.Generator().manual_seed(seed))
                x = x0.copy()
                first = True
                for _ in range(steps):
                    r = mpc.step(x)
                    if not first:
                        lat.append(r.solve_time_s)
                    first = False
                    x = x + DT * r.action
                final = mpc.past
                rho = float(robustness(phi, final))
                rhos.append(rho)
                ok.append(rho > 0)
            rows.append({"task": name, "optimizer": opt, "median_ms": 1e3 * statistics.median(lat),
                             "p90_ms": 1e3 * float(np.percentile(lat, 90)),
                             "satisfied": f"{sum(ok)}/{len(ok)}", "robustness": statistics.median(rhos)})
            print(f"  {name:30s} {opt:9s} median {rows[-1]['median_ms']:6.1f} ms  p90 "
                  f"{rows[-1]['p90_ms']:6.1f} ms  satisfied {rows[-1]['satisfied']}  "
                  f"rho {rows[-1]['robustness']:.4f}", flush=True)
    return rows


# --------------------------------------------------------------------------------------------
# 2. stlpy's problems


#: the robustness margin of a noisy closed loop, in units of the noise's sigma: one step of
#: velocity noise moves the next position by sigma per axis, and a tube of 4 sigma around every
#: conjunct leaves room for the largest of the ~50 draws a loop sees
MARGIN_SIGMAS = 4.0
#: mu, the price per unit of a conjunct's robustness under the margin (lambda is 10): mu = 1
#: left EitherOr seeds grazing a region, and a large hinge on the robustness alone (mu = 100)
#: bought robustness with small velocity-bound violations; bench/README.md has the tables
MARGIN_WEIGHT = 3.0


def problem_config(p: BenchmarkProblem, optimizer: str, loop: bool = False,
                   sigma: float = 0.0) -> MPCConfig:
    cost = CostConfig(robustness_weight=10.0, action_weight=p.action_weight,
                      state_weight=p.state_weight, beta=10.0, margin=MARGIN_SIGMAS * sigma,
                      margin_weight=MARGIN_WEIGHT if sigma > 0 else 0.0)
    return MPCConfig(horizon=p.T, shrinking=True, optimizer=optimizer, cost=cost,
                     linearized=LinearizedConfig(starts=4, warm_fallback=loop),
                     sampling=SamplingConfig(samples=512, cold_iters=25),
                     gradient=GradientConfig(cold_starts=32, max_iters=40, lr=0.1))


def _bounds_held(p: BenchmarkProblem, states: np.ndarray, actions: np.ndarray) -> bool:
    d = p.dynamics
    tol = 1e-9
    return bool((states >= d.state_low - tol).all() and (states <= d.state_high + tol).all()
                and (actions >= d.action_low - tol).all() and (actions <= d.action_high + tol).all())


def _trace(p: BenchmarkProblem, states: np.ndarray, actions: np.ndarray) -> dict:
    x = torch.as_tensor(states[None], dtype=torch.float64)
    a = torch.as_tensor(actions[None], dtype=torch.float64)
    return {k: v[0].numpy() for k, v in p.signals(x, a).items()}


def cold(p: BenchmarkProblem, optimizer: str, seed: int):
    mpc = MPC(p.dynamics, p.formula, p.signals, problem_config(p, optimizer),
              generator=torch.Generator().manual_seed(seed))
    r = mpc.solve(p.x0)
    rho = float(robustness(p.formula, _trace(p, r.states, r.actions)))
    ok = rho > 0 and _bounds_held(p, r.states, r.actions)
    return ok, rho, r.solve_time_s, rho > 0


def closed_loop(p: BenchmarkProblem, optimizer: str, seed: int, sigma: float,
                margin: bool = True):
    """Shrinking-horizon closed loop; returns (success, rho, cold time, warm times, spec ok).

    With noise, the planner's model keeps |v| <= 1 - 2 sigma (constraint tightening, so that the
    disturbed velocity stays inside the true box most of the time) and the cost asks for a
    robustness margin of ``MARGIN_SIGMAS`` sigma per conjunct (``CostConfig.margin``; off with
    ``margin=False``); the plant is the true model.
    """
    planner = p.dynamics
    if sigma > 0 and p.dynamics.state_dim == 4:
        planner = DoubleIntegrator(2, p_low=p.dynamics.state_low[:2],
                                   p_high=p.dynamics.state_high[:2], v_max=1.0 - 2 * sigma)
    mpc = MPC(planner, p.formula, p.signals,
              problem_config(p, optimizer, loop=True, sigma=sigma if margin else 0.0),
              generator=torch.Generator().manual_seed(seed))
    rng = np.random.default_rng(1000 + seed)
    x = p.x0.copy()
    states, actions, times = [x.copy()], [], []
    for _ in range(p.T):
        r = mpc.step(x)
        times.append(r.solve_time_s)
        a = r.action
        with torch.no_grad():
            nxt = p.dynamics.step(torch.as_tensor(x[None]), torch.as_tensor(a[None]))[0].numpy()
        if sigma > 0 and p.dynamics.state_dim == 4:
            nxt[2:] += rng.normal(0.0, sigma, size=2)
        x = nxt
        states.append(x.copy())
        actions.append(a)
    S, A = np.asarray(states), np.asarray(actions)
    rho = float(robustness(p.formula, _trace(p, S, A)))
    return rho > 0 and _bounds_held(p, S, A), rho, times[0], times[1:], rho > 0


def run_problems(names, optimizers, default, seeds, loops):
    rows = []
    for name in names:
        p = get_problem(name)
        for opt in optimizers:
            res = [cold(p, opt, s) for s in range(seeds)]
            row = {"problem": name, "optimizer": opt, "mode": "cold",
                       "success": sum(r[0] for r in res) / seeds,
                       "satisfied": sum(r[3] for r in res) / seeds,
                       "robustness": statistics.median(r[1] for r in res),
                       "median_s": statistics.median(r[2] for r in res),
                       "max_s": max(r[2] for r in res)}
            rows.append(row)
            print(f"  {name:32s} {opt:9s} cold  success {row['success']:4.0%}  rho "
                  f"{row['robustness']:7.3f}  median {1e3 * row['median_s']:7.1f} ms  max "
                  f"{1e3 * row['max_s']:7.1f} ms", flush=True)
            if opt != default or not loops:
                continue
            # noisy loops over twice the seeds, with and without the robustness margin: 10
            # seeds move by a seed or two with any change to the SLP
            variants = [(0.0, seeds, True)]
            if p.dynamics.state_dim == 4:
                variants += [(0.05, 2 * seeds, False), (0.05, 2 * seeds, True)]
            for sigma, n, margin in variants:
                res = [closed_loop(p, opt, s, sigma, margin) for s in range(n)]
                warm = [t for r in res for t in r[3]]
                mode = f"closed loop sigma={sigma:g}"
                if sigma > 0:
                    mode += (f", margin {MARGIN_SIGMAS:g} sigma" if margin else ", no margin")
                    mode += f" ({n} seeds)"
                row = {"problem": name, "optimizer": opt, "mode": mode,
                       "success": sum(r[0] for r in res) / n,
                       "satisfied": sum(r[4] for r in res) / n,
                       "robustness": statistics.median(r[1] for r in res),
                       "median_s": statistics.median(warm) if warm else float("nan"),
                       "max_s": max(warm) if warm else float("nan")}
                rows.append(row)
                print(f"  {name:32s} {opt:9s} {mode:44s} success "
                      f"{row['success']:4.0%} (spec {row['satisfied']:4.0%})  rho "
                      f"{row['robustness']:7.3f}  warm median {1e3 * row['median_s']:6.1f} ms  "
                      f"max {1e3 * row['max_s']:7.1f} ms", flush=True)
    return rows


# --------------------------------------------------------------------------------------------
# 4. stlpy's own solvers


def run_stlpy(names):
    from pydrake import solvers

    # stlpy 0.3.0 imports modules that current Drake folded into pydrake.solvers
    for alias in ("branch_and_bound", "all", "mathematicalprogram"):
        sys.modules.setdefault(f"pydrake.solvers.{alias}", solvers)
    import contextlib
    import io

    with contextlib.redirect_stdout(io.StringIO()):
        from stlpy import benchmarks as B
        from stlpy.solvers import DrakeSmoothSolver

    def scenario(name):
        if name.startswith("ReachAvoid"):
            return B.ReachAvoid((7, 8, 8, 9), (3, 5, 4, 6), int(name.split("=")[1][:-1]))
        if name.startswith("EitherOr"):
            return B.EitherOr((7, 8, 8, 9), (1, 2, 6, 7), (7, 8, 4.5, 5.5), (3, 5, 4, 6), 20, 5)
        if name.startswith("NarrowPassage"):
            return B.NarrowPassage(25)
        if name.startswith("RandomMultitarget"):
            return B.RandomMultitarget(1, 5, 2, 25, seed=0)
        if name.startswith("DoorPuzzle"):
            return B.DoorPuzzle(get_problem(name).T, 2)
        if name.startswith("SteppingStones"):
            return B.SteppingStones(15, 15, seed=1)
        return B.NonlinearReachAvoid((7.5, 8.5), 0.75, (3.5, 5), 1.5, 15)

    rows = []
    for name in names:
        ours = get_problem(name)
        sc = scenario(name)
        spec, sysm = sc.GetSpecification(), sc.GetSystem()
        T = ours.T
        solver = DrakeSmoothSolver(spec, sysm, ours.x0, T, k=2.0, verbose=False)
        d = ours.dynamics
        solver.AddControlBounds(d.action_low, d.action_high)
        solver.AddStateBounds(d.state_low, d.state_high)
        Q = np.diag(ours.state_weight)
        R = np.diag(ours.action_weight)
        solver.AddQuadraticCost(Q, R)
        t0 = time.perf_counter()
        with contextlib.redirect_stdout(io.StringIO()):
            x, u, _, _ = solver.Solve()
        elapsed = time.perf_counter() - t0
        if x is None:
            ok, rho = False, float("nan")
        else:
            S, A = x.T, u.T[:-1] if u.shape[1] > T else u.T
            rho = float(robustness(ours.formula, _trace(ours, S, A[:T])))
            ok = rho > 0 and _bounds_held(ours, S, A[:T])
        rows.append({"problem": name, "optimizer": "stlpy DrakeSmoothSolver (SNOPT)", "mode": "cold",
                         "success": float(ok), "satisfied": float(rho > 0), "robustness": rho,
                         "median_s": elapsed, "max_s": elapsed})
        print(f"  {name:32s} stlpy-SNOPT success {ok}  rho {rho:7.3f}  {elapsed:7.2f} s",
              flush=True)
    return rows


# --------------------------------------------------------------------------------------------
# 3. the global optimum: stepstl's mixed-integer optimizer


def run_milp(names, time_limit_s: float, sigma: float = 0.05):
    """One ``milp`` solve per linear problem (deterministic: no seeds), on the problem's model
    and on the noisy loops' tightened one (|v| <= 1 - 2 sigma, at most 60 s). With ``optimal``
    status and no running cost the robustness is the most any plan reaches: a negative value
    proves the instance infeasible, and the tightened optimum bounds the margin any controller
    keeps under the noise."""
    rows = []
    warm = get_problem("ReachAvoid(T=10)")  # untimed: torch.func's first Jacobian compiles
    MPC(warm.dynamics, warm.formula, warm.signals, problem_config(warm, "milp")).solve(warm.x0)
    for name in names:
        p = get_problem(name)
        if p.dynamics.state_dim != 4:
            continue
        tight = DoubleIntegrator(2, p_low=p.dynamics.state_low[:2],
                                 p_high=p.dynamics.state_high[:2], v_max=1.0 - 2 * sigma)
        for model, label, limit in ((p.dynamics, "", time_limit_s),
                                    (tight, f", |v| <= {1 - 2 * sigma:g}", min(time_limit_s, 60.0))):
            cfg = dataclasses.replace(problem_config(p, "milp"),
                                      milp=MILPConfig(time_limit_s=limit))
            opt = MILPOptimizer(cfg.milp)
            r = MPC(model, p.formula, p.signals, cfg, optimizer=opt).solve(p.x0)
            rho = float(robustness(p.formula, _trace(p, r.states, r.actions)))
            ok = rho > 0 and _bounds_held(p, r.states, r.actions)
            status = {0: "optimal", 1: "time limit"}.get(opt.last_status,
                                                         f"status {opt.last_status}")
            binaries = opt.last_size[1]
            rows.append({"problem": name, "optimizer": "milp (HiGHS)",
                         "mode": f"cold{label}, {status}, {binaries} binaries",
                         "success": float(ok), "satisfied": float(rho > 0), "robustness": rho,
                         "median_s": r.solve_time_s, "max_s": r.solve_time_s})
            print(f"  {name:32s} milp{label:12s} {status:10s} success {ok}  rho {rho:7.3f}  "
                  f"{r.solve_time_s:7.2f} s  ({binaries} binaries)", flush=True)
    return rows


# --------------------------------------------------------------------------------------------


def markdown(tab_rows, prob_rows) -> str:
    out = [(f"Machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores "
           f"(shared), torch {torch.__version__}, 1 thread."), ""]
    if tab_rows:
        out += ["### Tabletop subtasks, 50 Hz closed loop, H = 20", "",
                "| subtask | optimizer | median step | p90 step | satisfied | median rho (m) |",
                "|---|---|---|---|---|---|"]
        for r in tab_rows:
            out.append(f"| {r['task']} | {r['optimizer']} | {r['median_ms']:.1f} ms | "
                       f"{r['p90_ms']:.1f} ms | {r['satisfied']} | {r['robustness']:.4f} |")
        out.append("")
    if prob_rows:
        out += ["### stlpy 0.3.0 problems", "",
                ("success = exact robustness > 0 and every state / input bound held; spec = "
                "robustness > 0 alone; times are per solve (cold) or per warm re-plan (loops)."), "",
                "| problem | optimizer | mode | success | spec | median rho | median time | max time |",
                "|---|---|---|---|---|---|---|---|"]
        for r in prob_rows:
            out.append(f"| {r['problem']} | {r['optimizer']} | {r['mode']} | "
                       f"{r['success']:.0%} | {r['satisfied']:.0%} | {r['robustness']:.3f} | "
                       f"{1e3 * r['median_s']:.1f} ms | {1e3 * r['max_s']:.1f} ms |")
    return "\n".join(out) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="3 seeds, 4 problems")
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--optimizers", default="slp,sampling,gradient")
    ap.add_argument("--default", default="slp", help="optimizer run in closed loop")
    ap.add_argument("--problems", default=";".join(PROBLEMS), help="';'-separated names")
    ap.add_argument("--skip-tabletop", action="store_true")
    ap.add_argument("--skip-problems", action="store_true")
    ap.add_argument("--no-loops", action="store_true", help="cold solves only")
    ap.add_argument("--stlpy", action="store_true", help="also run stlpy's DrakeSmoothSolver")
    ap.add_argument("--milp-time-limit", type=float, default=120.0,
                    help="seconds per mixed-integer solve (0: skip that section)")
    ap.add_argument("--md", help="write the tables as markdown here")
    ap.add_argument("--json", help="write the rows as JSON here")
    ap.add_argument("--force", action="store_true", help="overwrite --md / --json files")
    args = ap.parse_args(argv)
    for path in (args.md, args.json):  # stop before the long run, not after it
        if path:
            try:
                fresh_output(path, overwrite=args.force)
            except OutputExistsError as exc:
                ap.error(str(exc))
    seeds = 3 if args.quick else args.seeds
    names = [n for n in args.problems.split(";") if n]
    if args.quick:
        names = names[:1] + [n for n in names if n.startswith(("EitherOr", "Narrow", "Random"))]
    opts = [o for o in args.optimizers.split(",") if o]
    tab_rows, prob_rows = [], []
    if not args.skip_tabletop:
        print("tabletop subtasks (50 Hz, H = 20):", flush=True)
        tab_rows = run_tabletop(opts, min(seeds, 3))
    if not args.skip_problems:
        print("stlpy problems:", flush=True)
        prob_rows = run_problems(names, opts, args.default, seeds, not args.no_loops)
        if args.milp_time_limit > 0:
            print("global optimum (milp, HiGHS):", flush=True)
            prob_rows += run_milp(names, args.milp_time_limit)
        if args.stlpy:
            try:
                prob_rows += run_stlpy(names)
            except ImportError as exc:
                print(f"  stlpy not importable ({exc}); run with bench/.venv-stlpy/bin/python")
    md = markdown(tab_rows, prob_rows)
    print(md)
    if args.md:
        with open(args.md, "w") as fh:
            fh.write(md)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"tabletop": tab_rows, "problems": prob_rows}, fh, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
