"""EvoPose benchmarks: EvoPose and its peers on the same scenes (one table, one run), and the
fitness of equation (11) on numpy against torch.

1. **Peers on the same work**: every static scene of ``experiments/configs/pose_grid.toml``
   (3 models x 3 noise x 2 missing x 3 false-positive levels x 2 poses, seeds 0-2: 324
   scenes, drawn exactly as the ``pose`` kind draws them), solved by EvoPose (defaults: with
   its global stage), EvoPose without the global stage, CMA-ES on EvoPose's fitness, genotype, box and budget,
   SoftPOSIT (benchmarks/softposit.py) and solvePnP on the true correspondences (the bound).
   Each method's configuration is written beside the figures (``PEERS``). Success: rotation
   error < 5 deg modulo the model's symmetries and translation error < 5 % of the distance.
   Reported: success overall, where solvePnP succeeds, on clean scenes, by model, noise,
   missing points and false positives; median wall time per solve (one process, one core).
2. **Fitness throughput**: equation (11) for a population of N chromosomes against |P| = 20
   image points and |M| = 16 model points: numpy vs torch (CPU here; CUDA where present),
   evaluations per second and the ratio.

3. **Clean scenes of more seeds** (``--clean-seeds N``): EvoPose and solvePnP on the true
   correspondences on the clean scenes (no missing points, no false positives) of seeds
   0..N-1, 18 a seed, so the clean figure rests on more than seed 0's 18 scenes.

Run: ``python benchmarks/evopose.py [--quick] [--seeds N] [--methods ...] [--carry ...]
[--no-throughput] [--clean-seeds N]``; ``--carry`` reads the named methods' per-scene rows
from the previous results file instead of running them (checked to be the same scenes);
results go to benchmarks/results/evopose.json.
"""

from __future__ import annotations

import argparse
import itertools
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from agents.skills.evopose import EvoPoseConfig, estimate_pose  # noqa: E402
from agents.skills.evopose_problem import (MIN_IMAGE_POINTS, fitness_eq11, fitness_eq11_torch,  # noqa: E402
                                           make_intrinsics)
from agents.skills.evopose_scenes import (make_model, random_pose, rotation_error_deg,  # noqa: E402
                                          symmetry_rotations, synthesize_image)
from agents.skills.pose_peers import solve_cma, solve_pnp_known  # noqa: E402
from benchmarks._common import rate, write_results  # noqa: E402
from benchmarks.softposit import SoftPositConfig, softposit  # noqa: E402


GRID = {"models": ("cube", "satellite", "bar"), "noise_px": (0.0, 1.0, 2.0), "missing_rate": (0.0, 0.2),
        "false_positive_rate": (0.0, 0.5, 1.0), "trials": 2, "distance": (3.0, 6.0)}


def grid_scenes(seeds):
    """The static scenes of ``experiments/configs/pose_grid.toml`` for ``seeds``, drawn exactly
    as the ``pose`` kind draws them (same generator calls in the same order), with the solve
    seed the kind gives each scene."""
    K = make_intrinsics(800.0, 320.0, 240.0)
    size = (640, 480)
    out = []
    for seed in seeds:
        rng = np.random.default_rng(seed)
        cells = itertools.product(GRID["models"], GRID["noise_px"], GRID["missing_rate"],
                                  GRID["false_positive_rate"], range(GRID["trials"]))
        for mname, noise, miss, fpr, trial in cells:
            m = make_model(mname)
            d0, d1 = GRID["distance"]
            R, t = random_pose(rng, K, (d0 * m.size, d1 * m.size), size)
            sc = synthesize_image(m, R, t, K, rng, noise_px=noise, missing_rate=miss,
                                  false_positive_rate=fpr, image_size=size)
            out.append({"seed": seed, "model": mname, "noise_px": noise, "missing_rate": miss,
                        "false_positive_rate": fpr, "trial": trial, "m": m, "R": R, "t": t, "sc": sc,
                        "solve_seed": int(rng.integers(2**31 - 1))})
    return K, out


