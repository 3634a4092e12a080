"""Benchmark: an update against its FLOP floor, in one process at one thread (not a test).

For each method and precision, over one training update (`agent.train(1)`):
- FLOPs, counted by torch.utils.flop_counter.FlopCounterMode (forward and backward);
- the operator count: every aten call the update makes (a TorchDispatchMode, so backward
  operators and views count too);
- the floor: the update's own matrix products and convolutions (every mm, addmm, bmm,
  convolution and convolution_backward it issued, with the same shapes, strides and dtypes,
  in the same order), replayed alone on random inputs; floor = FLOPs / the rate they reach;
- the update's time, and the ratio update / floor.
Floor and update are timed interleaved, several repetitions, so load changes hit both alike;
times are CPU seconds of this one-thread process (wall seconds are saved too); the minimum and
the median are reported, the ratio per repetition (best and median). Everything is per update,
measured over a whole cycle of the method's update schedule (PERIOD: 2 updates for the SAC of the
DrQ family, whose actor steps every 2nd update). Saves results/bench/floor_<preset>.json with the
machine and the load average.

    OMP_WAIT_POLICY=PASSIVE python scripts/bench_floor.py [--precisions fp32 auto] [--reps 7]
    python scripts/bench_floor.py --methods moser drq --out results/bench/floor_small_drq.json
    python scripts/bench_floor.py --profile    # also print the torch.profiler table per precision
    mkdir -p /tmp/before && git archive 1ac1e4e | tar -x -C /tmp/before && python scripts/bench_floor.py --before /tmp/before
                                               # that commit's update and this one's, interleaved

`auto` is what a run with precision=auto computes here (bf16 on a CPU with avx512_bf16 or AMX).
"""
from __future__ import annotations

import os

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")  # before torch loads OpenMP: no spin-waiting beside other jobs

import argparse  # noqa: E402
import contextlib  # noqa: E402
import json  # noqa: E402
import statistics  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from collections import Counter  # noqa: E402
from pathlib import Path  # noqa: E402

import torch  # noqa: E402
from torch.utils._python_dispatch import TorchDispatchMode  # noqa: E402
from torch.utils._pytree import tree_flatten, tree_map  # noqa: E402
from torch.utils.flop_counter import FlopCounterMode, flop_registry  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "scripts")]

aten = torch.ops.aten
HEAVY = {aten.mm, aten.addmm, aten.bmm, aten.baddbmm, aten.convolution, aten.convolution_backward}
"""The operators whose FLOPs FlopCounterMode counts here: what the floor replays."""


class _Spec:
    """A tensor argument's shape, strides and dtype (what a replay call is built from)."""

    __slots__ = ("shape", "stride", "dtype")

    def __init__(self, t: torch.Tensor):
        self.shape, self.stride, self.dtype = tuple(t.shape), tuple(t.stride()), t.dtype

    def key(self) -> tuple:
        return ("T", self.shape, self.stride, self.dtype)

    def make(self, gen: torch.Generator) -> torch.Tensor:
        t = torch.empty_strided(self.shape, self.stride, dtype=self.dtype)
        return t.normal_(generator=gen) if t.is_floating_point() else t.zero_()


def _key(x) -> tuple:
    return x.key() if isinstance(x, _Spec) else ("V", repr(x))


class Recorder(TorchDispatchMode):
    """Counts every aten call and records the heavy ones (operator, argument specs) in order."""

    def __init__(self):
        super().__init__()
        self.counts: Counter[str] = Counter()
        self.calls: list[tuple] = []  # (func, args of specs, kwargs of specs)

    def __torch_dispatch__(self, func, types, args=(), kwargs=None):
        kwargs = kwargs or {}
        self.counts[str(func.overloadpacket.__name__)] += 1
        if func.overloadpacket in HEAVY:
            spec = lambda x: _Spec(x) if isinstance(x, torch.Tensor) else x  # noqa: E731
            self.calls.append((func, tree_map(spec, args), tree_map(spec, kwargs)))
        return func(*args, **kwargs)


