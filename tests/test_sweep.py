"""hexpipe sweep on Ray Tune: a local 2x2 grid, an Optuna search, bad input, a 127.0.0.1 cluster,
and a killed sweep that resumes.

Trials are tiny (a few hundred SAC steps, half-second eval episodes) because the suite shares two
cores. The local grid and Optuna sweeps share one Ray instance (the `local_ray` fixture); the
cluster and kill/resume tests start their own Ray and are marked slow.
"""

import csv
import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

pytest.importorskip("ray.tune")
pytest.importorskip("optuna")

TINY = {"steps": 300, "eval_every": 100, "checkpoint_every": 100, "eval_episodes": 1,
        "eval_episode_s": 0.5, "sac": {"learning_starts": 50, "batch_size": 32},
        "env": {"episode_s": 2.0}}


def write_sweep(path: Path, **sweep) -> Path:
    path.write_text(yaml.safe_dump(sweep, sort_keys=False))
    return path


def read_rows(path: Path) -> list[dict]:
    with path.open() as handle:
        return list(csv.DictReader(handle))


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def hexpipe(*args, **kwargs):
    return subprocess.run([sys.executable, "-m", "hexpipe.cli", *args], capture_output=True,
                          text=True, **kwargs)


@pytest.fixture(scope="module")
def local_ray():
    os.environ.setdefault("RAY_AIR_NEW_OUTPUT", "0")
    import ray

    ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield ray
    ray.shutdown()


def check_run_dir(run_dir: Path, terrain: str, seed: int, steps: int) -> None:
    cfg = yaml.safe_load((run_dir / "config.yaml").read_text())
    assert cfg["terrain"] == terrain and cfg["seed"] == seed and cfg["steps"] == steps
    assert (run_dir / "checkpoint" / "model.zip").is_file()
    assert (run_dir / "model.zip").is_file() and (run_dir / "best_model.zip").is_file()
    assert len(read_rows(run_dir / "progress.csv")) >= 1
    evals = read_rows(run_dir / "evaluations.csv")
    # (a resumed run may repeat the eval between its last checkpoint and the kill)
    assert sorted({int(r["env_steps"]) for r in evals}) == list(range(100, steps + 1, 100))
    assert json.loads((run_dir / "summary.json").read_text())["num_timesteps"] == steps


def test_local_grid_sweep_2_terrains_x_2_seeds(local_ray, tmp_path):
    from PIL import Image

    from hexpipe.stages import sweep as stage

    config = write_sweep(tmp_path / "sweep.yaml", base=TINY,
                         grid={"terrain": ["flat", "low-grass"], "seed": [0, 1]})
    out = tmp_path / "sweep"
    result = stage.run(config, out, progress=False)
    assert result["n_trials"] == 4 and not result["failed"] and result["complete"]

    rows = read_rows(out / "results.csv")
    assert list(rows[0])[:3] == ["trial_id", "terrain", "seed"]
    for key in ("best_eval_reward", "final_eval_reward", "final_forward_speed", "final_falls",
                "env_steps", "wall_s", "run_dir"):
        assert key in rows[0]
    assert sorted((r["terrain"], r["seed"]) for r in rows) == [
        ("flat", "0"), ("flat", "1"), ("low-grass", "0"), ("low-grass", "1")]
    for row in rows:
        assert row["status"] == "TERMINATED" and int(row["env_steps"]) == 300
        run_dir = Path(row["run_dir"])
        assert run_dir.parent == (out / "runs").resolve()
        check_run_dir(run_dir, row["terrain"], int(row["seed"]), 300)
        rewards = [float(r["eval_reward"]) for r in read_rows(run_dir / "evaluations.csv")]
        assert float(row["best_eval_reward"]) == pytest.approx(max(rewards))
        assert float(row["final_eval_reward"]) == pytest.approx(rewards[-1])
        # Each periodic evaluation reached Tune as one report.
        [trial_dir] = (out / "tune").glob(f"*{row['trial_id']}*")
        reported = [json.loads(line) for line in (trial_dir / "result.json").open()]
        assert [r["eval/mean_reward"] for r in reported] == pytest.approx(rewards)
        assert [r["env_steps"] for r in reported] == [100, 200, 300]

    summary = (out / "summary.md").read_text()
    best = max(rows, key=lambda r: float(r["best_eval_reward"]))
    assert f"Trial `{best['trial_id']}`" in summary
    from hexpipe.learn.trainer import resolve_train_config

    best_cfg = resolve_train_config({}, yaml.safe_load((out / "best_config.yaml").read_text()))
    assert (best_cfg.terrain, best_cfg.seed, best_cfg.steps) == (best["terrain"],
                                                                 int(best["seed"]), 300)
    for terrain in ("flat", "low-grass"):
        group = [float(r["best_eval_reward"]) for r in rows if r["terrain"] == terrain]
        mean = sum(group) / 2
        assert f"| terrain={terrain} | 2 | 0,1 | {mean:.3g} +- " in summary
    with Image.open(out / "curves.png") as image:
        assert image.format == "PNG" and image.size[0] >= 600
    assert yaml.safe_load((out / "sweep.yaml").read_text())["grid"]["seed"] == [0, 1]


