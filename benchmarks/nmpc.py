"""Nonlinear MPC (thesis ch. 1, appendix D, E.1.1/E.1.2): wall time per step in the closed loop.

Writes ``benchmarks/results/nmpc.json``. Every configuration runs in its own child process with
one BLAS/OpenMP thread (acados itself is built without OpenMP), pinned to one core, with the
garbage collector off during the loop (as a real-time loop would run). The loop is
``motioncue.simulate`` on the slalom (emulator included); what is timed is the controller:

* ``feedback``: the feedback phase of ``NonlinearMPC.step`` - state feedback, the newest
  preview, the command and its leg-range check: the latency after a measurement. With the
  default advanced step this is the QP's tangential predictor (one HPIPM back-solve) and the
  check of the legs' margins; with ``feedback='qp'`` (the ``*_qp_feedback`` rows) the
  preview enters through the exact gradient correction and the prepared QP is solved
  (acados ``rti_phase = 2``);
* ``preparation``: the preparation phase for the next sample - shift (D.7), adaptive weights,
  linearisation, condensing (``rti_phase = 1``) and, with the advanced step, the QP;
* ``total``: the whole ``step`` call as the harness times it (both phases and glue).

The machine is a shared 2-core VM: the load average is recorded next to every number. The
timing grids run back to back at normal priority, pinned to one core. The default is also
measured at SCHED_FIFO priority (what a real-time cueing loop uses; root only) and paced to
real time like the server's loop (after each sample the child sleeps until the next period,
so the kernel's real-time throttling never stalls it); on this VM the idle time between
samples makes every step slower (caches and clocks go cold), so that number is reported but
not the headline. ``default_paced_sleep`` and ``default_paced_spin`` pace the default at
normal priority, waiting asleep or spinning (the server's ``wait`` option): the spinning loop
runs at the speed of the back-to-back grid, the sleeping one does not.
Tracking with the "known" preview shows what the 2 s look-ahead buys.

Grids (the thesis' E.1.1 and E.1.2): N in {20, 50, 100, 200} at Ts = 0.01 s and Ts in
{0.05, 0.02, 0.01, 0.005} s at N = 50; graded grids that look 2 s ahead; legs as states
instead of path constraints; the adaptive-weight modes on the double slalom (E.1.4); the
layout before 2026-12-13 (three tilt axes, acados' forward ERK sensitivities) and each change
alone; the cost of the optional leg-speed constraints and of the full vestibular order.
``machine_jitter_floor`` is the spread of a fixed ~3 ms workload on the same pinned core: the
p99/median that the machine alone produces. ``acados_breakdown`` splits the phases of the
QP-feedback configuration with acados' own timers: in the feedback phase the QP's partial
condensing (``qp_xcond``) and the interior-point iterations (``qp_solver_call``); in the
preparation phase the linearisation (``lin``).

The ratios of two controllers (``product_default``, ``formulation_cost``, ``rows_cost``,
``attitude_limit_cost``: :data:`RATIOS`) are not taken from two child processes, which a
shared VM's drifting speed moves by +-20 % against each other: one child records both
controllers' closed loops on the slalom and then replays the records, timing the two in turns
sample by sample (:func:`_interleaved`).
"""

from __future__ import annotations

import copy
import gc
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from _common import jitter_floor, machine, pin, timing_stats  # benchmarks/ is on sys.path (script dir, bench.run)

TARGETS = {"n50_ts001_total_p99_s": 0.005, "n50_ts001_feedback_p99_s": 0.002,
           "look_ahead_2s_total_p99_s": 0.010}

_ISSUE_ROWS = ("Constraints(rotation_excess=False, rotation_ceiling=None, yaw_ceiling=None, "
               "perceived_yaw=None, attitude_limit=None)")