#: Each peer's configuration, written beside the figures.
PEERS = {
    "evopose": "EvoPose defaults (EvoPoseConfig(pop_size=50, budget=10000), as pose_grid runs it): the "
               "global stage (cover_rotations=2000, cover_share=0.6: the budget buys 500 rotations x 2 "
               "translation starts, perspective ICP, candidates ranked by the mutual score, cover_keep=60, "
               "refine_steps=8, visibility in the stage, final_select='mutual') then the seeded EA, then "
               "the 5 best distinct candidates polished (batched least squares) and ranked by the squared "
               "mutual score",
    "evopose_no_cover": "EvoPose without the global stage: EvoPoseConfig(pop_size=50, budget=10000, "
                        "cover_rotations=0), the EA alone from a random population (the default before "
                        "the global stage)",
    "cma": "CMA-ES (cma %s) on EvoPose's robust annealed fitness, its image genotype and box "
           "normalised to [0, 1], budget 10000 evaluations; x0 uniform in the box, sigma0 = 0.3 "
           "(cma's docs: the optimum within x0 +- 3 sigma0), popsize default 4 + 3 ln 6 = 9, "
           "bounds [0, 1] by cma's default BoundTransform, IPOP restarts doubling popsize "
           "(cma.fmin's incpopsize=2) while budget remains; same polish as EvoPose",
    "softposit": "SoftPOSIT (benchmarks/softposit.py): beta0 2e-4, x1.05 to 0.5, alpha = 9.21 * 2^2 + 1 "
                 "px^2 (the grid's largest noise), up to 64 random starts, 16 at a time, accepted at "
                 "0.8 min(N, M) matches; no polish",
    "solvepnp_known_correspondences": "cv2.solvePnP (ITERATIVE; EPnP with 4-5 points) on the true "
                                      "correspondences of the real points; the bound",
}
METHODS = tuple(PEERS)


def _solve(method, s, K, budget):
    m, sc = s["m"], s["sc"]
    if method == "solvepnp_known_correspondences":
        return solve_pnp_known(m.points, sc.image_points, sc.labels, K)
    if len(sc.image_points) < MIN_IMAGE_POINTS:
        return None
    if method == "evopose":
        return estimate_pose(m.points, sc.image_points, K, seed=s["solve_seed"],
                             config=EvoPoseConfig(pop_size=50, budget=budget))
    if method == "evopose_no_cover":
        return estimate_pose(m.points, sc.image_points, K, seed=s["solve_seed"],
                             config=EvoPoseConfig(pop_size=50, budget=budget, cover_rotations=0))
    if method == "cma":
        return solve_cma(m.points, sc.image_points, K, seed=s["solve_seed"], budget=budget,
                         config=EvoPoseConfig(pop_size=50, budget=budget), encoding="image")
    if method == "softposit":
        if len(sc.image_points) < 4:
            return None
        return softposit(m.points, sc.image_points, K, seed=s["solve_seed"],
                         config=SoftPositConfig(noise_std_px=2.0))
    raise ValueError(method)


def _rates(rows, key=None):
    out = {}
    groups = {None: rows} if key is None else {}
    if key is not None:
        for r in rows:
            groups.setdefault(r[key], []).append(r)
    for g, rr in groups.items():
        out[str(g)] = {"success_rate": float(np.mean([r["success"] for r in rr])), "n": len(rr)}
    return out


_ROW_KEYS = ("seed", "model", "noise_px", "missing_rate", "false_positive_rate", "trial")


def carried_rows(path, methods, scenes) -> dict:
    """Per-scene rows of ``methods`` from an earlier results file, checked to be the same
    scenes in the same order (for peers whose code did not change, on a slow machine)."""
    import json

    whole = json.loads(Path(path).read_text())
    old = whole["grid"]
    if "carried" in old:  # rows that were themselves carried keep their first origin
        origin = old["carried"]
    else:
        origin = {}
    out = {}
    for mth in methods:
        rr = old["methods"][mth]["rows"]
        if [tuple(r[k] for k in _ROW_KEYS) for r in rr] != [tuple(s[k] for k in _ROW_KEYS) for s in scenes]:
            raise ValueError(f"{path}: {mth}'s rows are not the scenes of this run")
        out[mth] = {"rows": rr, "config": old["configs"][mth],
                    "from": origin.get(mth, f"run of {whole.get('date', '?')} ({Path(path).name})")}
    return out