def test_optuna_search_two_samples(local_ray, tmp_path):
    from hexpipe.stages import sweep as stage

    base = {**TINY, "terrain": "flat", "steps": 200}
    config = write_sweep(tmp_path / "sweep.yaml", base=base, num_samples=2, search={
        "sac.learning_rate": {"loguniform": [1.0e-4, 1.0e-3]},
        "env.reward.lambda_theta": {"uniform": [1.0, 5.0]}})
    out = tmp_path / "sweep"
    result = stage.run(config, out, progress=False)
    assert result["n_trials"] == 2 and not result["failed"] and result["complete"]
    rows = read_rows(out / "results.csv")
    assert len(rows) == 2
    for row in rows:
        lr, lam = float(row["sac.learning_rate"]), float(row["env.reward.lambda_theta"])
        assert 1e-4 <= lr <= 1e-3 and 1.0 <= lam <= 5.0
        cfg = yaml.safe_load((Path(row["run_dir"]) / "config.yaml").read_text())
        assert cfg["sac"]["learning_rate"] == pytest.approx(lr)
        assert cfg["env"]["reward"]["lambda_theta"] == pytest.approx(lam)
        assert cfg["resolved_env"]["reward"]["lambda_theta"] == pytest.approx(lam)
        check_run_dir(Path(row["run_dir"]), "flat", 0, 200)
    assert rows[0]["sac.learning_rate"] != rows[1]["sac.learning_rate"]
    assert "sac.learning_rate" in (out / "summary.md").read_text()


def test_grid_cross_search_runs_each_optuna_setting_at_every_grid_point():
    import optuna
    from ray.tune.search.optuna import OptunaSearch

    from hexpipe.sweep.ray_parts import GridCrossSearch
    from hexpipe.sweep.spec import load_sweep
    from hexpipe.sweep.tune_run import _grid_cross_searcher

    spec = load_sweep({"base": TINY, "grid": {"seed": [0, 1]}, "num_samples": 2,
                       "search": {"sac.learning_rate": {"loguniform": [1e-4, 1e-3]}}})
    searcher = _grid_cross_searcher(spec)
    assert isinstance(searcher, GridCrossSearch) and isinstance(searcher.inner, OptunaSearch)
    configs = [searcher.suggest(f"t{i}") for i in range(4)]
    assert searcher.suggest("t4") == GridCrossSearch.FINISHED
    assert [c["seed"] for c in configs] == [0, 1, 0, 1]
    assert configs[0]["sac.learning_rate"] == configs[1]["sac.learning_rate"]
    assert configs[2]["sac.learning_rate"] == configs[3]["sac.learning_rate"]
    assert configs[0]["sac.learning_rate"] != configs[2]["sac.learning_rate"]
    for i, value in enumerate([1.0, 3.0, 5.0, 9.0]):
        searcher.on_trial_complete(f"t{i}", {"eval/mean_reward": value})
    study = searcher.inner._ot_study
    done = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    assert sorted(t.value for t in done) == [2.0, 7.0]  # mean over the seeds of each setting


# ---- bad input: one line, exit 2, nothing written ----------------------------------------------
BAD = [
    ({"metrc": "eval/mean_reward", "grid": {"seed": [0]}}, "unknown key(s) ['metrc']"),
    ({"base": {"stepz": 10}, "grid": {"seed": [0]}}, "stepz"),
    ({"grid": {"sac.learnin_rate": [0.1]}}, "learnin_rate"),
    ({"grid": {}}, "grid is empty"),
    ({"grid": {"seed": []}}, "grid.seed is an empty list"),
    ({"grid": {"seed": [0]}, "metric": "eval/reward"}, "not reported by any trial"),
    ({"base": {"steps": 50}, "grid": {"seed": [0]}}, "no trial would ever report"),
    ({"grid": {"seed": [0]}, "search": {"sac.learning_rate": {"loguniform": [0.0, 1.0]}}},
     "loguniform needs low > 0"),
    ({"grid": {"terrain": ["moon"]}}, "moon"),
]