# name -> (config expression evaluated in the child, scenario)
_FINE = "Integrator(max_step=0.025)"   # ERK2 stays stable: 0.025 s * 62.5 rad/s = 1.56 < 2
CONFIGS = {
    # what make("nmpc") gives a user (its graded 2 s horizon, weights and integrator), timed
    # against N50_Ts0.01 (the default until 2026-12-17) in the same run: ``product_default``
    "make_default": ("make('nmpc', platform=StewartPlatform.preset('davsi'), dt=0.01).config",
                     "slalom"),
    **{f"N{n}_Ts0.01": (f"NMPCConfig(dt=0.01, time_steps=uniform_steps({n}, 0.01))", "slalom")
       for n in (20, 50, 100, 200)},
    **{f"N50_Ts{ts}": (f"NMPCConfig(dt={ts}, time_steps=uniform_steps(50, {ts}))", "slalom")
       for ts in (0.05, 0.02, 0.005)},
    "graded_2s_N56": ("NMPCConfig(time_steps=graded_steps(0.01, 20, 36, 0.05), "
                      f"integrator={_FINE})", "slalom"),
    "graded_2s_N41": ("NMPCConfig(time_steps=(0.01,) * 10 + (0.02,) * 15 + (0.1,) * 16, "
                      f"integrator={_FINE})", "slalom"),
    "N50_Ts0.01_legs_as_states": ("NMPCConfig(legs='state')", "slalom"),
    # before/after of the problem layout: the thesis' three tilt axes with acados' own ERK
    # sensitivities (the default until 2026-12-13), and each of the two changes alone
    "N50_Ts0.01_thesis_layout": ("NMPCConfig(tilt_axes='roll_pitch_yaw', "
                                 "integrator=Integrator(sensitivities='forward'))", "slalom"),
    "N50_Ts0.01_forward_sens": ("NMPCConfig(integrator=Integrator(sensitivities='forward'))",
                                "slalom"),
    "N50_Ts0.01_yaw_tilt": ("NMPCConfig(tilt_axes='roll_pitch_yaw')", "slalom"),
    # the controller when issue 13 was filed: no bound on the total roll/pitch/yaw rate
    # (Constraints.rotation_excess, .rotation_ceiling, .yaw_ceiling) nor on the perceived yaw
    # (.perceived_yaw) nor on the total roll and pitch (.attitude_limit), and the QP condensed
    # to N // 5 = 10 blocks (the rule until 2026-12-18), timed against N50_Ts0.01 in the same
    # run: ``formulation_cost``
    "N50_Ts0.01_issue_constraints": (f"NMPCConfig(constraints={_ISSUE_ROWS}, "
                                     "solver=SolverOptions(qp_cond_n=10))", "slalom"),
    # the same rows with today's condensing, timed against N50_Ts0.01: ``rows_cost``, what
    # the rows cost at equal solver settings
    "N50_Ts0.01_issue_rows": (f"NMPCConfig(constraints={_ISSUE_ROWS})", "slalom"),
    # what the optional parts of the QP cost
    "N50_Ts0.01_no_leg_speed": ("NMPCConfig(constraints=Constraints(leg_velocity=False))",
                                "slalom"),
    "N50_Ts0.01_no_perceived_yaw": ("NMPCConfig(constraints=Constraints(perceived_yaw=None))",
                                    "slalom"),
    # without the bound on the total roll and pitch (its brake in the rate rows), timed
    # against N50_Ts0.01: ``attitude_limit_cost``
    "N50_Ts0.01_no_attitude_limit": ("NMPCConfig(constraints=Constraints(attitude_limit=None))",
                                     "slalom"),
    "N50_Ts0.01_reduced_vestibular": ("NMPCConfig(vestibular_order='reduced')", "slalom"),
    "graded_2s_N41_forward_sens": ("NMPCConfig(time_steps=(0.01,) * 10 + (0.02,) * 15 + "
                                   "(0.1,) * 16, integrator=Integrator(max_step=0.025, "
                                   "sensitivities='forward'))", "slalom"),
    # the thesis' RTI feedback (the prepared QP solved in the feedback phase; the default
    # until the advanced step, 2026-12-13)
    "N50_Ts0.01_qp_feedback": ("NMPCConfig(solver=SolverOptions(feedback='qp'))", "slalom"),
    "graded_2s_N41_qp_feedback": ("NMPCConfig(time_steps=(0.01,) * 10 + (0.02,) * 15 + "
                                  "(0.1,) * 16, integrator=Integrator(max_step=0.025), "
                                  "solver=SolverOptions(feedback='qp'))", "slalom"),
    **{f"slalom2x_{mode}": (f"NMPCConfig(adaptive=AdaptiveWeights(mode='{mode}'))", "slalom2x")
       for mode in ("constant", "measured", "predicted")},
}
QUICK = ("make_default", "N20_Ts0.01", "N50_Ts0.01", "N50_Ts0.01_qp_feedback", "N50_Ts0.02", "graded_2s_N41")
TIMING = [n for n in CONFIGS if not n.startswith("slalom2x")]
ADAPTIVE = [n for n in CONFIGS if n.startswith("slalom2x")]
KNOWN = ("N50_Ts0.01", "graded_2s_N41", "N200_Ts0.01")