def grid(seeds, budget: int, methods=METHODS, carry=(), carry_from=None, clean_only: bool = False) -> dict:
    """Every method on the same ``pose_grid`` scenes; per-scene rows and the tables. Methods in
    ``carry`` are not run: their rows are read from ``carry_from`` (see :func:`carried_rows`).
    ``clean_only``: only the clean scenes (no missing points, no false positives)."""
    K, scenes = grid_scenes(seeds)
    if clean_only:
        scenes = [s for s in scenes if s["missing_rate"] == 0 and s["false_positive_rate"] == 0]
    carried = carried_rows(carry_from, carry, scenes) if carry else {}
    methods = tuple(m for m in methods if m not in carried)
    rows = {mth: [] for mth in methods}
    for s in scenes:
        syms = symmetry_rotations(s["m"].points)
        for mth in methods:
            t0, c0 = time.perf_counter(), time.process_time()
            r = _solve(mth, s, K, budget)
            wall, cpu = time.perf_counter() - t0, time.process_time() - c0
            if r is None:
                re, te = 180.0, 1.0
            else:
                re = rotation_error_deg(r.rotation, s["R"], syms)
                te = float(np.linalg.norm(r.translation - s["t"]) / np.linalg.norm(s["t"]))
            rows[mth].append({k: s[k] for k in ("seed", "model", "noise_px", "missing_rate",
                                                 "false_positive_rate", "trial")}
                             | {"success": bool(re < 5.0 and te < 0.05), "rot_err_deg": float(re),
                                "trans_err_rel": te, "wall_s": wall, "cpu_s": cpu})
    for mth, c in carried.items():
        rows[mth] = c["rows"]
    rows = {m: rows[m] for m in METHODS if m in rows}
    bound = [r["success"] for r in rows.get("solvepnp_known_correspondences", [])]
    res = {"scenes": len(scenes), "seeds": list(seeds), "budget": budget, "grid": {k: v for k, v in GRID.items()},
           "success": "rotation error < 5 deg (modulo the model's symmetries) and translation error "
                      "< 5 % of the distance",
           "clean": "no missing points and no false positives (any noise)",
           "configs": {k: PEERS[k] % (cma_version(),) if k == "cma" else PEERS[k] for k in methods}
           | {k: c["config"] for k, c in carried.items()},
           "carried": {k: c["from"] for k, c in carried.items()},
           "methods": {}}
    for mth, rr in rows.items():
        clean = [r for r in rr if r["missing_rate"] == 0 and r["false_positive_rate"] == 0]
        pnp_ok = [r for r, b in zip(rr, bound) if b] if bound else []
        res["methods"][mth] = {
            "success_rate": float(np.mean([r["success"] for r in rr])),
            "success_rate_clean": float(np.mean([r["success"] for r in clean])),
            "success_rate_where_pnp_succeeds": float(np.mean([r["success"] for r in pnp_ok])) if pnp_ok else None,
            "median_wall_s": float(np.median([r["wall_s"] for r in rr])),
            "mean_wall_s": float(np.mean([r["wall_s"] for r in rr])),
            "median_cpu_s": float(np.median([r["cpu_s"] for r in rr])) if all("cpu_s" in r for r in rr) else None,
            "median_rot_err_deg": float(np.median([r["rot_err_deg"] for r in rr])),
            "by_model": _rates(rr, "model"), "by_noise_px": _rates(rr, "noise_px"),
            "by_missing_rate": _rates(rr, "missing_rate"),
            "by_false_positive_rate": _rates(rr, "false_positive_rate"),
            "by_seed": _rates(rr, "seed"),
            "rows": rr}
    return res


def cma_version() -> str:
    try:
        import cma
        return cma.__version__
    except ImportError:
        return "missing"


def table(res) -> str:
    """The markdown table of :func:`grid`'s result."""
    ms = list(res["methods"])
    hdr = "| | " + " | ".join(ms) + " |"
    lines = [hdr, "|" + "---|" * (len(ms) + 1)]

    def row(label, f):
        lines.append(f"| {label} | " + " | ".join(f(res["methods"][m]) for m in ms) + " |")

    pct = lambda x: "–" if x is None else f"{100 * x:.0f} %"  # noqa: E731
    row("all scenes", lambda v: pct(v["success_rate"]))
    row("where solvePnP (true corr.) succeeds", lambda v: pct(v["success_rate_where_pnp_succeeds"]))
    row("clean (no missing, no false positives)", lambda v: pct(v["success_rate_clean"]))
    for key, name in (("by_model", "model"), ("by_noise_px", "noise px"), ("by_missing_rate", "missing"),
                      ("by_false_positive_rate", "false positives / corner")):
        for g in res["methods"][ms[0]][key]:
            row(f"{name} {g}", lambda v, g=g, key=key: pct(v[key][g]["success_rate"]))
    row("median wall time per solve", lambda v: f"{1e3 * v['median_wall_s']:.0f} ms")
    row("median CPU time per solve", lambda v: "–" if v.get("median_cpu_s") is None else f"{1e3 * v['median_cpu_s']:.0f} ms")
    return "\n".join(lines)


