"""The team_mission kind (executed in the task world) and the evolved-robot export."""

import json
import tomllib
from pathlib import Path

import pytest
from pydantic import ValidationError

from agents.skill_registry import BUNDLED_FIGURES, load_figures_file
from experiments.evolved import evolved_capabilities, load_genome
from experiments.kinds.team_mission import DATA, TeamMissionConfig, run
from experiments.runlog import SeedLog
from modules import measure_gait
from modules.genome import Genome

CONFIG = Path(__file__).resolve().parents[2] / "experiments" / "configs" / "team_mission.toml"
WALKER = DATA / "team_mission_walker.json"


def _cfg(**changes) -> TeamMissionConfig:
    d = tomllib.loads(CONFIG.read_text())
    d.update(changes)
    return TeamMissionConfig(**d)


class _Log(SeedLog):
    def __init__(self):
        super().__init__(None, 0)
        self.rows = []

    def record(self, *args, **kw):
        self.rows.append({**(args[0] if args else {}), **kw})
        return super().record(*args, **kw)


@pytest.fixture(scope="module")
def bundled():
    log = _Log()
    return run(_cfg(), 0, log), log.rows


def _owner(assignment: dict) -> dict:
    return {p["job"] if isinstance(p, dict) else p: r for r, ps in assignment.items() for p in ps}


def _small(**changes) -> TeamMissionConfig:
    """Three robots, four jobs: a survey, an inspection, a pick and its carry (seconds to run)."""
    d = tomllib.loads(CONFIG.read_text())
    d["robots"] = [r for r in d["robots"] if r["name"] != "walker"]
    keep = ("survey_A", "inspect_2", "pick_bin1", "carry_bin1")
    d["jobs"] = [j for j in d["jobs"] if j["name"] in keep]
    for j in d["jobs"]:
        if j["name"] == "pick_bin1":
            j["uses"] = 2
        if j["name"] == "carry_bin1":
            j["uses"] = 2
        if j["name"] == "inspect_2":
            j["uses"] = 2
    d.update(changes)
    return TeamMissionConfig(**d)


def test_bundled_config_runs_every_method_in_the_task_world(bundled):
    s, _ = bundled
    assert s["executed_in"] == "task_world"
    assert set(s["completion_s"]) == {"negotiation", "auction", "cbba", "centralized", "skills_ignored"}
    assert all(s["completed"].values()) and all(v > 0 for v in s["completion_s"].values())
    jobs = [j.name for j in _cfg().jobs]
    assert sorted(_owner(s["assignment"])) == sorted(jobs)      # every job taken exactly once
    h = s["headline"]
    assert h["best_baseline"] in ("auction", "cbba")
    assert h["ratio"] == pytest.approx(s["completion_s"]["negotiation"] / s["completion_s"][h["best_baseline"]])
    assert h["best_baseline_s"] == min(s["completion_s"]["auction"], s["completion_s"]["cbba"])
    json.dumps(s)


def test_skills_decide_who_takes_inspection_picking_and_rough_terrain(bundled):
    s, _ = bundled
    own = _owner(s["assignment"])
    assert own["inspect_1"] == own["inspect_2"] == "wheel_a"       # the only pose_estimation robot
    assert own["pick_bin1"] in ("wheel_b", "arm") and own["pick_bin2"] in ("wheel_b", "arm")
    assert own["survey_B"] != "wheel_a" and own["carry_B"] != "wheel_a"   # it cannot cross the rubble
    part = next(p for p in s["assignment"]["wheel_a"] if p["job"] == "inspect_1")
    fig = load_figures_file(BUNDLED_FIGURES)["pose_estimation"]["default"]
    assert part["decided_by"]["pose_estimation"]["success_rate"] == fig.success_rate
    assert part["alternatives"]["walker"] == {"refused": "lacks pose_estimation"}
    b = next(p for p in s["assignment"][own["survey_B"]] if p["job"] == "survey_B")
    assert b["alternatives"]["wheel_a"] == {"refused": "cannot cross rough terrain"}


