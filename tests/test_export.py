"""hexpipe export: real tiny SB3 policies -> ONNX, parity, metadata, TensorRT bundle, errors."""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import yaml
from gymnasium import spaces

from hexpipe.control.action_mapping import ActionMapping
from hexpipe.control.observation import layout_table
from hexpipe.errors import HexpipeError

REPO = Path(__file__).resolve().parents[1]
METADATA_KEYS = ("hexpipe.version", "hexpipe.source_sha256", "hexpipe.policy_spec",
                 "hexpipe.config")
CONFIG = {
    "env": {"terrain": "rocky",
            "control": {"sim_dt_s": 0.002, "cpg_dt_s": 0.005, "policy_dt_s": 0.02},
            "action_mapping": {**ActionMapping(rate_span=0.3).to_dict(), "rate_span": 0.3},
            "cpg": {"gait": "tripod", "rate_cpm": 72.0, "params": {"sigma": 10.0},
                    "mapping": {"hip_amp_rad": 0.25}}},
    "train": {"algo": "sac", "steps": 300, "seed": 0},
}


class ToyHexEnv(gym.Env):
    """Box(46) -> Box(2) with a learnable target: the action should be tanh(obs[:2])."""

    def __init__(self, obs_size: int = 46) -> None:
        self.observation_space = spaces.Box(-np.inf, np.inf, (obs_size,), np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        self._t = 0

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self._t = 0
        self._s = self.np_random.normal(size=self.observation_space.shape).astype(np.float32)
        return self._s, {}

    def step(self, action):
        self._t += 1
        reward = -float(np.sum((np.asarray(action) - np.tanh(self._s[:2])) ** 2))
        self._s = (0.9 * self._s + 0.3 * self.np_random.normal(size=self._s.shape)).astype(
            np.float32)
        return self._s, reward, False, self._t >= 50, {}


def _save_model_dir(model, folder: Path, config: dict | None = CONFIG) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    model.save(folder / "policy.zip")
    if config is not None:
        (folder / "config.yaml").write_text(yaml.safe_dump(config))
    return folder


def _train_sac(net: list[int], steps: int, env=None, seed: int = 0):
    import torch
    from stable_baselines3 import SAC

    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # tiny nets: one thread is faster on a shared 2-core machine
    try:
        model = SAC("MlpPolicy", env or ToyHexEnv(), policy_kwargs={"net_arch": net},
                    learning_starts=100, batch_size=64, buffer_size=2000, seed=seed,
                    device="cpu")
        model.learn(steps)
    finally:
        torch.set_num_threads(threads)
    return model


@pytest.fixture(scope="module")
def rollout_npy(tmp_path_factory) -> Path:
    """Observations recorded from ToyHexEnv rollouts, (1000, 46)."""
    env = ToyHexEnv()
    obs, _ = env.reset(seed=1)
    rows = []
    rng = np.random.default_rng(1)
    for _ in range(1000):
        rows.append(obs)
        obs, _, _, trunc, _ = env.step(rng.uniform(-1, 1, 2))
        if trunc:
            obs, _ = env.reset()
    path = tmp_path_factory.mktemp("rollout") / "toy_rollout_obs.npy"
    np.save(path, np.stack(rows))
    return path


@pytest.fixture(scope="module")
def small_sac_dir(tmp_path_factory) -> Path:
    return _save_model_dir(_train_sac([8, 8], 300), tmp_path_factory.mktemp("small") / "rocky")


@pytest.fixture(scope="module")
def big_sac_dir(tmp_path_factory) -> Path:
    return _save_model_dir(_train_sac([256, 256], 200), tmp_path_factory.mktemp("big") / "big")


@pytest.fixture(scope="module")
def exported_small(small_sac_dir, rollout_npy, tmp_path_factory) -> tuple[Path, dict]:
    from hexpipe.export.onnx_export import export_onnx

    out = tmp_path_factory.mktemp("out") / "policy.onnx"
    return out, export_onnx(small_sac_dir, out, rollout_obs=rollout_npy)


def test_big_sac_parity_opset_static_shapes(big_sac_dir, rollout_npy, tmp_path):
    import onnx

    from hexpipe.export.onnx_export import export_onnx

    out = tmp_path / "policy.onnx"
    report = export_onnx(big_sac_dir, out, rollout_obs=rollout_npy)
    parity = report["parity"]
    assert parity["ok"] and parity["max_abs_diff"] <= 1e-5
    assert parity["sources"]["random"]["n"] >= 1000 and parity["sources"]["npy"]["n"] >= 1000
    assert parity["rollout_source"] == "npy"
    # the graph module itself reproduces SB3's predict (tanh of the mean, unscaled)
    assert all(s["graph_module_vs_sb3"] <= 1e-6 for s in parity["sources"].values())
    # the policy is not constant: parity on a constant would prove nothing
    lo, hi = parity["sources"]["random"]["action_range"]
    assert hi - lo > 1e-3
    model = onnx.load(str(out))
    assert {o.domain or "ai.onnx": o.version for o in model.opset_import}["ai.onnx"] == 13
    dims = {v.name: [d.dim_value for d in v.type.tensor_type.shape.dim]
            for v in list(model.graph.input) + list(model.graph.output)}
    assert dims == {"obs": [1, 46], "action": [1, 2]}
    assert all(not d.dim_param for v in model.graph.input for d in v.type.tensor_type.shape.dim)
    # ... and for hexpipe's Box(-1, 1) the graph ends in tanh: no identity unscale ops
    assert model.graph.node[-1].op_type == "Tanh" and "Mul" not in report["graph"]["ops"]
    saved = json.loads((tmp_path / "policy.onnx.json").read_text())
    assert saved["parity"]["max_abs_diff"] == parity["max_abs_diff"]
    assert saved["metadata"]["hexpipe.config"] == CONFIG


def test_metadata_present_and_decoded(exported_small, small_sac_dir):
    import onnx

    from hexpipe.runtime.policy import OnnxPolicy

    out, report = exported_small
    props = {p.key: p.value for p in onnx.load(str(out)).metadata_props}
    for key in METADATA_KEYS:
        assert key in props
        json.loads(props[key])  # every value is a JSON string
    policy = OnnxPolicy(out)
    meta = policy.metadata
    sha = hashlib.sha256((small_sac_dir / "policy.zip").read_bytes()).hexdigest()
    assert meta["hexpipe.source_sha256"] == sha == report["source_sha256"]
    spec = meta["hexpipe.policy_spec"]
    assert spec["observation_layout"] == layout_table()
    assert spec["obs_size"] == 46 == policy.obs_size
    assert spec["action_size"] == 2 == policy.action_size
    assert spec["control"] == CONFIG["env"]["control"] == policy.control
    assert spec["action_mapping"] == {"rate_span": 0.3, "turn_span": 0.4, "filter_alpha": 1.0,
                                      "heading_gain": 0.0, "start_gate_radius": 0.0}
    assert spec["cpg"] == CONFIG["env"]["cpg"]
    assert policy.spec.nominal_rate_cpm == 72.0
    assert meta["hexpipe.config"] == CONFIG
    assert meta["hexpipe.version"] == report["hexpipe_version"]
    assert report["defaults_used"] == []


def test_defaults_when_config_missing(small_sac_dir, rollout_npy, tmp_path):
    from hexpipe.export.onnx_export import export_onnx
    from hexpipe.runtime.policy import OnnxPolicy

    lone_zip = tmp_path / "lone.zip"
    lone_zip.write_bytes((small_sac_dir / "policy.zip").read_bytes())
    report = export_onnx(lone_zip, tmp_path / "lone.onnx", rollout_obs=rollout_npy)
    notes = " ".join(report["defaults_used"])
    assert "no config.yaml" in notes and "policy_dt_s" in notes
    meta = OnnxPolicy(tmp_path / "lone.onnx").metadata
    spec = meta["hexpipe.policy_spec"]
    assert spec["control"] == {"sim_dt_s": 0.002, "cpg_dt_s": 0.005, "policy_dt_s": 0.02}
    assert spec["action_mapping"] == {"rate_span": 0.5, "turn_span": 0.4, "filter_alpha": 1.0,
                                      "heading_gain": 0.0, "start_gate_radius": 0.0}
    assert meta["hexpipe.config"] == {}


def test_training_run_dir_and_resolved_env(small_sac_dir, rollout_npy, tmp_path):
    """A `hexpipe train` run directory: model.zip, flat TrainConfig with resolved_env."""
    from hexpipe.export.onnx_export import export_onnx

    run = tmp_path / "run"
    run.mkdir()
    (run / "model.zip").write_bytes((small_sac_dir / "policy.zip").read_bytes())
    resolved = {"terrain": "flat",
                "control": {"sim_dt_s": 0.001, "cpg_dt_s": 0.005, "policy_dt_s": 0.04},
                "cpg": {"gait": "tripod", "rate_cpm": 50.0, "params": {}, "mapping": {}},
                "action_mapping": {"rate_span": 0.25, "turn_span": 0.1, "filter_alpha": 0.3}}
    config = {"terrain": "flat", "algo": "sac", "env": {"randomization": {"enabled": True}},
              "resolved_env": resolved}
    (run / "config.yaml").write_text(yaml.safe_dump(config))
    report = export_onnx(run, tmp_path / "run.onnx", rollout_obs=rollout_npy)
    meta = report["metadata"]
    assert report["source"].endswith("model.zip") and report["defaults_used"] == []
    spec = meta["hexpipe.policy_spec"]
    assert spec["control"] == resolved["control"]
    assert spec["cpg"] == resolved["cpg"]
    assert spec["action_mapping"] == {"rate_span": 0.25, "turn_span": 0.1, "filter_alpha": 0.3,
                                      "heading_gain": 0.0, "start_gate_radius": 0.0}


def test_ppo_mean_action_clipped(rollout_npy, tmp_path):
    import torch
    from stable_baselines3 import PPO

    from hexpipe.export.onnx_export import export_onnx
    from hexpipe.runtime.policy import OnnxPolicy

    model = PPO("MlpPolicy", ToyHexEnv(), n_steps=64, batch_size=32, n_epochs=2,
                policy_kwargs={"net_arch": [8, 8]}, seed=0, device="cpu")
    model.learn(128)
    with torch.no_grad():  # make the unsquashed Gaussian mean leave [-1, 1] often
        model.policy.action_net.weight.mul_(1000.0)
    folder = _save_model_dir(model, tmp_path / "ppo")
    report = export_onnx(folder, tmp_path / "ppo.onnx", rollout_obs=rollout_npy)
    assert report["algorithm"] == "PPO" and report["parity"]["max_abs_diff"] <= 1e-5
    policy = OnnxPolicy(tmp_path / "ppo.onnx")
    rng = np.random.default_rng(0)
    actions = np.stack([policy(rng.uniform(-5, 5, 46)) for _ in range(200)])
    assert np.all(np.abs(actions) <= 1.0)
    assert np.mean(np.abs(actions) == 1.0) > 0.1  # the clip is really exercised


def test_sac_non_unit_action_bounds_unscaled(rollout_npy, tmp_path):
    from stable_baselines3 import SAC

    from hexpipe.export.onnx_export import export_onnx

    env = ToyHexEnv()
    env.action_space = spaces.Box(np.array([-2.0, 0.0], np.float32),
                                  np.array([2.0, 1.0], np.float32))
    model = SAC("MlpPolicy", env, policy_kwargs={"net_arch": [8, 8]}, seed=0, device="cpu")
    report = export_onnx(_save_model_dir(model, tmp_path / "bounds"), tmp_path / "b.onnx",
                         rollout_obs=rollout_npy)
    assert report["parity"]["max_abs_diff"] <= 1e-5
    from hexpipe.runtime.policy import OnnxPolicy

    policy = OnnxPolicy(tmp_path / "b.onnx")
    a1 = np.array([policy(x)[1] for x in np.load(rollout_npy)[:100]])
    # an untrained actor's tanh output sits near 0; unscaled to [0, 1] it sits near 0.5
    assert np.all((a1 > 0.2) & (a1 < 0.8))
    assert "Mul" in report["graph"]["ops"]  # the unscale is in the graph here ...


def test_vecnormalize_folded_into_graph(rollout_npy, tmp_path):
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from hexpipe.export.onnx_export import export_onnx
    from hexpipe.runtime.policy import OnnxPolicy

    venv = VecNormalize(DummyVecEnv([lambda: ToyHexEnv()]), norm_obs=True, norm_reward=True,
                        clip_obs=3.0)
    model = _train_sac([8, 8], 200, env=venv)
    folder = _save_model_dir(model, tmp_path / "norm")
    venv.save(str(folder / "vecnormalize.pkl"))
    report = export_onnx(folder, tmp_path / "norm.onnx", rollout_obs=rollout_npy)
    assert report["parity"]["ok"] and report["metadata"]["hexpipe.normalization"]["clip_obs"] == 3
    # Without the statistics the same weights act differently: the graph really normalizes.
    (folder / "vecnormalize.pkl").unlink()
    export_onnx(folder, tmp_path / "raw.onnx", rollout_obs=rollout_npy)
    obs = np.load(rollout_npy)[:50] * 4.0 + 2.0
    normed, raw = OnnxPolicy(tmp_path / "norm.onnx"), OnnxPolicy(tmp_path / "raw.onnx")
    diff = max(np.abs(normed(x) - raw(x)).max() for x in obs)
    assert diff > 1e-3


def test_onnx_policy_io_binding_and_validation(exported_small):
    from hexpipe.runtime.policy import OnnxPolicy

    out, _ = exported_small
    bound, plain = OnnxPolicy(out), OnnxPolicy(out, io_binding=False)
    rng = np.random.default_rng(3)
    outs = []
    for _ in range(20):
        obs = rng.normal(size=46)
        a = bound(obs)
        assert a.dtype == np.float32 and a.shape == (2,)
        np.testing.assert_array_equal(a, plain(obs.astype(np.float32)))
        outs.append(a)
    assert not np.allclose(outs[0], outs[1])  # a stale binding would repeat one output
    assert outs[0] is not outs[1]
    assert np.array_equal(bound(np.zeros((1, 46))), plain(np.zeros(46)))
    for bad in (np.zeros(45), np.zeros(47), np.zeros((2, 46))):
        with pytest.raises(HexpipeError, match="takes \\(46,\\)"):
            bound(bad)
    with pytest.raises(HexpipeError, match="NaN"):
        bound(np.full(46, np.nan))


def test_onnx_policy_engine_errors(exported_small, tmp_path):
    from hexpipe.runtime.policy import OnnxPolicy

    out, _ = exported_small
    with pytest.raises(HexpipeError, match="does not exist"):
        OnnxPolicy(out, engine=tmp_path / "missing.engine")
    with pytest.raises(HexpipeError, match="does not exist"):
        OnnxPolicy(tmp_path / "policy.engine")  # no policy.onnx beside it
    fake = tmp_path / "fake.engine"
    fake.write_bytes(b"not an engine")
    try:
        import tensorrt  # noqa: F401
    except ImportError:
        with pytest.raises(HexpipeError, match="tensorrt is not importable"):
            OnnxPolicy(out, engine=fake)
    not_onnx = tmp_path / "bad.onnx"
    not_onnx.write_bytes(b"garbage")
    with pytest.raises(HexpipeError, match="not a loadable ONNX model"):
        OnnxPolicy(not_onnx)


def test_parity_failure_writes_nothing(big_sac_dir, rollout_npy, tmp_path):
    from hexpipe.export.onnx_export import export_onnx

    out = tmp_path / "never.onnx"
    with pytest.raises(HexpipeError, match="parity failed"):
        export_onnx(big_sac_dir, out, rollout_obs=rollout_npy, tol=1e-12)
    assert list(tmp_path.iterdir()) == []


def test_rollout_fallbacks(small_sac_dir, tmp_path, monkeypatch):
    from hexpipe.export import observation_sources as src

    monkeypatch.setattr(src, "ENV_ID", "hexpipe/NoSuchEnv-v0")  # as on a machine without it
    kwargs = {"model_dir": tmp_path, "terrain": None, "seed": 0, "rate_cpm": 60.0,
              "policy_dt_s": 0.02}
    rng = np.random.default_rng(0)
    batch, notes = src.rollout_observations(None, 1000, lambda o: np.zeros(2), rng, **kwargs)
    assert batch.kind == "synthetic_gait" and batch.obs.shape == (1000, 46)
    assert any("NoSuchEnv" in n for n in notes)
    recorded = rng.normal(size=(1200, 46)).astype(np.float32)
    np.save(tmp_path / "rollout_obs.npy", recorded)
    batch, _ = src.rollout_observations(None, 1000, lambda o: np.zeros(2), rng, **kwargs)
    assert batch.kind == "npy" and np.array_equal(batch.obs, recorded)
    batch, _ = src.rollout_observations(lambda n, r: r.normal(size=(n, 46)), 1000,
                                        lambda o: np.zeros(2), rng, **kwargs)
    assert batch.kind == "callable" and len(batch.obs) == 1000
    with pytest.raises(HexpipeError, match="expected \\(N, 46\\)"):
        src.rollout_observations(np.zeros((5, 45)), 1000, lambda o: np.zeros(2), rng, **kwargs)


def test_env_rollout_source_when_available(exported_small):
    pytest.importorskip("mujoco")
    from hexpipe.export.observation_sources import env_rollout_observations
    from hexpipe.runtime.policy import OnnxPolicy

    policy = OnnxPolicy(exported_small[0])
    batch, why = env_rollout_observations(40, policy, None, seed=0)
    if batch is None:
        pytest.skip(f"hexpipe env not available here: {why}")
    assert batch.kind == "env" and batch.obs.shape == (40, 46)
    assert np.all(np.isfinite(batch.obs))


def _cli(*args: str, env: dict | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "hexpipe.cli", *args], capture_output=True,
                          text=True, cwd=REPO, env=env, timeout=300, check=False)