class _Paced:
    """Wraps an MCA: times its ``step`` (wall and this thread's CPU time) and waits out the
    rest of the sample period, asleep (``wait="sleep"``) or spinning (``"spin"``, as
    ``ServerConfig.wait``); ``wait=""``: back to back."""

    def __init__(self, mca, wait: str = "sleep"):
        self.mca, self.name, self.dt, self.horizon = mca, mca.name, mca.dt, mca.horizon
        self.times, self.cpu = [], []
        self._next = None
        self.wait = wait

    def reset(self, state):
        self.mca.reset(state)
        self._next = None

    def step(self, inp, state):
        tic, cpu = time.perf_counter(), time.thread_time()
        cmd = self.mca.step(inp, state)
        toc = time.perf_counter()
        self.cpu.append(time.thread_time() - cpu)
        self.times.append(toc - tic)
        if not self.wait:
            return cmd
        self._next = (tic if self._next is None else self._next) + self.dt
        if self._next <= toc:
            self._next = toc
        elif self.wait == "spin":
            while time.perf_counter() < self._next:
                pass
        else:
            time.sleep(self._next - toc)
        return cmd

    def diagnostics(self):
        return self.mca.diagnostics()



def _config(name: str):
    """The ``NMPCConfig`` of :data:`CONFIGS` ``[name]``: its expression evaluated with the
    names it may use."""
    from motioncue.cueing import make  # noqa: F401
    from motioncue.platform import StewartPlatform  # noqa: F401
    from motioncue.cueing.nmpc import (AdaptiveWeights, Constraints, Integrator,  # noqa: F401
                                       NMPCConfig, SolverOptions, graded_steps, uniform_steps)

    return eval(CONFIGS[name][0])  # noqa: S307 - expressions of this file only