def run_cli(*args):
    from typer.testing import CliRunner

    from hexpipe.cli import app

    return CliRunner().invoke(app, list(args))


def assert_one_line_error(result, needle):
    assert result.exit_code == 2, result.output
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:") and needle in lines[0], lines


@pytest.mark.parametrize("sweep, needle", BAD)
def test_bad_sweep_file_one_line_nothing_written(tmp_path, sweep, needle):
    config = write_sweep(tmp_path / "sweep.yaml", **sweep)
    out = tmp_path / "sweep"
    assert_one_line_error(run_cli("sweep", "--config", str(config), "--out", str(out)), needle)
    assert not out.exists()


@pytest.mark.parametrize("address, needle", [
    (f"127.0.0.1:{free_port()}", "cannot reach a Ray cluster at 127.0.0.1:"),
    ("nohost", "is not valid; use auto or HOST:PORT"),
])
def test_bad_address_one_line_nothing_written(tmp_path, address, needle):
    config = write_sweep(tmp_path / "sweep.yaml", base=TINY, grid={"seed": [0]})
    out = tmp_path / "sweep"
    result = run_cli("sweep", "--config", str(config), "--out", str(out), "--address", address)
    assert_one_line_error(result, needle)
    assert not out.exists()


@pytest.mark.slow
def test_address_that_is_not_ray_one_line_nothing_written(tmp_path):
    config = write_sweep(tmp_path / "sweep.yaml", base=TINY, grid={"seed": [0]})
    out = tmp_path / "sweep"
    with socket.socket() as server:  # listens, accepts, but speaks no Ray
        server.bind(("127.0.0.1", 0))
        server.listen(8)
        address = f"127.0.0.1:{server.getsockname()[1]}"
        start = time.time()
        result = run_cli("sweep", "--config", str(config), "--out", str(out), "--address",
                         address)
    assert_one_line_error(result, "answers but not as a healthy Ray cluster")
    assert time.time() - start < 60 and not out.exists()


def test_address_auto_without_a_live_cluster_one_line(tmp_path):
    config = write_sweep(tmp_path / "sweep.yaml", base=TINY, grid={"seed": [0]})
    out = tmp_path / "sweep"
    args = ("sweep", "--config", str(config), "--out", str(out), "--address", "auto")
    from typer.testing import CliRunner

    from hexpipe.cli import app

    empty = tmp_path / "raytmp"
    empty.mkdir()
    result = CliRunner().invoke(app, list(args), env={"RAY_ADDRESS": "", "RAY_TMPDIR": str(empty)})
    assert_one_line_error(result, "--address auto found no Ray cluster")
    (empty / "ray").mkdir()  # a stale record of a cluster that is gone
    (empty / "ray" / "ray_current_cluster").write_text(f"127.0.0.1:{free_port()}")
    result = CliRunner().invoke(app, list(args), env={"RAY_ADDRESS": "", "RAY_TMPDIR": str(empty)})
    assert_one_line_error(result, "cannot reach a Ray cluster at 127.0.0.1:")
    assert not out.exists()


def test_out_dir_states(tmp_path):
    config = write_sweep(tmp_path / "sweep.yaml", base=TINY, grid={"seed": [0]})
    out = tmp_path / "sweep"
    assert_one_line_error(run_cli("sweep", "--config", str(config), "--out", str(out),
                                  "--resume"), "holds no sweep to resume")
    assert not out.exists()
    out.mkdir()
    (out / "notes.txt").write_text("keep me")
    assert_one_line_error(run_cli("sweep", "--config", str(config), "--out", str(out)),
                          "is not empty; use --resume")
    assert [p.name for p in out.iterdir()] == ["notes.txt"]


# ---- cluster: a head and a worker raylet on 127.0.0.1 ------------------------------------------
def _ray_start(*args) -> subprocess.Popen:
    # --block keeps `ray start` in the foreground; its own session (process group) holds every
    # Ray process it starts, so teardown ends exactly those by their group id.
    ray_bin = str(Path(sys.executable).with_name("ray"))
    return subprocess.Popen([ray_bin, "start", "--node-ip-address", "127.0.0.1",
                             "--num-cpus", "1", "--block", *args],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)


def _stop(procs: list[subprocess.Popen]) -> None:
    for proc in procs:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGTERM)
    time.sleep(2)
    for proc in procs:
        try:
            os.killpg(proc.pid, signal.SIGKILL)  # raylets drain for 30 s on SIGTERM
        except ProcessLookupError:
            pass
        proc.wait(timeout=30)