class Replay:
    """The recorded heavy calls, runnable alone: one set of random inputs per distinct signature."""

    def __init__(self, calls: list[tuple], seed: int = 0):
        gen = torch.Generator().manual_seed(seed)
        self.inputs: dict[tuple, tuple] = {}
        self.order: list[tuple] = []
        self.flops: dict[tuple, int] = {}
        for func, args, kwargs in calls:
            sig = (func, tuple(_key(x) for x in tree_flatten((args, kwargs))[0]))
            if sig not in self.inputs:
                make = lambda x: x.make(gen) if isinstance(x, _Spec) else x  # noqa: E731
                a, k = tree_map(make, args), tree_map(make, kwargs)
                self.inputs[sig] = (func, a, k)
                out = func(*a, **k)
                self.flops[sig] = flop_registry[func.overloadpacket](*a, **k, out_val=out)
            self.order.append(sig)

    def run(self) -> None:
        """Every recorded call once, in the update's order."""
        inputs = self.inputs
        for sig in self.order:
            func, a, k = inputs[sig]
            func(*a, **k)

    def total_flops(self) -> int:
        return sum(self.flops[s] for s in self.order)

    def by_operator(self, per: int = 1) -> dict[str, dict]:
        """Per operator: calls, GFLOP, CPU seconds alone and GFLOP/s (each call timed on its own),
        divided by `per` (the updates recorded)."""
        out: dict[str, dict] = {}
        for sig in self.order:
            func, a, k = self.inputs[sig]
            t0 = time.thread_time()
            func(*a, **k)
            dt = time.thread_time() - t0
            row = out.setdefault(func.overloadpacket.__name__, {"calls": 0, "gflop": 0.0, "cpu_s": 0.0})
            row["calls"] += 1
            row["gflop"] += self.flops[sig] / 1e9
            row["cpu_s"] += dt
        for row in out.values():
            row["gflop_per_s"] = row["gflop"] / row["cpu_s"] if row["cpu_s"] else None
            for key in ("calls", "gflop", "cpu_s"):
                row[key] /= per
        return out

    def shapes(self, top: int = 25, per: int = 1) -> list[dict]:
        """The distinct signatures by FLOPs: operator, input shapes and dtype, calls and GFLOP per update."""
        calls = Counter(self.order)
        rows = []
        for sig, n in calls.items():
            func, a, _ = self.inputs[sig]
            tensors = [x for x in tree_flatten(a)[0] if isinstance(x, torch.Tensor)]
            rows.append({"op": func.overloadpacket.__name__, "shapes": [list(t.shape) for t in tensors],
                         "dtype": str(tensors[0].dtype).replace("torch.", "") if tensors else None,
                         "channels_last": any(t.dim() == 4 and t.is_contiguous(memory_format=torch.channels_last)
                                              and not t.is_contiguous() for t in tensors),
                         "calls": n / per, "gflop": n * self.flops[sig] / 1e9 / per})
        return sorted(rows, key=lambda r: -r["gflop"])[:top]


# ----------------------------------------------------------------------------- methods
PACKAGES = ("moser", "harness", "baselines", "reproduce", "bench_moser", "bench_baselines")


@contextlib.contextmanager
def code_from(tree: Path):
    """Import the project's packages from `tree` inside (agents built there keep their code after)."""
    def drop():
        for name in [n for n in sys.modules if n.split(".")[0] in PACKAGES]:
            del sys.modules[name]

    drop()
    sys.path[:0] = [str(tree), str(tree / "scripts")]
    try:
        yield
    finally:
        del sys.path[:2]
        drop()


def moser_update(preset: str, precision: str):
    """(update callable, agent): MOSER's training update on scripts/bench_moser.py's synthetic replay."""
    from bench_moser import make_agent

    _, agent = make_agent(preset, precision, torch.device("cpu"))
    return (lambda: agent.train(1)), agent


def baseline_update(method: str, preset: str, precision: str, steps: int = 400):
    """(update callable, agent) for a registered method, its replay filled by `steps` agent steps."""
    from bench_baselines import build, collect

    _, env, agent = build(method, preset, "walker_walk", precision)
    collect(env, agent, steps, warmup=0)
    env.close()
    return (lambda: agent.train(1)), agent


PERIOD = {"moser": 1}
"""Updates per measurement: a whole cycle of the method's update schedule (the SAC of the DrQ
family steps its actor and target every 2nd update, so 2 for every method not listed)."""


