"""PPF benchmark: robosphere's ``PPFMatcher`` against OpenCV's ``cv2.ppf_match_3d.PPF3DDetector``.

Both get the same synthetic bin scenes (``agents.skills.bin_scene``: the seed's five shapes plus
two asymmetric parts — an L-bracket and a near-symmetric chamfered block — each with four
other parts as clutter, D435 stereo depth noise, flying pixels and dropouts), pre-processed the
same way (bin floor removed, 2 mm voxels, statistical outliers removed, normals towards the
camera), and the same model clouds (1500 Poisson-disk samples) with the same sampling step,
distance step and 30 angle bins, and one reference point in five.

OpenCV is configured as fairly as its known faults allow: its pose clustering uses the
relative sampling step as an absolute distance, so its clouds are given in millimetres; its
``relativeDistanceStep`` has no effect; its top poses are refined with its own ICP
(``cv2.ppf_match_3d_ICP``) and the one with the lowest residual is kept. Training OpenCV at
step 0.05 takes about a minute per model, so ``--quick`` uses step 0.10 for both.

**Dense scenes** (``--dense N``, the row the issue asked for): whole clouds with the bin floor
kept, pre-processed to 1 mm voxels (about 50 000 points), each holding two free-form parts from
``pybullet_data`` — the Stanford bunny (a real range scan, decimated to 902 faces) and the
Collada duck — scaled to a 7 cm bounding-box diagonal, plus three of the seed's shapes. The
target alternates between the two free-form parts (ADD, both are asymmetric). OpenCV runs here
as its documentation recommends: ``PPF3DDetector(0.05, 0.05, 30)`` (step 0.05 as for ours,
the documented defaults for the other two), ``match(scene, 1/5, 0.03)`` (the documented
defaults of ``relativeSceneSampleStep`` and ``relativeSceneDistance``) and the
``ICP(100, 0.005, 2.5, 8)`` refinement of the top 2 results from the module's "typical use"
example; clouds in millimetres (its clustering thresholds are absolute). The configuration is
written into the results file beside the figures.

A pose counts as recalled when ADD-S (ADD for the two asymmetric parts, so that a 180-degree
flip counts as a miss) is below 0.1 x the object's diameter. Printed and written to
``benchmarks/results/ppf.json``: recall, median error of recalled poses, training time per
model and matching time per scene for both, and their ratios.

Matching time is wall time of ``match`` (ours: voting, clustering, ICP and verification; OpenCV:
``match`` plus its ICP), training excluded. Ours compiles its loops (numba) on the first match
after an install and loads them from the cache on the first match of each process: one
untimed match per model before the timed ones, its wall time written as ``first_match_s``.
Usage:
``python benchmarks/ppf.py [--quick] [--scenes N] [--dense N] [--step S] [--reuse-opencv]``.
``--reuse-opencv`` runs only robosphere and carries OpenCV's figures over from the results file
it overwrites (the scenes, models and OpenCV settings are the same, so OpenCV's poses are;
its times are those of the earlier run); the file records it under ``opencv_reused_from``.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from agents.skills.bin_scene import (  # noqa: E402
    SHAPES,
    add_error,
    adds_error,
    make_shape,
    synthetic_bin_scene,
)
from agents.skills.pointcloud import (  # noqa: E402
    deproject,
    estimate_normals,
    remove_statistical_outliers,
    sample_mesh_poisson_disk,
    voxel_downsample,
)
from agents.skills.ppf import PPFMatcher  # noqa: E402

ASYMMETRIC = ("lbracket", "chamfered")
FREE_FORM = ("bunny", "duck")
#: OpenCV on the dense scenes as its documentation recommends (``None``: the sampling step)
OPENCV_DENSE = {"PPF3DDetector": [None, 0.05, 30], "match": [0.2, 0.03],
                "ICP": [100, 0.005, 2.5, 8], "icp_top": 2, "units": "mm"}


def free_form_part(name: str, size: float = 0.07):
    """A ``pybullet_data`` mesh (``bunny``: a real scan; ``duck``) as a ``ShapeMesh`` with its
    bounding box centred at the origin and a diagonal of ``size`` m, faces wound outwards."""
    import pybullet_data

    from agents.skills.bin_scene import ShapeMesh

    v, f = [], []
    for line in (Path(pybullet_data.getDataPath()) / f"{name}.obj").read_text().splitlines():
        t = line.split()
        if t and t[0] == "v":
            v.append([float(x) for x in t[1:4]])
        elif t and t[0] == "f":
            idx = [int(x.split("/")[0]) - 1 for x in t[1:]]
            f += [[idx[0], idx[k], idx[k + 1]] for k in range(1, len(idx) - 1)]
    v, f = np.array(v), np.array(f)
    v = v - (v.max(axis=0) + v.min(axis=0)) / 2
    v *= size / np.linalg.norm(v.max(axis=0) - v.min(axis=0))
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    if np.einsum("ij,ij->i", a, np.cross(b, c)).sum() < 0:     # signed volume: inward faces
        f = f[:, ::-1]
    return ShapeMesh(name, v, f, (0.7, 0.7, 0.7), [v])


def dense_cloud(sc) -> tuple[np.ndarray, np.ndarray]:
    """The whole depth image, floor kept: 1 mm voxels, outliers removed, normals."""
    pts = voxel_downsample(deproject(sc.depth, sc.K), 0.001)
    pts, _ = remove_statistical_outliers(pts, 16, 2.0)
    return pts, estimate_normals(pts, 16)


def scene_cloud(sc) -> tuple[np.ndarray, np.ndarray]:
    pts = deproject(sc.depth, sc.K)
    world = pts @ sc.cam_to_world[:3, :3].T + sc.cam_to_world[:3, 3]
    pts = voxel_downsample(pts[world[:, 2] > 0.004], 0.002)
    pts, _ = remove_statistical_outliers(pts, 16, 2.0)
    return pts, estimate_normals(pts, 16)


def error(shape: str, T: np.ndarray | None, gt: np.ndarray, model: np.ndarray) -> float:
    if T is None or not np.all(np.isfinite(T)):
        return float("inf")
    f = add_error if shape in ASYMMETRIC else adds_error
    return f(T, gt, model)


def run_opencv(model_p, model_n, scenes, step, top=5, config=None):
    import cv2

    model = np.hstack([model_p * 1000, model_n]).astype(np.float32)
    cfg = config or {"PPF3DDetector": [step, step, 30], "match": [1.0 / 5, step],
                     "ICP": [50, 0.005, 2.5, 4], "icp_top": top}
    top = cfg["icp_top"]
    det = cv2.ppf_match_3d_PPF3DDetector(*cfg["PPF3DDetector"])
    t0 = time.perf_counter()
    det.trainModel(model)
    train = time.perf_counter() - t0
    icp = cv2.ppf_match_3d_ICP(*cfg["ICP"])
    out = []
    for pts, nrm in scenes:
        scene = np.hstack([pts * 1000, nrm]).astype(np.float32)
        t0 = time.perf_counter()
        res = det.match(scene, *cfg["match"])
        res = list(res[:top])
        T = None
        if res:
            _, res = icp.registerModelToScene(model, scene, res)
            best = min(res, key=lambda r: r.residual)
            T = np.array(best.pose, dtype=np.float64)
            T[:3, 3] /= 1000.0
        out.append((T, time.perf_counter() - t0))
    return train, out


def run_ours(model_p, model_n, scenes, step):
    t0 = time.perf_counter()
    m = PPFMatcher(step, step, 30).fit(model_p, model_n)
    train = time.perf_counter() - t0
    # the compiled kernels load (or, on a fresh install, compile) on a process's first match:
    # timed apart as ``first_match_s`` and kept out of the per-scene times
    t0 = time.perf_counter()
    m.match(*scenes[0], top_k=1)
    run_ours.first_match_s = time.perf_counter() - t0
    out = []
    cpu = []
    for pts, nrm in scenes:
        t0, c0 = time.perf_counter(), time.process_time()
        res = m.match(pts, nrm, top_k=1)
        out.append((res[0][0] if res else None, time.perf_counter() - t0))
        cpu.append(time.process_time() - c0)
    run_ours.cpu_s = cpu          # CPU time per scene of the last call (a loaded machine)
    return train, out


def method_row(name: str, train: float, res: list, errs: list[float], diameter: float) -> dict:
    """One method's figures on one target's scenes: times, errors (mm), recalled (< 0.1 d)."""
    return {"train_s": train, "match_s": [t for _, t in res],
            **({"match_cpu_s": run_ours.cpu_s, "first_match_s": run_ours.first_match_s}
               if name == "robosphere" else {}),
            "error_mm": [e * 1000 if np.isfinite(e) else None for e in errs],
            "recalled": [bool(e < 0.1 * diameter) for e in errs]}


def dense_row(n_scenes: int, step: float, have_cv: bool) -> dict:
    """Dense scenes with the floor kept (see the module docstring)."""
    rng = np.random.default_rng(2025)
    parts = {n: free_form_part(n) for n in FREE_FORM}
    models = {n: sample_mesh_poisson_disk(m.vertices, m.faces, 1500, np.random.default_rng(0))
              for n, m in parts.items()}
    by_target: dict[str, list] = {n: [] for n in FREE_FORM}
    for k in range(n_scenes):
        tgt, other = FREE_FORM[k % 2], FREE_FORM[(k + 1) % 2]
        clutter = [make_shape(s) for s in rng.choice(SHAPES, 3)]
        sc = synthetic_bin_scene([parts[tgt], parts[other]] + clutter, rng, bin_size=0.22)
        by_target[tgt].append((dense_cloud(sc), sc.poses_cam[0], float(sc.visibility[0])))
    cv_cfg = dict(OPENCV_DENSE, PPF3DDetector=[step, 0.05, 30])
    rows = {}
    for tgt, items in by_target.items():
        if not items:
            continue
        mp, mn = models[tgt]
        diam = float(np.linalg.norm(mp.max(axis=0) - mp.min(axis=0)))
        scenes = [c for c, _, _ in items]
        row = {"points": [len(c[0]) for c in scenes], "visibility": [v for _, _, v in items]}
        methods = [("robosphere", lambda: run_ours(mp, mn, scenes, step))]
        if have_cv:
            methods.append(("opencv", lambda: run_opencv(mp, mn, scenes, step,
                                                         config=cv_cfg)))
        for name, fn in methods:
            train, res = fn()
            errs = [add_error(T, g, mp) if T is not None and np.all(np.isfinite(T))
                    else float("inf") for (T, _), (_, g, _) in zip(res, items)]
            row[name] = method_row(name, train, res, errs, diam)
            print(f"dense {tgt:6s} {name:10s} train {train:7.2f} s  match "
                  f"{[round(t, 2) for _, t in res]} s  recall {np.mean(row[name]['recalled']):.2f}"
                  f"  points {row['points']}", flush=True)
        rows[tgt] = row
    summary = {}
    for name in ["robosphere"] + (["opencv"] if have_cv else []):
        t = [x for r in rows.values() for x in r[name]["match_s"]]
        rec = [ok for r in rows.values() for ok in r[name]["recalled"]]
        v = [ok for r in rows.values() for ok, vi in zip(r[name]["recalled"], r["visibility"])
             if vi >= 0.25]
        summary[name] = {"recall": float(np.mean(rec)),
                         "recall_visible_25": float(np.mean(v)) if v else None,
                         "median_match_s": float(np.median(t)), "max_match_s": float(np.max(t)),
                         **({"median_match_cpu_s": float(np.median(
                             [x for r in rows.values() for x in r[name]["match_cpu_s"]]))}
                            if name == "robosphere" else {}),
                         "mean_train_s": float(np.mean([r[name]["train_s"]
                                                        for r in rows.values()]))}
    pts = [p for r in rows.values() for p in r["points"]]
    return {"scenes": n_scenes, "parts": list(FREE_FORM), "median_points": float(np.median(pts)),
            "opencv_config": cv_cfg if have_cv else None, "summary": summary,
            "per_target": rows}


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="step 0.10, 2 scenes per shape")
    ap.add_argument("--scenes", type=int, default=None, help="scenes per shape")
    ap.add_argument("--step", type=float, default=None, help="relative sampling step")
    ap.add_argument("--dense", type=int, default=None,
                    help="dense scenes (floor kept, ~50 000 points); 0 skips the row")
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "ppf.json"))
    ap.add_argument("--reuse-opencv", action="store_true",
                    help="run only robosphere; keep OpenCV's figures from the --out file")
    args = ap.parse_args(argv)
    if args.reuse_opencv and not Path(args.out).is_file():
        ap.error(f"--reuse-opencv reads OpenCV's figures from --out, and {args.out} does not exist; "
                 "give the results file of an earlier full run as --out")
    prev = json.loads(Path(args.out).read_text()) if args.reuse_opencv else None
    step = args.step if args.step is not None else (0.10 if args.quick else 0.05)
    n_scenes = args.scenes if args.scenes is not None else (2 if args.quick else 5)
    try:
        import cv2

        have_cv = hasattr(cv2, "ppf_match_3d_PPF3DDetector")
        cv_version = cv2.__version__
    except ImportError:
        have_cv, cv_version = False, None
    if prev is not None:
        have_cv, cv_version = False, prev.get("opencv_version")
    shapes = list(SHAPES) + list(ASYMMETRIC)
    rng = np.random.default_rng(2024)
    rows = {}
    for shape in shapes:
        mesh = make_shape(shape)
        mp, mn = sample_mesh_poisson_disk(mesh.vertices, mesh.faces, 1500,
                                          np.random.default_rng(0))
        others = [s for s in SHAPES if s != shape]
        scenes, gts, vis = [], [], []
        for _ in range(n_scenes):
            clutter = [others[i] for i in rng.choice(len(others), 4, replace=True)]
            sc = synthetic_bin_scene([shape] + clutter, rng)
            scenes.append(scene_cloud(sc))
            gts.append(sc.poses_cam[0])
            vis.append(float(sc.visibility[0]))
        row = {"diameter_m": mesh.diameter, "visibility": vis}
        methods = [("robosphere", lambda: run_ours(mp, mn, scenes, step))]
        if have_cv:
            methods.append(("opencv", lambda: run_opencv(mp, mn, scenes, step)))
        for name, fn in methods:
            train, res = fn()
            errs = [error(shape, T, g, mp) for (T, _), g in zip(res, gts)]
            row[name] = method_row(name, train, res, errs, mesh.diameter)
            print(f"{shape:10s} {name:10s} train {train:7.2f} s  match "
                  f"{np.mean([t for _, t in res]):6.2f} s/scene  recall "
                  f"{np.mean(row[name]['recalled']):.2f}  visibility "
                  f"{np.round(vis, 2).tolist()}", flush=True)
        rows[shape] = row

    def agg(name, sel=lambda r, k: True):
        rec = [ok for s, r in rows.items() for k, ok in enumerate(r[name]["recalled"])
               if sel(r, k)]
        err = [e for r in rows.values() for e, ok in zip(r[name]["error_mm"], r[name]["recalled"])
               if ok]
        return {"recall": float(np.mean(rec)) if rec else None,
                "recall_visible_50": None,
                "median_error_mm": float(np.median(err)) if err else None,
                "mean_train_s": float(np.mean([r[name]["train_s"] for r in rows.values()])),
                "mean_match_s": float(np.mean([t for r in rows.values()
                                               for t in r[name]["match_s"]]))}

    summary = {}
    for name in ["robosphere"] + (["opencv"] if have_cv else []):
        s = agg(name)
        v = [ok for r in rows.values() for ok, vi in zip(r[name]["recalled"], r["visibility"])
             if vi >= 0.5]
        s["recall_visible_50"] = float(np.mean(v)) if v else None
        s["recall_by_shape"] = {sh: float(np.mean(r[name]["recalled"])) for sh, r in rows.items()}
        t = [x for r in rows.values() for x in r[name]["match_s"]]
        s["median_match_s"] = float(np.median(t))
        if name == "robosphere":
            s["median_match_cpu_s"] = float(np.median([x for r in rows.values()
                                                       for x in r[name]["match_cpu_s"]]))
        s["max_match_s"] = float(np.max(t))
        v = [ok for r in rows.values() for ok, vi in zip(r[name]["recalled"], r["visibility"])
             if vi >= 0.25]
        s["recall_visible_25"] = float(np.mean(v)) if v else None
        summary[name] = s
    n_dense = args.dense if args.dense is not None else (2 if args.quick else 6)
    dense = dense_row(n_dense, step, have_cv) if n_dense > 0 else None
    if prev is not None:
        # OpenCV's figures from the earlier run on the same scenes (see the docstring)
        summary["opencv"] = prev["summary"]["opencv"]
        for sh, r in rows.items():
            r["opencv"] = prev["per_shape"][sh]["opencv"]
        if dense is not None and prev.get("dense"):
            dense["summary"]["opencv"] = prev["dense"]["summary"]["opencv"]
            dense["opencv_config"] = prev["dense"]["opencv_config"]
            for tgt, r in dense["per_target"].items():
                r["opencv"] = prev["dense"]["per_target"][tgt]["opencv"]
    ratios = {}
    if "opencv" in summary:
        a, b = summary["robosphere"], summary["opencv"]
        ratios = {
            "recall_robosphere_minus_opencv": a["recall"] - b["recall"],
            "train_time_opencv_over_robosphere": b["mean_train_s"] / a["mean_train_s"],
            "match_time_opencv_over_robosphere": b["mean_match_s"] / a["mean_match_s"],
        }
    import datetime

    result = {"benchmark": "ppf", "date": datetime.date.today().isoformat(), "step": step, "scenes_per_shape": n_scenes,
              "angle_bins": 30, "shapes": shapes, "opencv_version": cv_version,
              "machine": {"platform": platform.platform(), "machine": platform.machine(),
                          "python": platform.python_version()},
              "summary": summary, "ratios": ratios, "per_shape": rows, "dense": dense}
    if prev is not None:
        result["opencv_reused_from"] = {"date": prev.get("date"), "machine": prev["machine"],
                                        "note": "OpenCV not rerun (--reuse-opencv)"}
    print("\nsummary:")
    for name, s in summary.items():
        print(f"  {name:10s} recall {s['recall']:.2f} (visible >= 50 %: "
              f"{s['recall_visible_50']})  median error {s['median_error_mm']} mm  "
              f"train {s['mean_train_s']:.2f} s/model  match {s['mean_match_s']:.2f} s/scene")
    for k, v in ratios.items():
        print(f"  {k}: {v:.3f}")
    if dense:
        for name, d in dense["summary"].items():
            print(f"  dense {name:10s} recall {d['recall']:.2f} (visible >= 25 %: "
                  f"{d['recall_visible_25']})  match median {d['median_match_s']:.2f} s, max "
                  f"{d['max_match_s']:.2f} s  ({dense['median_points']:.0f} points)")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=1))
    print(f"wrote {out}")
    return result


if __name__ == "__main__":
    main()