def _measure(name: str, quick: bool, paced: str = "", prediction: str = "constant") -> dict:
    """Child process: build the controller, run the closed loop, return timings and tracking."""
    from motioncue import scenarios, simulate
    from motioncue.reference import ReferenceConfig
    from motioncue.cueing.nmpc import NonlinearMPC

    expr, scen = CONFIGS[name]
    cfg = _config(name)
    tic = time.perf_counter()
    mca = NonlinearMPC(cfg)
    build_s = time.perf_counter() - tic
    sc = scenarios.get(scen)
    duration = 6.0 if quick else None
    mca.reset(None)
    gc.collect()
    gc.disable()
    load0 = os.getloadavg()
    loop = _Paced(mca, paced)
    try:
        res = simulate(sc, loop, duration=duration, reference=ReferenceConfig(prediction=prediction))
    finally:
        gc.enable()
    step_times = np.asarray(loop.times)
    d = res.diagnostics
    skip = 2      # the first step prepares the first QP inside the feedback phase
    tr = res.indicators()["tracking"]
    lo, hi = res.leg_range
    near = np.minimum(res.legs - lo, hi - res.legs) < 0.1
    return {
        "config": name, "expression": expr, "scenario": scen,
        "N": cfg.N, "dt_s": cfg.dt, "look_ahead_s": cfg.look_ahead,
        "nx": mca.model.nx, "nu": mca.model.nu, "nh": mca.model.nh,
        "integrator_steps": int(sum(cfg.integrator.steps_for(h) for h in cfg.time_steps)),
        "build_s": build_s, "compiled": bool(mca.solver.compiled),
        "feedback": timing_stats(d["feedback_time"][skip:]),
        "preparation": timing_stats(d["preparation_time"][skip:]),
        "total": timing_stats(step_times[skip:]),
        # the same steps in this thread's CPU time (on a VM the host's steal counts too, so it
        # moves with the wall time there; on a dedicated machine it leaves out preemption)
        "total_cpu": timing_stats(np.asarray(loop.cpu)[skip:]),
        "qp_iterations_median": float(np.median(d["qp_iter"][skip:])),
        "qp_iterations_max": float(np.max(d["qp_iter"][skip:])),
        "overruns": int(np.count_nonzero(step_times[skip:] > cfg.dt)),
        "paced": paced, "prediction": prediction,
        "rmse": {ch: tr[ch]["rmse"] for ch in tr}, "cc": {ch: tr[ch]["cc"] for ch in tr},
        "leg_min_m": float(res.legs.min()), "leg_max_m": float(res.legs.max()),
        "peak_leg_speed_mps": float(np.abs(res.leg_rates).max()),
        "peak_leg_speed_near_limit_mps": float(np.abs(res.leg_rates[near]).max()) if near.any() else 0.0,
        "events": res.event_counts(),
        "failures": {k: float(d[k][-1]) for k in ("solver_failures", "fallback_plan",
                                                   "fallback_neutral", "command_clamped")},
        "tilt_rate_ratio_max": float(np.max(d["tilt_rate_ratio"])),
        # measured roll/pitch rate beyond the reference over Table 1 (absent before 2026-12-17)
        "rotation_rate_ratio_max": float(np.max(d["rotation_rate_ratio"]))
        if "rotation_rate_ratio" in d else None,
        "simulated_s": float(res.t[-1]),
        "loadavg_before": list(load0), "loadavg_after": list(os.getloadavg()),
    }


_STATS = ("time_tot", "time_lin", "time_qp", "time_qp_solver_call", "time_qp_xcond")


def _breakdown(name: str) -> dict:
    """Child process: where acados spends each phase (its own timers, medians over 4 s of the
    slalom). Reading the timers costs Python time, so this run is not one of the timed ones."""
    from motioncue import scenarios, simulate
    from motioncue.cueing.nmpc import NonlinearMPC

    mca = NonlinearMPC(_config(name))
    s, rec = mca.solver._solver, {"feedback": [], "preparation": []}
    feedback, prepare = mca.solver.feedback, mca.solver.prepare

    def read(phase):
        rec[phase].append([float(np.ravel(s.get_stats(k))[0]) for k in _STATS])

    def fb(x0):
        out = feedback(x0)
        read("feedback")
        return out

    def prep():
        out = prepare()
        read("preparation")
        return out

    mca.solver.feedback, mca.solver.prepare = fb, prep
    gc.disable()
    simulate(scenarios.get(CONFIGS[name][1]), mca, duration=4.0)
    gc.enable()
    out = {"config": name}
    for phase, rows in rec.items():
        med = np.median(np.asarray(rows[2:]), axis=0)
        # the QP timers belong to phase 2, the linearisation to phase 1
        keys = ("time_tot", "time_qp", "time_qp_solver_call", "time_qp_xcond") \
            if phase == "feedback" else ("time_tot", "time_lin")
        out[phase] = {f"{k[5:]}_median_s": float(v) for k, v in zip(_STATS, med) if k in keys}
    return out