def test_the_skills_code_runs_at_every_use(bundled):
    s, rows = bundled
    calls = s["skill_calls"]
    assert set(calls) == {"pose", "binpick"}
    cfg = _cfg()
    uses = {k: sum(j.uses for j in cfg.jobs if j.kind == k) for k in ("inspect", "pick")}
    assert calls["pose"]["successes"] == uses["inspect"] and calls["pose"]["calls"] >= uses["inspect"]
    assert calls["binpick"]["successes"] == uses["pick"] and calls["binpick"]["calls"] >= uses["pick"]
    att = [r for r in rows if r.get("type") == "skill_call" and r["method"] == "negotiation"]
    pose = [r for r in att if r["skill"] == "pose_estimation"]
    assert len(pose) == calls["pose"]["calls"]
    ok = [r for r in pose if r["ok"]]
    assert ok and all(r["rot_err_deg"] <= 5.0 for r in ok)            # scored against the truth
    assert any(not r["ok"] for r in att) or calls["pose"]["calls"] == uses["inspect"]
    picks = [r for r in att if r["skill"] == "bin_picking"]
    assert all(r["motion_s"] > 0 for r in picks if r["ok"])            # time from the arm trajectory
    assert sum(r["time_s"] for r in att) == pytest.approx(calls["pose"]["time_s"] + calls["binpick"]["time_s"],
                                                          abs=1e-4)
    # the robot stands still for the attempts' time: skill segments of the timeline add up to it
    tl = next(r for r in rows if r.get("type") == "timeline" and r["method"] == "negotiation")["robots"]
    seg = sum(b - a for segs in tl.values() for lab, job, a, b in segs if lab == "skill")
    assert seg >= sum(r["time_s"] for r in att) - 1e-6


def test_ignoring_skills_makes_robots_fail_jobs_and_the_mission_slower(bundled):
    s, rows = bundled
    assert s["failures"]["negotiation"] == []
    fails = s["failures"]["skills_ignored"]
    assert any(f["reason"].startswith("lacks") for f in fails)
    assert s["completion_s"]["skills_ignored"] > s["completion_s"]["negotiation"]
    assert s["speedup"] == pytest.approx(s["completion_s"]["skills_ignored"] / s["completion_s"]["negotiation"])
    done = [r for r in rows if r.get("type") == "job" and r["method"] == "negotiation" and r["ok"]]
    assert max(r["end_s"] for r in done) == pytest.approx(s["completion_s"]["negotiation"])


def test_execution_respects_the_order_of_work(bundled):
    _, rows = bundled
    for method in ("negotiation", "auction", "cbba", "centralized", "skills_ignored"):
        ok = [r for r in rows if r.get("type") == "job" and r["method"] == method and r["ok"]]
        end = {r["job"]: r["end_s"] for r in ok}
        start = {r["job"]: r["start_s"] for r in ok}
        for j in _cfg().jobs:
            for a in j.after:
                assert start[j.name] >= end[a] - 1e-9, (method, j.name, a)


def test_robots_move_in_the_world_and_stay_off_terrain_they_cannot_cross(bundled):
    s, rows = bundled
    for m, dist in s["distance_m"].items():
        assert all(d > 0 for n, d in dist.items() if s["plans"][m].get(n)), m
    mp = next(r for r in rows if r.get("type") == "map")
    (x0, y0), (x1, y1) = mp["rough"][0][0], mp["rough"][0][2]
    for r in rows:
        if r.get("type") == "sample":
            x, y = r["pos"]["wheel_a"]
            assert not (x0 + 0.2 < x < x1 - 0.2 and y0 + 0.2 < y < y1 - 0.2)