def make_update(method: str, preset: str, precision: str, period: int):
    """(callable running `period` updates, agent)."""
    update, agent = moser_update(preset, precision) if method == "moser" else baseline_update(method, preset, precision)

    def cycle():
        for _ in range(period):
            update()

    return cycle, agent


# ----------------------------------------------------------------------------- measuring
def _timed(fn) -> tuple[float, float]:
    t0, c0 = time.perf_counter(), time.process_time()
    fn()
    return time.process_time() - c0, time.perf_counter() - t0


def measure(method: str, preset: str, precision: str) -> dict:
    """Count, record and build the floor of one method's update (untimed part)."""
    from harness.precision import precision_name, resolve_precision

    from torch.profiler import profile

    period = PERIOD.get(method, 2)
    update, agent = make_update(method, preset, precision, period)
    update()  # warm-up: first-call allocations, oneDNN primitive creation
    recorder = Recorder()
    with FlopCounterMode(display=False) as counter, recorder:  # both see the same updates
        update()
    replay = Replay(recorder.calls)
    replay.run()  # warm-up
    with profile() as prof:
        update()
    return {"method": method, "precision": precision, "period": period,
            "resolved": precision_name(resolve_precision(precision, "cpu")),
            "update": update, "replay": replay, "flops": counter.get_total_flops() / period,
            "replayed_flops": replay.total_flops() / period,
            "flops_by_operator": {str(k): v / period for k, v in counter.get_flop_counts().get("Global", {}).items()},
            "aten_calls": sum(recorder.counts.values()) / period, "heavy_calls": len(recorder.calls) / period,
            "profiler_events": len(prof.events()) / period,
            "top_operators": {k: v / period for k, v in recorder.counts.most_common(25)}}


def summary(samples: list[float]) -> dict:
    return {"min": min(samples), "median": statistics.median(samples), "all": samples}