class _Recorder:
    """Wraps an MCA in closed loop and keeps a copy of what ``reset`` and each ``step`` got."""

    def __init__(self, mca):
        self.mca, self.name, self.dt, self.horizon = mca, mca.name, mca.dt, mca.horizon
        self.start, self.calls, self.commands = None, [], []

    def reset(self, state):
        self.start = copy.deepcopy(state)
        self.mca.reset(state)

    def step(self, inp, state):
        self.calls.append((copy.deepcopy(inp), copy.deepcopy(state)))
        cmd = self.mca.step(inp, state)
        self.commands.append(np.asarray(cmd.pose, dtype=float).copy())
        return cmd

    def diagnostics(self):
        return self.mca.diagnostics()


def _interleaved(old: str, new: str, quick: bool) -> dict:
    """Child process: ``new``'s step time over ``old``'s with the two timed step by step in
    turns, in one process.

    Each controller first runs its own closed loop on the configuration's drive (untimed) and
    its inputs and measured states are recorded; then both are reset and replayed through
    those records, sample ``k`` of one right after sample ``k`` of the other (the order
    swapped every sample). A controller is deterministic, so the replay solves the very QPs of
    its closed loop; and the two are timed microseconds apart, so a drift of the machine's
    speed, which moves two child processes run one after the other by +-20 % on a shared VM,
    is common to both. The ratio is that of the medians over the samples after the drive has
    started (``active``: the slalom's first 2.5 s hold the vehicle still)."""
    from motioncue import scenarios, simulate
    from motioncue.cueing.nmpc import NonlinearMPC

    scen = CONFIGS[new][1]
    if CONFIGS[old][1] != scen:
        raise ValueError(f"{old} and {new} run on different drives")
    sc = scenarios.get(scen)
    duration = 6.0 if quick else None
    runs = []
    for name in (old, new):
        rec = _Recorder(NonlinearMPC(_config(name)))
        simulate(sc, rec, duration=duration)
        runs.append(rec)
    n = min(len(r.calls) for r in runs)
    wall = np.zeros((2, n))
    cpu = np.zeros((2, n))
    poses = np.zeros((2, n, 6))
    for r in runs:
        r.mca.reset(copy.deepcopy(r.start))
    gc.collect()
    gc.disable()
    try:
        for k in range(n):
            for i in ((0, 1) if k % 2 == 0 else (1, 0)):
                inp, state = runs[i].calls[k]
                tic, c0 = time.perf_counter(), time.thread_time()
                cmd = runs[i].mca.step(inp, state)
                wall[i, k] = time.perf_counter() - tic
                cpu[i, k] = time.thread_time() - c0
                poses[i, k] = cmd.pose
    finally:
        gc.enable()
    t = np.asarray(sc.t[:n])
    f, w = np.asarray(sc.f)[:n], np.asarray(sc.omega)[:n]
    active = np.flatnonzero(np.any(np.abs(f - f[0]) > 1e-9, axis=1)
                            | np.any(np.abs(w - w[0]) > 1e-9, axis=1))
    first = int(active[0]) if active.size else 2
    sel = slice(max(first, 2), n)
    ratio = float(np.median(wall[1, sel]) / np.median(wall[0, sel]))
    # the same over each tenth of the samples: the spread of the ratio within the run
    blocks = [float(np.median(b1) / np.median(b0)) for b0, b1 in
              zip(np.array_split(wall[0, sel], 10), np.array_split(wall[1, sel], 10))]
    return {"config": new, "versus": old, "scenario": scen, "samples": int(wall[0, sel].size),
            "from_s": float(t[sel.start]) if t.size > sel.start else 0.0,
            "old": timing_stats(wall[0, sel]), "new": timing_stats(wall[1, sel]),
            "median_ratio": ratio, "block_ratios": blocks,
            "cpu_median_ratio": float(np.median(cpu[1, sel]) / np.median(cpu[0, sel])),
            "median_within_10_percent": ratio <= 1.10,
            # the replay's commanded poses against the closed loop's (0: the same QPs)
            "replay_max_pose_difference": float(max(
                np.max(np.abs(poses[i] - np.asarray(runs[i].commands[:n]))) for i in (0, 1)))}