def test_a_job_no_robot_can_do_is_refused_before_execution_with_its_reason():
    d = _small(methods=["negotiation"]).model_dump()
    for r in d["robots"]:
        r["skills"] = [k for k in r["skills"] if k != "pose_estimation"]
        r["skill_figures"] = {k: v for k, v in r["skill_figures"].items() if k != "pose_estimation"}
    log = _Log()
    s = run(TeamMissionConfig(**d), 0, log)
    why = s["unassignable"]["negotiation"]["inspect_2"]
    assert "wheel_a: lacks pose_estimation" in why and "arm: lacks pose_estimation" in why
    assert not any(r.get("type") == "job" and r["job"] == "inspect_2" for r in log.rows)
    assert s["completion_s"]["negotiation"] is None and not s["completed"]["negotiation"]


def test_same_seed_same_records():
    a, b = _Log(), _Log()
    cfg = _small(methods=["negotiation", "auction"])
    run(cfg, 3, a)
    run(cfg, 3, b)
    strip = [[{k: v for k, v in r.items() if not k.startswith("wall")} for r in log.rows] for log in (a, b)]
    assert strip[0] == strip[1]


# --- evolved robots ----------------------------------------------------------------------------
def _loco_run(tmp_path, finals):
    d = tmp_path / "locomotion-run"
    d.mkdir()
    (d / "config.toml").write_text('kind = "locomotion"\nseeds = [0]\n')
    with (d / "metrics.jsonl").open("w") as f:
        f.write(json.dumps({"seed": 0, "method": "coevolution", "best_speed": 0.1}) + "\n")
        for method, seed, speed, genome in finals:
            f.write(json.dumps({"seed": seed, "method": method, "final": True, "best_speed": speed,
                                "best_genome": genome.to_json(indent=None)}) + "\n")
    return d


def test_evolved_export_measures_speed_from_the_genomes_own_gait(tmp_path):
    from modules import quadruped
    walker = Genome.from_json(WALKER.read_text())
    other = quadruped()
    d = _loco_run(tmp_path, [("coevolution", 0, 0.9, walker), ("random", 0, 0.1, other)])
    g, origin = load_genome(d, "best")
    assert g.hash() == walker.hash() and origin["method"] == "coevolution"
    cap = evolved_capabilities("w", (1.0, 2.0), run=d, individual="best", terrain=("flat",))
    gait = measure_gait(walker)       # modules.gait: equal to modules.simulate's speed (tests/modules)
    assert cap.speed == pytest.approx(gait["speed"], rel=1e-12)   # measured, not the logged 0.9
    assert cap.speed != 0.9
    assert cap.energy_per_m == pytest.approx(gait["energy_j"] / gait["distance_m"])
    assert gait["energy_j"] > 0 and dict(cap.origin)["hash"] == walker.hash()
    assert dict(cap.origin)["method"] == "coevolution" and dict(cap.origin)["logged_speed"] == "0.9"
    assert load_genome(d, "random")[0].hash() == other.hash()
    assert load_genome(d, "random:0")[0].hash() == other.hash()


def test_mission_config_can_name_an_evolved_run(tmp_path):
    walker = Genome.from_json(WALKER.read_text())
    d = _loco_run(tmp_path, [("coevolution", 0, 0.2, walker)])
    cfg = tomllib.loads(CONFIG.read_text())
    for r in cfg["robots"]:
        if r["name"] == "walker":
            r["evolved"] = {"run": str(d), "individual": "coevolution"}
    s = run(TeamMissionConfig(**{**cfg, "methods": ["negotiation"]}), 0, SeedLog(None, 0))
    assert s["team"]["walker"]["origin"]["run"] == str(d)
    assert s["team"]["walker"]["locomotion"]["speed"] == pytest.approx(measure_gait(walker)["speed"])