def _no_trtexec_env() -> dict:
    env = dict(os.environ)
    env["PATH"] = os.pathsep.join([str(Path(sys.executable).parent), "/usr/bin", "/bin"])
    return env


def test_tensorrt_bundle_without_trtexec(small_sac_dir, rollout_npy, tmp_path):
    from hexpipe.export.tensorrt import find_trtexec

    if find_trtexec():
        pytest.skip("trtexec is installed: the engine path runs instead of the bundle")
    out = tmp_path / "policy.onnx"
    result = _invoke("export", str(small_sac_dir), "--format", "tensorrt", "--fp16", "--out",
                     str(out), "--rollout-obs", str(rollout_npy))
    assert result.exit_code == 0, result.stderr
    assert "trtexec not found" in result.stdout and "build_engine.sh" in result.stdout
    bundle = tmp_path / "policy_tensorrt"
    for name in ("policy.onnx", "build_engine.sh", "verify_engine.py", "parity_inputs.npy",
                 "parity_outputs.npy", "README.txt"):
        assert (bundle / name).is_file(), name
    inputs, outputs = np.load(bundle / "parity_inputs.npy"), np.load(bundle / "parity_outputs.npy")
    assert inputs.shape == (2000, 46) and outputs.shape == (2000, 2)
    first = np.fromfile(bundle / "trtexec_inputs" / "obs_000.bin", dtype="<f4")
    np.testing.assert_array_equal(first, inputs[0])
    report = json.loads(out.with_name("policy.onnx.json").read_text())
    assert report["tensorrt"]["fp16"] is True and report["tensorrt"]["engine"] is None
    assert "FP16=\"${FP16:-1}\"" in (bundle / "build_engine.sh").read_text()
    # The verifier checks the bundle's own reference with onnxruntime ...
    ok = subprocess.run([sys.executable, "verify_engine.py", "--backend", "onnxruntime"],
                        cwd=bundle, capture_output=True, text=True, check=False)
    assert ok.returncode == 0 and json.loads(ok.stdout)["max_abs_diff"] <= 1e-5
    # ... and fails on a reference that is off by more than the tolerance.
    np.save(bundle / "bad.npy", outputs + 0.1)
    bad = subprocess.run([sys.executable, "verify_engine.py", "--backend", "onnxruntime",
                          "--reference", "bad.npy"], cwd=bundle, capture_output=True, text=True,
                         check=False)
    assert bad.returncode == 1 and json.loads(bad.stdout)["ok"] is False
    # With no TensorRT at all, the auto backend says so (exit 2) instead of passing.
    none = subprocess.run([sys.executable, "verify_engine.py"], cwd=bundle, capture_output=True,
                          text=True, env=_no_trtexec_env(), check=False)
    assert none.returncode == 2
    build = subprocess.run(["bash", "build_engine.sh"], cwd=bundle, capture_output=True,
                           text=True, env=_no_trtexec_env(), check=False)
    assert build.returncode == 2 and "trtexec not found" in build.stderr