def _child(name: str, quick: bool, realtime: bool = False, prediction: str = "constant",
           pace: str = "") -> dict:
    """``realtime``: SCHED_FIFO and paced asleep; ``pace``: paced (``"sleep"``/``"spin"``) at
    normal priority."""
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", MKL_NUM_THREADS="1",
               MOTIONCUE_BENCH_RT="1" if realtime else "0", MOTIONCUE_BENCH_PACE=pace)
    cmd = [sys.executable, str(Path(__file__).resolve()), "--child", name, "1" if quick else "0",
           prediction]
    out = subprocess.run(cmd, env=env, capture_output=True, text=True)
    if out.returncode != 0:
        return {"config": name, "error": out.stderr.strip().splitlines()[-5:]}
    return json.loads(out.stdout.strip().splitlines()[-1])




#: the step-time ratios the issue asks for, each ``(old, new)`` timed by :func:`_interleaved`:
#: make("nmpc") against the uniform N = 50 it replaced as the default, the controller against
#: the one of the issue's filing, the rows alone at equal solver settings, and the bound on
#: the total roll and pitch
RATIOS = {"product_default": ("N50_Ts0.01", "make_default"),
          "formulation_cost": ("N50_Ts0.01_issue_constraints", "N50_Ts0.01"),
          "rows_cost": ("N50_Ts0.01_issue_rows", "N50_Ts0.01"),
          "attitude_limit_cost": ("N50_Ts0.01_no_attitude_limit", "N50_Ts0.01")}


def run(out_path, quick: bool = False) -> dict:
    """Measure every configuration (a few with ``quick``); write and return the JSON dict."""
    timing = {name: _child(name, quick) for name in TIMING if not quick or name in QUICK}
    ratios = {key: _child(f"{old},{new}", quick, prediction="interleave")
              for key, (old, new) in RATIOS.items()}
    rt = _child("N50_Ts0.01", quick, realtime=True)
    paced = {w: _child("N50_Ts0.01", quick, pace=w) for w in ("sleep", "spin")}
    breakdown = [_child(name, quick, prediction="breakdown")
                 for name in ("N50_Ts0.01_qp_feedback",)]
    floor = _child("jitter", quick, prediction="jitter")
    adaptive = {} if quick else {name: _child(name, quick) for name in ADAPTIVE}
    known = {} if quick else {name: _child(name, quick, prediction="known") for name in KNOWN}
    results = timing
    default = timing["N50_Ts0.01"]
    ahead = {k: v for k, v in results.items() if v.get("look_ahead_s", 0) >= 2.0 - 1e-9
             and "total" in v}
    best_ahead = min(ahead.values(), key=lambda r: r["total"]["p99_s"]) if ahead else None

    def meets(r, key, phase):
        return None if r is None or phase not in r else r[phase]["p99_s"] <= TARGETS[key]

    out = {
        "benchmark": "nmpc",
        "threads": 1,
        "targets": TARGETS,
        "default": {"config": "N50_Ts0.01", **{k: default.get(k) for k in
                    ("feedback", "preparation", "total", "priority", "paced", "loadavg_before")}},
        "default_realtime_paced": {k: rt.get(k) for k in
                                   ("feedback", "preparation", "total", "priority", "paced",
                                    "loadavg_before")},
        **{f"default_paced_{w}": {k: r.get(k) for k in ("feedback", "preparation", "total",
                                                        "priority", "paced", "loadavg_before")}
           for w, r in paced.items()},
        # new over old, timed in turns step by step in one process (_interleaved)
        **ratios,
        "look_ahead_2s_best": None if best_ahead is None else
        {"config": best_ahead["config"], "total": best_ahead["total"],
         "feedback": best_ahead["feedback"]},
        "meets": {
            "n50_ts001_total_p99": meets(default, "n50_ts001_total_p99_s", "total"),
            "n50_ts001_feedback_p99": meets(default, "n50_ts001_feedback_p99_s", "feedback"),
            "n50_ts001_total_p99_realtime_paced": meets(rt, "n50_ts001_total_p99_s", "total"),
            "n50_ts001_total_p99_paced_spin": meets(paced["spin"], "n50_ts001_total_p99_s",
                                                    "total"),
            "n50_ts001_feedback_p99_paced_spin": meets(paced["spin"], "n50_ts001_feedback_p99_s",
                                                       "feedback"),
            "look_ahead_2s_total_p99": meets(best_ahead, "look_ahead_2s_total_p99_s", "total"),
        },
        "results": list(timing.values()) + [rt] + list(paced.values()),
        "acados_breakdown": breakdown,
        "machine_jitter_floor": floor,
        "adaptive_weights_slalom2x": list(adaptive.values()),
        "known_preview": list(known.values()),
        "machine": machine(),
        "quick": quick,
    }
    Path(out_path).parent.mkdir(parents=True, exist_ok=True)
    Path(out_path).write_text(json.dumps(out, indent=2))
    return out