def _wait_for_nodes(address: str, n: int, timeout_s: float = 120) -> None:
    code = ("import ray, sys; ray.init(address=sys.argv[1], log_to_driver=False); "
            "print(sum(n['Alive'] for n in ray.nodes()))")
    deadline = time.time() + timeout_s
    while time.time() < deadline:
        r = subprocess.run([sys.executable, "-c", code, address], capture_output=True, text=True)
        if r.returncode == 0 and r.stdout.strip().splitlines()[-1] == str(n):
            return
        time.sleep(2)
    raise AssertionError(f"the Ray cluster at {address} never had {n} nodes")


@pytest.mark.slow
def test_sweep_on_head_and_worker_on_loopback(tmp_path):
    port = free_port()
    address = f"127.0.0.1:{port}"
    procs = [_ray_start("--head", "--port", str(port), "--include-dashboard=false",
                        "--ray-client-server-port", str(free_port()))]
    try:
        time.sleep(5)
        procs.append(_ray_start("--address", address))
        _wait_for_nodes(address, 2)
        base = {**TINY, "terrain": "flat", "steps": 200}
        config = write_sweep(tmp_path / "sweep.yaml", base=base, grid={"seed": [0, 1]})
        out = tmp_path / "sweep"
        r = hexpipe("sweep", "--config", str(config), "--out", str(out), "--address", address,
                    "--no-progress", timeout=300)
        assert r.returncode == 0, r.stderr
        rows = read_rows(out / "results.csv")
        assert sorted(r["seed"] for r in rows) == ["0", "1"]
        nodes = set()
        for row in rows:
            check_run_dir(Path(row["run_dir"]), "flat", int(row["seed"]), 200)
            nodes |= {t["node_id"] for t in read_rows(Path(row["run_dir"]) / "sweep_trial.csv")}
        assert len(nodes) == 2, "both raylets (head and worker) should have run a trial"
    finally:
        _stop(procs)