def _invoke(*args: str):
    """The real CLI in-process (typer's runner keeps stderr apart; no torch re-import)."""
    from typer.testing import CliRunner

    from hexpipe.cli import app

    return CliRunner().invoke(app, list(args))


def _assert_one_line_error(result, needle: str) -> None:
    assert result.exit_code not in (0, None)
    assert result.exception is None or isinstance(result.exception, SystemExit), result.exception
    lines = [ln for ln in result.stderr.strip().splitlines() if ln.strip()]
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("error:") and needle in lines[0], lines[0]
    assert "Traceback" not in result.stderr + result.stdout


def test_cli_bad_inputs_one_line(small_sac_dir, tmp_path):
    from stable_baselines3 import SAC

    corrupt = tmp_path / "corrupt.zip"
    data = (small_sac_dir / "policy.zip").read_bytes()
    corrupt.write_bytes(data[: len(data) // 2])
    _assert_one_line_error(_invoke("export", str(corrupt)), "not a zip")
    not_sb3 = tmp_path / "notes.zip"
    with zipfile.ZipFile(not_sb3, "w") as archive:
        archive.writestr("readme.txt", "hello")
    _assert_one_line_error(_invoke("export", str(not_sb3)), "not a Stable-Baselines3 model")
    _assert_one_line_error(_invoke("export", str(tmp_path / "missing.zip")), "does not exist")
    (tmp_path / "empty_dir").mkdir()
    _assert_one_line_error(_invoke("export", str(tmp_path / "empty_dir")), "has no policy.zip")
    wrong = tmp_path / "wrong"
    _save_model_dir(SAC("MlpPolicy", ToyHexEnv(obs_size=10), policy_kwargs={"net_arch": [8]},
                        device="cpu"), wrong)
    _assert_one_line_error(_invoke("export", str(wrong)), "Box(46,)")
    _assert_one_line_error(_invoke("export", str(small_sac_dir), "--fp16"), "--format tensorrt")
    _assert_one_line_error(_invoke("export", str(small_sac_dir), "--out", str(tmp_path / "x.pt")),
                           "must end in .onnx")
    assert not list(tmp_path.glob("*.onnx")) and not (wrong / "policy.onnx").exists()


def test_cli_export_prints_parity(small_sac_dir, rollout_npy, tmp_path):
    out = tmp_path / "cli.onnx"
    proc = _cli("export", str(small_sac_dir), "--out", str(out), "--rollout-obs",
                str(rollout_npy), env={**os.environ, "COLUMNS": "200"})
    assert proc.returncode == 0, proc.stderr
    assert "parity OK" in proc.stdout and "rollout source: npy" in proc.stdout
    assert out.is_file() and out.with_name("cli.onnx.json").is_file()


def test_runtime_policy_imports_no_torch(exported_small):
    code = (
        "import sys, numpy as np\n"
        "from hexpipe.runtime.policy import OnnxPolicy\n"
        f"p = OnnxPolicy({str(exported_small[0])!r})\n"
        "a = p(np.zeros(46, dtype=np.float32))\n"
        "assert a.shape == (2,)\n"
        "heavy = sorted(m for m in sys.modules\n"
        "               if m.split('.')[0] in ('torch', 'stable_baselines3', 'mujoco'))\n"
        "print('HEAVY', heavy)\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=REPO, check=False, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "HEAVY []" in proc.stdout, proc.stdout


@pytest.mark.parametrize("terrain", ["low-grass", "rocky", "tall-grass"])
def test_shipped_models_carry_the_policy_contract(terrain):
    """models/* (retrained under the robot's sensing) carry their PolicySpec: no conversion."""
    from hexpipe.control.policy_spec import SPEC_KEY
    from hexpipe.runtime.policy import OnnxPolicy

    policy = OnnxPolicy(REPO / "models" / terrain / "policy.onnx")
    assert SPEC_KEY in policy.metadata
    spec = policy.spec
    assert spec.control.policy_dt_s == 0.02 and spec.control.cpg_dt_s == 0.005
    assert spec.sensors.bus == "lx115200" and spec.sensors.lin_vel_source == "estimated"
    assert spec.sensors.preset == "train"
    # the gait rate it trained at (low grass: the 52-cycle gait; the others the nominal 60)
    import yaml

    trained = yaml.safe_load((REPO / "models" / terrain / "config.yaml").read_text())
    assert spec.nominal_rate_cpm == trained["resolved_env"]["cpg"]["rate_cpm"]
    assert spec.nominal_rate_cpm == {"low-grass": 52.0}.get(terrain, 60.0)
    assert policy(np.zeros(46, np.float32)).shape == (2,)