def throughput(sizes, min_time: float) -> dict:
    import torch

    rng = np.random.default_rng(1)
    K = make_intrinsics(800.0, 320.0, 240.0)
    model = make_model("satellite").points
    image = rng.random((20, 2)) * [640, 480]
    device = "cuda" if torch.cuda.is_available() else "cpu"
    out = {"device": device, "image_points": 20, "model_points": len(model), "by_population": {}}
    for n in sizes:
        pop = np.column_stack([rng.uniform(-2, 2, (n, 2)), rng.uniform(10, 40, n),
                               rng.uniform(-np.pi, np.pi, (n, 3))])
        np.testing.assert_allclose(fitness_eq11_torch(pop, model, image, K, device=device),
                                   fitness_eq11(pop, model, image, K), rtol=1e-8)
        r_np, _ = rate(lambda: fitness_eq11(pop, model, image, K), min_time=min_time)
        r_t, _ = rate(lambda: fitness_eq11_torch(pop, model, image, K, device=device), min_time=min_time)
        out["by_population"][str(n)] = {"numpy_evals_per_s": r_np * n, "torch_evals_per_s": r_t * n,
                                        "torch_over_numpy": r_t / r_np}
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="seed 0 only, 3000 evaluations, short timings")
    ap.add_argument("--seeds", type=int, default=3, help="pose_grid seeds 0..N-1 (default 3: all of it)")
    ap.add_argument("--methods", nargs="*", default=list(METHODS), choices=list(METHODS))
    ap.add_argument("--carry", nargs="*", default=[], choices=list(METHODS),
                    help="methods not run but read, row by row, from --carry-from (same scenes, checked)")
    ap.add_argument("--carry-from", default=str(Path(__file__).resolve().parent / "results" / "evopose.json"))
    ap.add_argument("--no-throughput", action="store_true", help="skip the fitness throughput part")
    ap.add_argument("--clean-seeds", type=int, default=0,
                    help="also run evopose and solvePnP (true correspondences) on the clean scenes of "
                         "seeds 0..N-1 (results under 'clean_seeds')")
    ap.add_argument("--no-write", action="store_true", help="print only")
    a = ap.parse_args(argv)
    seeds = range(1) if a.quick else range(a.seeds)
    budget = 3000 if a.quick else 10000
    sizes = (100, 1000) if a.quick else (50, 100, 1000, 10000)
    t0 = time.perf_counter()
    g = grid(seeds, budget, tuple(a.methods), tuple(a.carry), a.carry_from)
    g["wall_s_total"] = time.perf_counter() - t0
    res = {"grid": g, "quick": a.quick}
    if a.clean_seeds:
        t1 = time.perf_counter()
        c = grid(range(a.clean_seeds), budget, ("evopose", "solvepnp_known_correspondences"), clean_only=True)
        c["wall_s_total"] = time.perf_counter() - t1
        res["clean_seeds"] = c
    if not a.no_throughput:
        res["fitness_throughput"] = throughput(sizes, 0.2 if a.quick else 1.0)
    elif Path(a.carry_from).exists():  # keep the last measured throughput, marked as carried
        import json

        prev = json.loads(Path(a.carry_from).read_text())
        if "fitness_throughput" in prev:
            t = dict(prev["fitness_throughput"])
            t.setdefault("from", f"run of {prev.get('date', '?')}, carried (this run used --no-throughput)")
            res["fitness_throughput"] = t
    print(f"pose_grid seeds {list(seeds)}: {g['scenes']} scenes, budget {budget}, "
          f"{g['wall_s_total']:.0f} s")
    print(table(g))
    if a.clean_seeds:
        c = res["clean_seeds"]
        print(f"clean scenes of seeds {c['seeds']}: {c['scenes']}, {c['wall_s_total']:.0f} s")
        for mth, v in c["methods"].items():
            n_ok = sum(r["success"] for r in v["rows"])
            per = ", ".join(f"seed {k} {100 * x['success_rate']:.0f} %" for k, x in v["by_seed"].items())
            print(f"  {mth}: {n_ok}/{len(v['rows'])} ({100 * v['success_rate']:.0f} %; {per}); median CPU "
                  f"{1e3 * v['median_cpu_s']:.0f} ms")
    t = res.get("fitness_throughput", {"by_population": {}})
    for n, v in t["by_population"].items():
        print(f"fitness eq.(11){' (carried)' if 'from' in t else ''}, N={n}: numpy {v['numpy_evals_per_s']:.3g}/s, torch ({t['device']}) "
              f"{v['torch_evals_per_s']:.3g}/s, torch/numpy {v['torch_over_numpy']:.2f}x")
    if not a.no_write:
        path = write_results("evopose", res)
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
