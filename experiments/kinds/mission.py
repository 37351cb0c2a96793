"""Experiment kind ``mission``: a heterogeneous team executes a split of a mission in the 2-D world.

``mission = "search_and_rescue" | "cooperative_mapping" | "cooperative_transport"``. The same
map and team run once per allocation method, in one run: ``negotiation`` (the alternating-offers
negotiation of :mod:`negotiation`), and the baselines ``equal_split`` (Voronoi cells of the start
positions), ``auction`` (sequential single-item auction), ``cbba`` (the consensus-based bundle
algorithm of Choi, Brunet & How 2009 with time-discounted rewards: the decentralized peer of the
negotiation, over the auction's blocks / objects; ``cbba_lambda``, ``cbba_tau_s``) and
``centralized`` (the omniscient planner). See :mod:`envs.task_world.allocation`,
:mod:`envs.task_world.cbba` and :mod:`envs.task_world.mission`.

Config: ``[map]`` (size, obstacles or a number of random ones, victims / objects or how many to
draw, drop zone), ``[[robots]]`` as in the ``negotiate`` kind (``name``, ``position``, optional
``speed``, ``sensor_width``, ``battery``, ``payload``, ``skills``) plus ``type`` (``scout``,
``ugv``, ``hauler``: defaults for the rest, see :mod:`envs.task_world.robots`; the power draw
comes from the world's energy model, so ``power`` is not a key here), optional ``[failure]``
(``robot``, ``at_s``: removed mid-mission, the survivors re-split its remaining work).
``gif = true`` also saves ``plots/<method>_seed<S>.gif``, an animated GIF of each run.
Random map content is drawn from the seed.

Records: ``type = "sample"`` (method, t, coverage, victims_found, delivered, energy_j, pos:
robot -> [x, y]) every ``record_every_s``; ``type = "event"`` (method, event = allocation |
failure | renegotiation | help, t, split, ...). Summary: ``completion_s`` (method -> s, null when
not completed by ``max_time_s``), ``completed``, ``ratio_vs_best_baseline`` (negotiation / best
completed baseline), ``distance_m`` / ``energy_j`` / ``idle_s`` (robot -> value, for the
negotiated run), the same per method in ``*_by_method``, ``planned_makespan_s`` (method -> the
allocation's own makespan estimate, s, where it has one), ``negotiation`` (agreed, rounds,
messages, fallback), ``renegotiations``, ``refused_objects``, ``final`` per method, ``wall_s``.
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import Field, field_validator, model_validator

from experiments.plotting import by_seed, first_seed, per_seed_summaries, pyplot, save, seed_band, seed_bars, trajectories
from experiments.plotting import colour as cycle_colour
from experiments.registry import ExperimentConfig, Kind, StrictModel, register

METHODS = ("negotiation", "equal_split", "auction", "cbba", "centralized")
BASELINES = ("equal_split", "auction", "cbba", "centralized")


class MapConfig(StrictModel):
    width: float = Field(20.0, gt=4, le=500, description="map width, m")
    height: float = Field(20.0, gt=4, le=500, description="map height, m")
    cell: float = Field(0.5, gt=0, le=5, description="coverage grid cell, m")
    obstacles: list[list[list[float]]] = Field(default_factory=list, description="polygons [[x, y], ...], m")
    random_obstacles: int = Field(0, ge=0, le=50, description="rectangular obstacles drawn from the seed")
    victims: list[list[float]] = Field(default_factory=list, description="[[x, y], ...], m")
    n_victims: int = Field(0, ge=0, le=200, description="victims drawn from the seed (when `victims` is empty)")
    objects: list[list[float]] = Field(default_factory=list, description="[[x, y, mass_kg], ...]")
    n_objects: int = Field(0, ge=0, le=12, description="objects drawn from the seed (when `objects` is empty)")
    heavy_fraction: float = Field(0.3, ge=0, le=1, description="share of drawn objects that are heavy")
    light_mass: float = Field(2.5, gt=0, description="mass of a drawn light object, kg")
    heavy_mass: float = Field(12.0, gt=0, description="mass of a drawn heavy object, kg")
    drop_zone: list[float] = Field(default_factory=lambda: [0.0, 0.0, 3.0, 3.0], description="[x0, y0, x1, y1], m")

    @field_validator("drop_zone")
    @classmethod
    def _box(cls, v):
        if len(v) != 4 or not (v[0] < v[2] and v[1] < v[3]):
            raise ValueError(f"drop_zone must be [x0, y0, x1, y1] with x0 < x1 and y0 < y1, got {v}")
        return v

    @field_validator("objects")
    @classmethod
    def _objects(cls, v):
        for k, o in enumerate(v):
            if len(o) != 3 or not all(math.isfinite(c) for c in o) or o[2] <= 0:
                raise ValueError(f"objects[{k}] must be [x, y, mass_kg] with mass > 0, got {o}")
        return v

    @field_validator("victims")
    @classmethod
    def _victims(cls, v):
        for k, o in enumerate(v):
            if len(o) != 2 or not all(math.isfinite(c) for c in o):
                raise ValueError(f"victims[{k}] must be [x, y], got {o}")
        return v

    @field_validator("obstacles")
    @classmethod
    def _obstacles(cls, v):
        from shapely.geometry import Polygon

        for k, poly in enumerate(v):
            if len(poly) < 3 or any(len(p) != 2 or not all(math.isfinite(c) for c in p)
                                    for p in poly):
                raise ValueError(f"obstacles[{k}] must be a polygon of >= 3 finite [x, y] "
                                 f"vertices, got {poly}")
            shape = Polygon(poly)
            if not shape.is_valid or shape.area <= 0:
                raise ValueError(f"obstacles[{k}] must be a simple polygon with positive area, "
                                 f"got {poly}")
        return v

    @model_validator(mode="after")
    def _inside_the_map(self):
        for name, points in (("victims", self.victims), ("objects", self.objects)):
            for k, p in enumerate(points):
                if not (0 <= p[0] <= self.width and 0 <= p[1] <= self.height):
                    raise ValueError(f"map.{name}[{k}] = {p[:2]} lies outside the "
                                     f"{self.width} x {self.height} m map")
        return self


class MissionRobot(StrictModel):
    name: str = Field(..., min_length=1)
    type: Literal["scout", "ugv", "hauler"] = Field(..., description="robot type (defaults per type)")
    position: list[float] = Field(..., description="[x, y] start, m")
    speed: float | None = Field(None, gt=0, description="top speed, m/s")
    sensor_width: float | None = Field(None, gt=0, description="footprint swath, m")
    battery: float | None = Field(None, gt=0, description="battery, J")
    payload: float | None = Field(None, ge=0, description="heaviest load, kg")
    skills: list[str] = Field(default_factory=list)
    heading: float = Field(0.0, description="start heading, rad")
    mass: float | None = Field(None, gt=0, description="kg")
    radius: float | None = Field(None, gt=0, le=3, description="body radius, m")
    turn_rate: float | None = Field(None, gt=0, description="rad/s")
    sensor_range: float | None = Field(None, gt=0, description="range-sensor reach, m")
    comm_range: float | None = Field(None, gt=0, description="radio range, m")

    @field_validator("position")
    @classmethod
    def _xy(cls, v):
        if len(v) != 2 or not all(math.isfinite(c) for c in v):
            raise ValueError(f"position must be [x, y] with finite numbers, got {v}")
        return v

    def build(self):
        from envs.task_world import make_robot

        kw = {k: getattr(self, k) for k in ("speed", "sensor_width", "battery", "payload", "mass", "radius",
                                             "turn_rate", "sensor_range", "comm_range")}
        return make_robot(self.name, self.type, position=tuple(self.position), heading=self.heading,
                          skills=frozenset(self.skills), **kw)


class FailureConfig(StrictModel):
    robot: str = Field(..., description="name of the robot removed")
    at_s: float = Field(..., ge=0, description="mission time of the removal, s")


def _default_robots() -> list[MissionRobot]:
    return [MissionRobot(name="scout", type="scout", position=[2.0, 6.0]),
            MissionRobot(name="ugv", type="ugv", position=[6.0, 2.0]),
            MissionRobot(name="hauler", type="hauler", position=[4.5, 4.5])]


class MissionConfig(ExperimentConfig):
    kind: Literal["mission"] = "mission"
    mission: Literal["search_and_rescue", "cooperative_mapping", "cooperative_transport"] = Field(
        "cooperative_mapping", description="which mission")
    map: MapConfig = Field(default_factory=lambda: MapConfig(random_obstacles=3))
    robots: list[MissionRobot] = Field(default_factory=_default_robots)
    failure: FailureConfig | None = Field(None, description="remove a robot mid-mission")
    methods: list[Literal["negotiation", "equal_split", "auction", "cbba", "centralized"]] = Field(
        default_factory=lambda: list(METHODS), description="allocation methods to run")
    coverage_goal: float = Field(0.95, gt=0, le=1, description="mapping: covered share of coverable cells")
    max_time_s: float = Field(400.0, gt=0, le=100_000, description="mission time limit, s")
    dt: float = Field(0.1, gt=0, le=1, description="world step, s")
    record_every_s: float = Field(1.0, gt=0, description="sample period of the metrics, s")
    max_rounds: int = Field(200, ge=1, le=100_000,
                            description="negotiation: offers before giving up; cbba: consensus rounds before giving up")
    object_value: float = Field(200.0, gt=0, description="transport: value of one delivered object")
    value_per_m2: float = Field(1.0, gt=0, description="areas: value of one swept m^2 (a robot's time costs 1 per s)")
    gif: bool = Field(False, description="save an animated GIF of each method's run in the run's plots/")
    gif_every_s: float = Field(2.0, gt=0, description="simulated seconds between GIF frames")
    auction_block_m: float = Field(4.0, gt=0, description="auction and cbba: side of the area blocks, m")
    cbba_lambda: float = Field(0.95, gt=0, le=1, description="cbba: reward discount λ per τ (score Σ c_j λ^(t_j/τ))")
    cbba_tau_s: float | None = Field(None, gt=0, allow_inf_nan=False,
                                     description="cbba: discount time scale τ, s (default max_time_s / 10)")
    price_lanes: bool = Field(False, description="negotiation/centralized: price area parts with the executor's "
                                                 "lanes, links and turns (plans closer to execution, executed missions slower)")

    @field_validator("robots")
    @classmethod
    def _team(cls, v):
        names = [r.name for r in v]
        if len(v) < 1:
            raise ValueError("a mission needs at least one robot")
        if len(set(names)) != len(names):
            raise ValueError(f"robot names must be distinct, got {names}")
        return v

    @field_validator("methods")
    @classmethod
    def _methods(cls, v):
        if not v or len(set(v)) != len(v):
            raise ValueError(f"methods must be a non-empty list without repeats, got {v}")
        return v

    @model_validator(mode="after")
    def _consistent(self):
        W, H = self.map.width, self.map.height
        for r in self.robots:
            x, y = r.position
            if not (0 < x < W and 0 < y < H):
                raise ValueError(f"robot {r.name!r} position {r.position} is off the {W} x {H} m map")
        if self.failure is not None and self.failure.robot not in [r.name for r in self.robots]:
            raise ValueError(f"failure.robot {self.failure.robot!r} is not one of the robots "
                             f"{[r.name for r in self.robots]}")
        if self.mission == "search_and_rescue" and not (self.map.victims or self.map.n_victims):
            raise ValueError("search_and_rescue needs map.victims or map.n_victims > 0")
        if self.mission == "cooperative_transport" and not (self.map.objects or self.map.n_objects):
            raise ValueError("cooperative_transport needs map.objects or map.n_objects > 0")
        return self


def build_setup(cfg: MissionConfig, seed: int):
    """The :class:`envs.task_world.mission.MissionSetup` for one seed (random content from it)."""
    from envs.task_world import MapSpec, random_map
    from envs.task_world.mission import MissionSetup

    m = cfg.map
    robots = [r.build() for r in cfg.robots]
    rng = np.random.default_rng([seed, 11])
    drawn = random_map(rng, width=m.width, height=m.height, n_obstacles=m.random_obstacles,
                       n_victims=0 if m.victims else m.n_victims, n_objects=0 if m.objects else m.n_objects,
                       heavy_fraction=m.heavy_fraction, light_mass=m.light_mass, heavy_mass=m.heavy_mass,
                       keep_clear=[r.position for r in robots], clear_radius=1.5, drop_zone=tuple(m.drop_zone),
                       cell=m.cell, fixed_obstacles=m.obstacles)
    victims = np.asarray(m.victims, float).reshape(-1, 2) if m.victims else drawn.victims
    objects = np.asarray(m.objects, float).reshape(-1, 3) if m.objects else drawn.objects
    if cfg.mission != "search_and_rescue":
        victims = np.zeros((0, 2))
    if cfg.mission != "cooperative_transport":
        objects = np.zeros((0, 3))
    spec = MapSpec(width=m.width, height=m.height, cell=m.cell,
                   obstacles=drawn.obstacles,
                   victims=victims, objects=objects, drop_zone=tuple(m.drop_zone))
    bad = [r.name for r in robots if spec.in_obstacle([r.position], r.radius)[0]]
    if bad:
        raise ValueError(f"robot start inside an obstacle or closer than its radius to it: {bad}")
    failure = (cfg.failure.robot, cfg.failure.at_s) if cfg.failure else None
    return MissionSetup(mission=cfg.mission, spec=spec, robots=robots, coverage_goal=cfg.coverage_goal,
                        max_time_s=cfg.max_time_s, dt=cfg.dt, failure=failure, record_every_s=cfg.record_every_s,
                        max_rounds=cfg.max_rounds, object_value=cfg.object_value, block_m=cfg.auction_block_m,
                        value_per_m2=cfg.value_per_m2, cbba_lambda=cfg.cbba_lambda, cbba_tau_s=cfg.cbba_tau_s,
                        price_lanes=cfg.price_lanes)


def run(cfg: MissionConfig, seed: int, log) -> dict:
    from envs.task_world.mission import run_method

    t0 = time.perf_counter()
    setup = build_setup(cfg, seed)
    log.record(type="map", **setup.spec.to_json())
    results = {}
    with log.progress(len(cfg.methods), "methods") as bar:
        for method in cfg.methods:
            tm = time.perf_counter()
            want_gif = cfg.gif and getattr(log, "run_dir", None) is not None
            res = run_method(setup, method, seed, frame_every_s=cfg.gif_every_s if want_gif else None)
            if want_gif and res.frames:
                from envs.task_world import save_gif

                save_gif(res.frames, Path(log.run_dir) / "plots" / f"{method}_seed{seed}.gif", fps=8)
                res.frames = []
            for s in res.samples:
                log.record(type="sample", method=method, **s)
            for e in res.events:
                log.record(type="event", method=method, **e)
            results[method] = (res, time.perf_counter() - tm)
            bar.update(1)
    completion = {m: r.completion_s for m, (r, _) in results.items()}
    base = [completion[m] for m in BASELINES if completion.get(m) is not None]
    neg = completion.get("negotiation")
    ratio = (neg / min(base)) if (neg is not None and base and min(base) > 0) else None
    main = results.get("negotiation", next(iter(results.values())))[0]
    neg_info = results["negotiation"][0].info if "negotiation" in results else {}
    summary = {
        "mission": cfg.mission,
        "completion_s": completion,
        "completed": {m: r.completed for m, (r, _) in results.items()},
        "ratio_vs_best_baseline": ratio,
        "distance_m": main.distance_m,
        "energy_j": main.energy_j,
        "idle_s": main.idle_s,
        "distance_m_by_method": {m: r.distance_m for m, (r, _) in results.items()},
        "energy_j_by_method": {m: r.energy_j for m, (r, _) in results.items()},
        "idle_s_by_method": {m: r.idle_s for m, (r, _) in results.items()},
        "planned_makespan_s": {m: r.info.get("planned_makespan_s") for m, (r, _) in results.items()},
        "final": {m: r.final for m, (r, _) in results.items()},
        "renegotiations": {m: sum(e["event"] == "renegotiation" for e in r.events) for m, (r, _) in results.items()},
        "refused_objects": {m: r.final["objects_refused"] for m, (r, _) in results.items()},
        "wall_s": time.perf_counter() - t0,
        "wall_s_by_method": {m: w for m, (_, w) in results.items()},
    }
    if "negotiation" in results:
        summary["negotiation"] = {"agreed": bool(neg_info.get("agreed", False)),
                                  "rounds": int(neg_info.get("rounds", 0)),
                                  "messages": int(neg_info.get("messages", 0)),
                                  "fallback": neg_info.get("fallback")}
        summary["wall_negotiation_s"] = float(neg_info.get("wall_negotiation_s", 0.0))
    return summary


# ----------------------------------------------------------------------------- plots
def _colours():
    from envs.task_world.render import ROBOT_COLOURS

    return [tuple(c / 255 for c in col) for col in ROBOT_COLOURS]


def _progress_band(ax, samples, method, key, label, c, **kw) -> None:
    """``key`` over mission time for ``method``: mean over seeds with a 95 % band (a seed that
    finished holds its final value)."""
    per = by_seed(samples, lambda r: r["method"] == method)
    if per:
        seed_band(ax, [[s["t"] for s in ss] for ss in per.values()],
                  [[s[key] for s in ss] for ss in per.values()], label, c, ragged="hold", **kw)


def plot(runs, out_dir: Path) -> list[Path]:
    """Per run: the map with each robot's area and trajectory for every method (the run's first
    seed, a one-seed picture); progress over time per method (mean over seeds with a 95 %
    band); energy per robot per method (mean bar, 95 % error bar, seed dots). With several runs,
    ``progress.png`` overlays every run's progress bands (one colour per run and method)."""
    plt = pyplot()
    from matplotlib.patches import Polygon as MplPolygon, Rectangle

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths: list[Path] = []
    cols = _colours()
    overlay: list[tuple] = []
    for run_ in runs:
        if not run_.records:
            continue
        seed = first_seed(run_)
        recs = [r for r in run_.records if r.get("seed") == seed]
        all_samples = [r for r in run_.records if r.get("type") == "sample"]
        cfg = run_.config or {}
        mission = cfg.get("mission", "mission")
        maps = [r for r in recs if r.get("type") == "map"]
        methods = list(dict.fromkeys(r["method"] for r in recs if r.get("type") == "sample"))
        if not maps or not methods:
            continue
        mp = maps[0]
        names = list(dict.fromkeys(n for r in recs if r.get("type") == "sample" for n in r["pos"]))
        colour = {n: cols[i % len(cols)] for i, n in enumerate(names)}
        tag = f"{run_.label}_seed{seed}".replace("/", "_")
        run_tag = f"{run_.label}".replace("/", "_")
        # 1. map, areas, trajectories
        fig, axes = plt.subplots(1, len(methods), figsize=(4.2 * len(methods), 4.4), squeeze=False)
        for ax, m in zip(axes[0], methods):
            ax.add_patch(Rectangle((0, 0), mp["width"], mp["height"], fill=False, lw=1))
            x0, y0, x1, y1 = mp["drop_zone"]
            if mission == "cooperative_transport":
                ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, color="gold", alpha=0.5))
            for o in mp["obstacles"]:
                ax.add_patch(MplPolygon(o, color="0.45"))
            ev = [r for r in recs if r.get("type") == "event" and r["method"] == m]
            for e in ev:
                if e["event"] not in ("allocation", "renegotiation"):
                    continue
                for n, part in e["split"].items():
                    if isinstance(part, dict):
                        for ring in part["rings"]:
                            ax.add_patch(MplPolygon(ring, facecolor=colour.get(n, "k"), alpha=0.18,
                                                    edgecolor=colour.get(n, "k"),
                                                    hatch="//" if e["event"] == "renegotiation" else None))
                    else:
                        for k in part:
                            ox, oy, mass = mp["objects"][k]
                            ax.scatter([ox], [oy], marker="s", s=30 + 4 * mass, color=colour.get(n, "k"),
                                       edgecolor="k", zorder=4)
            samples = [r for r in recs if r.get("type") == "sample" and r["method"] == m]
            trajectories(ax, samples, names, colour)
            for e in ev:
                if e["event"] == "failure" and samples:
                    last = [s["pos"][e["robot"]] for s in samples if e["robot"] in s["pos"]]
                    if last:
                        ax.scatter([last[-1][0]], [last[-1][1]], marker="x", s=80, color="k", zorder=5)
            if mp["victims"]:
                v = np.array(mp["victims"])
                ax.scatter(v[:, 0], v[:, 1], marker="+", color="red", s=50, zorder=5)
            ax.set_xlim(0, mp["width"])
            ax.set_ylim(0, mp["height"])
            ax.set_aspect("equal")
            ax.set_title(m)
        axes[0][0].legend(fontsize=7, loc="upper right")
        fig.suptitle(f"{mission} (seed {seed}): areas / objects and trajectories (x = failure)")
        paths.append(save(fig, out_dir / f"{tag}_map.png", dpi=90))
        # 2. progress over time
        key, ylabel = {"search_and_rescue": ("victims_found", "victims found"),
                       "cooperative_mapping": ("coverage", "coverage (share of coverable cells)"),
                       "cooperative_transport": ("delivered", "objects delivered")}.get(mission, ("coverage", "coverage"))
        fig, ax = plt.subplots(figsize=(6, 4))
        for j, m in enumerate(methods):
            _progress_band(ax, all_samples, m, key, m, cycle_colour(j), lw=2.2 if m == "negotiation" else 1.4)
            overlay.append((run_, mission, key, ylabel, m, all_samples))
        ax.set_xlabel("mission time, s")
        ax.set_ylabel(ylabel)
        ax.set_title(f"{mission}: progress per method")
        ax.legend(fontsize=8)
        paths.append(save(fig, out_dir / f"{run_tag}_progress.png", dpi=90))
        # 3. energy per robot: each seed's figure, mean bar + interval + seed dots
        per = [f.get("energy_j_by_method") or {} for f in per_seed_summaries(run_.summary).values()]
        per = [e for e in per if e]
        if per:
            fig, ax = plt.subplots(figsize=(6, 4))
            ms = list(dict.fromkeys(m for e in per for m in e))
            width = 0.8 / max(len(ms), 1)
            for j, m in enumerate(ms):
                vals = [[e[m][n] / 1000 for e in per if m in e and n in e[m]] for n in names]
                seed_bars(ax, np.arange(len(names)) + j * width, vals, width, m, cycle_colour(j))
            ax.set_xticks(np.arange(len(names)) + 0.4 - width / 2)
            ax.set_xticklabels(names)
            ax.set_ylabel("energy, kJ")
            ax.set_title(f"{mission}: energy per robot")
            ax.legend(fontsize=8)
            paths.append(save(fig, out_dir / f"{run_tag}_energy.png", dpi=90))
    if len(runs) > 1 and overlay:
        fig, ax = plt.subplots(figsize=(7, 4.5))
        for k, (run_, mission, key, _, m, samples) in enumerate(overlay):
            _progress_band(ax, samples, m, key, f"{run_.label} ({mission}): {m}", cycle_colour(k))
        ax.set_xlabel("mission time, s")
        ax.set_ylabel(" / ".join(dict.fromkeys(o[3] for o in overlay)))
        ax.set_title("progress per run and method")
        ax.legend(fontsize=7)
        paths.append(save(fig, out_dir / "progress.png", dpi=90))
    return paths


KIND = register(Kind(
    name="mission",
    schema=MissionConfig,
    run=run,
    plot=plot,
    description="a heterogeneous team executes negotiated vs equal-split/auction/cbba/centralized splits of a "
                "mission (negotiation beats auction and CBBA in all four bundled missions, <= 1.04 x centralized)",
))