def profile_table(update, rows: int = 30) -> tuple[str, dict[str, float]]:
    """torch.profiler over one update: its table (top `rows` by self CPU time) and the self CPU
    milliseconds of every operator and section (profiled: the profiler's own overhead included)."""
    from torch.profiler import ProfilerActivity, profile

    with profile(activities=[ProfilerActivity.CPU]) as prof:
        update()
    averages = prof.key_averages()
    self_ms = {e.key: e.self_cpu_time_total / 1000 for e in averages}
    return averages.table(sort_by="self_cpu_time_total", row_limit=rows), dict(sorted(self_ms.items(), key=lambda kv: -kv[1]))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--methods", nargs="+", default=["moser"])
    p.add_argument("--preset", default="small")
    p.add_argument("--precisions", nargs="+", default=["fp32", "auto"], choices=["fp32", "bf16", "auto"])
    p.add_argument("--reps", type=int, default=7, help="interleaved repetitions of floor and update")
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--profile", action="store_true", help="print a torch.profiler table of one update per precision (its self CPU ms per operator saved too)")
    p.add_argument("--label", default="", help="saved with the results (what code was measured)")
    p.add_argument("--before", default=None, metavar="DIR",
                   help="also measure the code in DIR (a copy of an earlier commit: git archive <commit> | tar -x -C DIR), "
                        "interleaved with the working tree's in this one process")
    p.add_argument("--out", default=None, help="default results/bench/floor_<preset>.json")
    args = p.parse_args(argv)
    torch.set_num_threads(args.threads)
    from harness.precision import machine_info

    uptime = subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()
    meta = {**machine_info(), "threads": torch.get_num_threads(), "OMP_WAIT_POLICY": os.environ.get("OMP_WAIT_POLICY"),
            "load_average_at_start": os.getloadavg(), "uptime_at_start": uptime, "label": args.label,
            "time": time.strftime("%Y-%m-%dT%H:%M:%S")}
    print(f"[floor] {meta['cpu_model']} threads {meta['threads']} | {uptime}", flush=True)
    cases = []
    trees = ([("before", Path(args.before).resolve())] if args.before else []) + [("after" if args.before else "", ROOT)]
    for code, tree in trees:
        with code_from(tree):
            for m in args.methods:
                for prec in args.precisions:
                    cases.append({**measure(m, args.preset, prec), "code": code, "tree": str(tree)})
    for c in cases:
        print(f"[floor] {c['code']} {c['method']} {c['precision']} ({c['resolved']}): {c['flops'] / 1e9:.2f} GFLOP "
              f"(replayed {c['replayed_flops'] / 1e9:.2f}), {c['aten_calls']:,.0f} aten calls, {c['heavy_calls']:.0f} heavy, "
              f"{c['profiler_events']:,.0f} profiler events per update", flush=True)
        if args.profile:
            text, c["profile_self_cpu_ms"] = profile_table(c["update"])
            print(text, flush=True)
    times = {id(c): {"floor_cpu": [], "floor_wall": [], "update_cpu": [], "update_wall": []} for c in cases}
    for rep in range(args.reps):  # interleaved: floor, update, next case, ...
        for c in cases:
            t = times[id(c)]
            for key, fn in (("floor", c["replay"].run), ("update", c["update"])):
                cpu, wall = _timed(fn)
                t[f"{key}_cpu"].append(cpu / c["period"])
                t[f"{key}_wall"].append(wall / c["period"])
        print(f"[floor] repetition {rep + 1}/{args.reps}: " + " | ".join(
            f"{c['code']} {c['method']} {c['precision']} floor {times[id(c)]['floor_cpu'][-1]:.3f} "
            f"update {times[id(c)]['update_cpu'][-1]:.3f}"
            for c in cases), flush=True)
    rows = []
    for c in cases:
        t = times[id(c)]
        ratios = [u / f for u, f in zip(t["update_cpu"], t["floor_cpu"])]
        floor_med = statistics.median(t["floor_cpu"])
        rows.append({"code": c["code"], "tree": c["tree"], "method": c["method"], "preset": args.preset,
                     "precision": c["precision"], "resolved": c["resolved"],
                     "gflop": c["flops"] / 1e9, "replayed_gflop": c["replayed_flops"] / 1e9,
                     "flops_by_operator_gflop": {k: v / 1e9 for k, v in c["flops_by_operator"].items()},
                     "rate_gflop_per_s_median": c["flops"] / 1e9 / floor_med,
                     "floor_cpu_s": summary(t["floor_cpu"]), "update_cpu_s": summary(t["update_cpu"]),
                     "floor_wall_s": summary(t["floor_wall"]), "update_wall_s": summary(t["update_wall"]),
                     "ratio_median": statistics.median(ratios), "ratio_min": min(ratios),
                     "ratio_of_minima": min(t["update_cpu"]) / min(t["floor_cpu"]),
                     "updates_per_measurement": c["period"], "aten_calls": c["aten_calls"], "heavy_calls": c["heavy_calls"],
                     "profiler_events": c["profiler_events"], "top_operators": c["top_operators"],
                     "floor_by_operator": c["replay"].by_operator(c["period"]), "shapes": c["replay"].shapes(per=c["period"]),
                     **({"profile_self_cpu_ms": c["profile_self_cpu_ms"]} if "profile_self_cpu_ms" in c else {})})
    meta["load_average_at_end"] = os.getloadavg()
    meta["uptime_at_end"] = subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()
    out = Path(args.out or ROOT / f"results/bench/floor_{args.preset}.json")
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"meta": meta, "results": rows}, indent=2) + "\n")
    print(table(rows))
    print(f"load average {meta['load_average_at_start']} -> {meta['load_average_at_end']}; saved {out}")
    return 0


def table(rows: list[dict]) -> str:
    """The results as a markdown table: CPU seconds per update at one thread, min / median; the
    ratio per repetition, best / median; aten calls as dispatched (after autograd, composite
    operators decomposed); profiler events (every recorded operator, autograd node and section)."""
    lines = ["| code | method | precision | GFLOP | rate GFLOP/s | floor s | update s | ratio | aten calls | profiler events |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        f, u = r["floor_cpu_s"], r["update_cpu_s"]
        lines.append(f"| {r['code'] or 'this'} | {r['method']} | {r['precision']} ({r['resolved']}) | {r['gflop']:.2f} | {r['rate_gflop_per_s_median']:.0f} "
                     f"| {f['min']:.3f} / {f['median']:.3f} | {u['min']:.3f} / {u['median']:.3f} "
                     f"| {r['ratio_min']:.2f} / {r['ratio_median']:.2f} | {r['aten_calls']:,.0f} | {r['profiler_events']:,.0f} |")
    return "\n".join(lines)


if __name__ == "__main__":
    raise SystemExit(main())