def test_missing_run_dir_or_individual_gives_clear_errors(tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        load_genome(tmp_path / "nope")
    d = _loco_run(tmp_path, [("coevolution", 0, 0.2, Genome.from_json(WALKER.read_text()))])
    with pytest.raises(ValueError, match="no individual 'ghost'; allowed"):
        load_genome(d, "ghost")
    with pytest.raises(ValueError, match="no seed '7'"):
        load_genome(d, "coevolution:7")
    cfg = tomllib.loads(CONFIG.read_text())
    cfg["robots"][3]["evolved"] = {"run": str(tmp_path / "nope")}
    with pytest.raises(ValidationError, match="does not exist"):
        TeamMissionConfig(**cfg)
    cfg["robots"][3]["evolved"] = {"run": str(d), "individual": "ghost"}
    with pytest.raises(ValidationError, match="no individual 'ghost'"):
        TeamMissionConfig(**cfg)
    cfg["robots"][3]["evolved"] = {"genome": "missing.json"}
    with pytest.raises(ValidationError, match="does not exist"):
        TeamMissionConfig(**cfg)


def _set(*path_and_value):
    """A change to a config dict: set the item at ``path`` (keys and indices) to ``value``."""
    *path, value = path_and_value

    def change(d):
        for k in path[:-1]:
            d = d[k]
        d[path[-1]] = value
    return change


def _two_phases(d):
    d["phases"] = [["carry_B", "survey_A"], [j["name"] for j in d["jobs"] if j["name"] not in
                                             ("carry_B", "survey_A")]]


@pytest.mark.parametrize("change, match", [
    (_set("robots", 0, "skills", ["teleport"]), "unknown skill 'teleport'"),
    (_set("robots", 1, "skill_figures", {"bin_picking": "shiny"}), "no measured variant 'shiny'"),
    (_set("jobs", 2, "after", ["nowhere"]), "unknown job"),
    (_set("robots", 3, "speed", 1.0), "measured, not given"),
    (_set("jobs", 1, "terrain", "flat"), "lies on 'rough' ground"),
    (_set("jobs", 0, "at", [30.0, 8.0]), "outside the 24 x 16 m world"),
    (_set("robots", 0, "rough_speed", 0.2), "does not include 'rough'"),
    (_two_phases, "earlier phase"),
], ids=["skill", "figure", "after", "measured", "terrain", "outside", "rough_speed", "phases"])
def test_bad_mission_configs_are_rejected(change, match):
    bad = tomllib.loads(CONFIG.read_text())
    change(bad)
    with pytest.raises(ValidationError, match=match):
        TeamMissionConfig(**bad)


def test_ecosystem_individuals_by_id_and_best_school_speed(tmp_path):
    from modules import quadruped
    walker = Genome.from_json(WALKER.read_text())
    d = tmp_path / "ecosystem-run"
    d.mkdir()
    (d / "config.toml").write_text('kind = "ecosystem"\n')
    rows = [{"seed": 0, "event": "birth", "id": 3, "genome": walker.to_json(None)},
            {"seed": 0, "event": "birth", "id": 7, "genome": quadruped().to_json(None)},
            {"seed": 0, "event": "school", "id": 3, "stages": [{"stage": "move", "before": 0.0, "after": 0.05}]},
            {"seed": 0, "event": "school", "id": 7, "stages": [{"stage": "move", "before": 0.0, "after": 0.02}]}]
    (d / "metrics.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    assert load_genome(d, "best")[0].hash() == walker.hash()
    assert load_genome(d, 7)[0].hash() == quadruped().hash()
    with pytest.raises(ValueError, match="no individual '9'"):
        load_genome(d, 9)


def test_plot_draws_the_assignment_and_the_timeline(bundled, tmp_path):
    from types import SimpleNamespace

    from experiments.kinds.team_mission import plot
    s, rows = bundled
    run_ = SimpleNamespace(summary=s, records=[{**r, "seed": 0} for r in rows], config={"seeds": [0]},
                           label="x")
    paths = plot([run_], tmp_path)
    assert sorted(p.name for p in paths) == ["assignment.png", "completion.png", "map.png", "timeline.png"]
    assert all(p.stat().st_size > 10_000 for p in paths)