# ---- a killed sweep resumes and finishes only the missing trials --------------------------------
@pytest.mark.slow
def test_killed_sweep_resumes_only_missing_trials(tmp_path):
    base = {**TINY, "terrain": "flat", "steps": 400}
    config = write_sweep(tmp_path / "sweep.yaml", base=base, grid={"seed": [0, 1, 2]},
                         max_concurrent=1)
    out = tmp_path / "sweep"
    proc = subprocess.Popen([sys.executable, "-m", "hexpipe.cli", "sweep", "--config",
                             str(config), "--out", str(out), "--no-progress"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    try:
        deadline = time.time() + 240
        while time.time() < deadline and proc.poll() is None:
            done = list((out / "runs").glob("*/summary.json"))
            if done:
                break
            time.sleep(0.2)
        assert done, "no trial finished before the deadline"
        # Give the next trial time to write a checkpoint, then kill the whole sweep hard.
        while time.time() < deadline and len(list((out / "runs").glob("*/checkpoint/state.json"))) < 2:
            time.sleep(0.2)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    finished = {p.parent.name: p.parent for p in (out / "runs").glob("*/summary.json")}
    assert 1 <= len(finished) < 3
    stamps = {name: (d / "model.zip").stat().st_mtime_ns for name, d in finished.items()}
    partial = [d for d in (out / "runs").iterdir() if d.name not in finished]
    assert partial, "the kill should have caught a trial between checkpoint and finish"

    r = hexpipe("sweep", "--config", str(config), "--out", str(out), "--resume",
                "--no-progress", timeout=300)
    assert r.returncode == 0, r.stderr
    rows = read_rows(out / "results.csv")
    assert sorted(r["seed"] for r in rows) == ["0", "1", "2"]
    assert all(r["status"] == "TERMINATED" for r in rows)
    for row in rows:
        check_run_dir(Path(row["run_dir"]), "flat", int(row["seed"]), 400)
    for name, d in finished.items():  # finished trials were not trained again
        assert (d / "model.zip").stat().st_mtime_ns == stamps[name]
        assert len(read_rows(d / "sweep_trial.csv")) <= 2
    for d in partial:  # the interrupted trial continued from its checkpoint
        starts = read_rows(d / "sweep_trial.csv")
        assert len(starts) == 2
        steps = [int(r["env_steps"]) for r in read_rows(d / "evaluations.csv")]
        assert sorted(set(steps)) == [100, 200, 300, 400] and steps[-1] == 400


@pytest.mark.parametrize("path", sorted(Path(__file__).parents[1].glob("configs/sweep_*.yaml")))
def test_shipped_sweep_files_are_valid(path):
    from hexpipe.config import load_yaml
    from hexpipe.sweep.spec import load_sweep

    assert load_sweep(load_yaml(path), str(path)).n_trials >= 2


@pytest.mark.slow
def test_grid_x_optuna_with_asha_end_to_end(tmp_path):
    base = {**TINY, "terrain": "flat"}
    config = write_sweep(tmp_path / "sweep.yaml", base=base, grid={"seed": [0, 1]},
                         num_samples=2, scheduler="asha",
                         search={"sac.learning_rate": {"loguniform": [1e-4, 1e-3]}})
    out = tmp_path / "sweep"
    r = hexpipe("sweep", "--config", str(config), "--out", str(out), "--no-progress",
                timeout=300)
    assert r.returncode == 0, r.stderr
    rows = read_rows(out / "results.csv")
    assert len(rows) == 4
    by_lr: dict[str, list[str]] = {}
    for row in rows:
        by_lr.setdefault(row["sac.learning_rate"], []).append(row["seed"])
        assert row["status"] in ("TERMINATED", "STOPPED")
        done = int(row["env_steps"])
        assert (row["status"] == "TERMINATED") == (done == 300) and done >= 100
    assert sorted(sorted(s) for s in by_lr.values()) == [["0", "1"], ["0", "1"]]


@pytest.mark.slow
def test_ctrl_c_then_resume_keeps_the_optuna_search(tmp_path):
    base = {**TINY, "terrain": "flat"}
    config = write_sweep(tmp_path / "sweep.yaml", base=base, grid={"seed": [0, 1]},
                         num_samples=2, max_concurrent=1,
                         search={"sac.learning_rate": {"loguniform": [1e-4, 1e-3]}})
    out = tmp_path / "sweep"
    proc = subprocess.Popen([sys.executable, "-m", "hexpipe.cli", "sweep", "--config",
                             str(config), "--out", str(out), "--no-progress"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 240
    while time.time() < deadline and proc.poll() is None \
            and not list((out / "runs").glob("*/summary.json")):
        time.sleep(0.2)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 1 and "--resume" in err.strip().splitlines()[-1]
    first = read_rows(out / "results.csv")
    assert 1 <= sum(r["status"] == "TERMINATED" for r in first) < 4

    r = hexpipe("sweep", "--config", str(config), "--out", str(out), "--resume",
                "--no-progress", timeout=300)
    assert r.returncode == 0, r.stderr
    rows = read_rows(out / "results.csv")
    assert len(rows) == 4 and all(r["status"] == "TERMINATED" for r in rows)
    seeds_per_lr: dict[str, list[str]] = {}
    for row in rows:
        seeds_per_lr.setdefault(row["sac.learning_rate"], []).append(row["seed"])
    assert sorted(sorted(s) for s in seeds_per_lr.values()) == [["0", "1"], ["0", "1"]]
    for row in first:  # trials finished before Ctrl-C kept their values and results
        [again] = [r for r in rows if r["trial_id"] == row["trial_id"]]
        if row["status"] == "TERMINATED":
            assert again["best_eval_reward"] == row["best_eval_reward"]


class _RayThatTimesOut:
    """Stands in for `ray` where the real failure cannot be produced on demand: Ray's node
    registration timeout (a fixed 30 s, hit on an overloaded machine) raises a bare Exception."""

    def __init__(self, failures: int):
        self.failures, self.inits, self.shutdowns = failures, 0, 0

    def init(self, **kwargs):
        self.inits += 1
        if self.inits <= self.failures:
            raise Exception("The current node timed out during startup. This could happen "
                            "because some of the raylet failed to startup or the GCS has "
                            "become overloaded.")

    def shutdown(self):
        self.shutdowns += 1


def test_local_ray_start_timeout_retries_once_then_fails_in_one_line():
    from hexpipe.errors import HexpipeError
    from hexpipe.sweep.tune_run import _start_local

    flaky = _RayThatTimesOut(failures=1)
    _start_local(flaky, {})
    assert (flaky.inits, flaky.shutdowns) == (2, 1)
    dead = _RayThatTimesOut(failures=5)
    with pytest.raises(HexpipeError) as err:
        _start_local(dead, {})
    msg = str(err.value)
    assert "\n" not in msg and "timed out during startup" in msg and "--address" in msg
    assert dead.inits == 2