if __name__ == "__main__":
    if len(sys.argv) == 5 and sys.argv[1] == "--child":
        priority = pin()
        paced = os.environ.get("MOTIONCUE_BENCH_PACE") or (
            "sleep" if priority.startswith("SCHED_FIFO") else "")
        if sys.argv[4] == "jitter":
            print(json.dumps({**jitter_floor(0.003, 800 if sys.argv[3] == "1" else 3000),
                              "priority": priority}))
        elif sys.argv[4] == "interleave":
            print(json.dumps({**_interleaved(*sys.argv[2].split(","), sys.argv[3] == "1"),
                              "priority": priority}))
        elif sys.argv[4] == "breakdown":
            print(json.dumps({**_breakdown(sys.argv[2]), "priority": priority}))
        else:
            print(json.dumps({**_measure(sys.argv[2], sys.argv[3] == "1", paced, sys.argv[4]),
                              "priority": priority}))
    else:
        quick = "--quick" in sys.argv
        target = Path(__file__).resolve().parent / "results" / "nmpc.json"
        res = run(target, quick=quick)
        for r in res["results"] + res["adaptive_weights_slalom2x"] + res["known_preview"]:
            if "error" in r:
                print(f"{r['config']:<28} ERROR {r['error']}")
                continue
            f, p, t = r["feedback"], r["preparation"], r["total"]
            print(f"{r['config']:<28} {r['priority'][:6]:<6} fb {f['median_s'] * 1e3:6.2f}/"
                  f"{f['p99_s'] * 1e3:6.2f}  prep {p['median_s'] * 1e3:6.2f}/{p['p99_s'] * 1e3:6.2f}"
                  f"  total {t['median_s'] * 1e3:6.2f}/{t['p99_s'] * 1e3:6.2f}/{t['max_s'] * 1e3:6.2f}"
                  f" ms  qp {r['qp_iterations_median']:.0f}  load {r['loadavg_before'][0]:.1f}"
                  f"  {r['prediction'][:5]} rmse sway {r['rmse']['sway']:.3f}")
        print("meets:", res["meets"])
        for key in RATIOS:
            r = res[key]
            if "median_ratio" in r:
                print(f"{key}: {r['config']} over {r['versus']}: median ratio {r['median_ratio']:.3f}"
                      f" (tenths of the drive {', '.join(f'{b:.3f}' for b in r['block_ratios'])})")
            else:
                print(f"{key}: ERROR {r.get('error')}")
