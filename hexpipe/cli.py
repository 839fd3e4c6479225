"""hexpipe command line: one command per pipeline stage.

Rules: parse and validate arguments, call `hexpipe.stages.<x>.run(...)`, turn user errors into a
one-line message and a non-zero exit. Heavy imports (torch, mujoco, SB3) stay inside commands so
`hexpipe --help` is fast. Each area keeps its commands inside its own section below.
"""

from __future__ import annotations

import functools
import math
import sys
from pathlib import Path

import typer

from hexpipe import jsonio
from hexpipe.errors import HexpipeError

app = typer.Typer(add_completion=False, no_args_is_help=True,
                  help="Sim-to-real pipeline for a blind hexapod (CPG + SAC, MuJoCo, ONNX).")


@app.callback()
def _root() -> None:
    """Sim-to-real pipeline for a blind hexapod (CPG + SAC, MuJoCo, ONNX)."""


def fail(message: str, code: int = 2) -> None:
    """Print a one-line error to stderr and exit non-zero (no traceback)."""
    typer.secho(f"error: {message}", fg=typer.colors.RED, err=True)
    raise typer.Exit(code)


def user_errors(func):
    """Decorator: HexpipeError (and bad-file errors) become one-line errors; signals and the
    wall-clock guard of `hexpipe.guards` apply while the command runs (exit codes: README)."""

    @functools.wraps(func)
    def wrapper(*args, **kwargs):
        from hexpipe import guards

        try:
            with guards.command_guard():
                return func(*args, **kwargs)
        except HexpipeError as exc:
            fail(str(exc), getattr(exc, "exit_code", 2))
        except guards.Interrupted as exc:
            typer.secho(f"interrupted ({exc.args[0]})", err=True)
            raise typer.Exit(exc.exit_code) from None
        except ImportError as exc:  # an optional extra is not installed (hexpipe.extras)
            from hexpipe.extras import from_import_error

            missing = from_import_error(exc)
            if missing is None:
                raise
            fail(str(missing))
        except KeyboardInterrupt:
            typer.secho("interrupted", err=True)
            raise typer.Exit(130) from None
        except MemoryError:
            fail("out of memory; ask for a smaller run (see the option ranges in the README)")
        except OSError as exc:  # the environment, not a bug: a path that cannot be written, ...
            where = f"'{exc.filename}': " if exc.filename else ""
            fail(f"{where}{exc.strerror or exc}; check the path and its permissions")

    return wrapper


# ---- section: robot + terrain (issue 2) -------------------------------------------------------
robot_app = typer.Typer(no_args_is_help=False, invoke_without_command=True,
                        help="The JetHexa: model files (MJCF, URDF), numbers, bring-up.")
app.add_typer(robot_app, name="robot")


@robot_app.callback()
@user_errors
def robot_cmd(
    ctx: typer.Context,
    out: Path | None = typer.Option(None, "--out", help="Write the JetHexa MJCF here."),
    scene: bool = typer.Option(False, "--scene", help="Also write a flat scene.xml beside it."),
    info: bool = typer.Option(False, "--info", help="Print mass, size, ranges, servo limits."),
    urdf: Path | None = typer.Option(None, "--urdf", help="Write the JetHexa URDF here (same "
                                     "spec as the MJCF)."),
    joint_names: str = typer.Option("hexpipe", "--joint-names", help="URDF joint names: "
                                    "hexpipe (LF_hip) or jethexa (coxa_joint_LF)."),
) -> None:
    """The JetHexa: MJCF (--out), URDF (--urdf), key numbers (--info); bring-up commands."""
    if ctx.invoked_subcommand is not None:
        return
    from hexpipe.stages import robot as stage

    if out is None and not info and urdf is None:
        fail("give --out robot.xml to write the model, --urdf robot.urdf, or --info to print "
             "its numbers (bring-up: hexpipe robot scan | check | calibrate)")
    if out is not None:
        for path in stage.write(out, with_scene=scene):
            typer.echo(f"wrote {path}")
    if urdf is not None:
        from hexpipe.robot.urdf import JOINT_NAME_STYLES, robot_urdf

        if joint_names not in JOINT_NAME_STYLES:
            fail(f"--joint-names {joint_names!r}: use one of {', '.join(JOINT_NAME_STYLES)}")
        urdf.write_text(robot_urdf(joint_names=joint_names))
        typer.echo(f"wrote {urdf}")
    if info:
        from rich.console import Console
        from rich.table import Table

        table = Table(title="JetHexa (hexpipe.robot.spec)")
        table.add_column("quantity")
        table.add_column("value")
        for key, value in stage.info_rows():
            table.add_row(key, value)
        Console().print(table)

# -- terrain: build-terrain (owner: hexpipe/terrain) --
@app.command("build-terrain")
@user_errors
def build_terrain_cmd(
    name: str = typer.Argument(..., help="flat, low-grass, rocky, tall-grass (or terrain1..3), "
                               "or course (segments of them along x)."),
    seed: int = typer.Option(0, "--seed", help="Random seed; same seed -> identical files."),
    size: str | None = typer.Option(None, "--size", help="LENGTHxWIDTH in metres (+X forward x "
                                    "Y; default 10x5; not for a course)."),
    difficulty: float = typer.Option(1.0, "--difficulty",
                                     help="Scales roughness and drag (0 = flat, 1 = default)."),
    out: Path | None = typer.Option(None, "--out",
                                       help="Output directory (default: data/terrains/NAME)."),
    preview: bool = typer.Option(True, "--preview/--no-preview",
                                 help="Write preview.png (MuJoCo render, else a heightmap)."),
    sequence: str | None = typer.Option(None, "--sequence", help="course: terrains in walking "
                                        "order (default low-grass,rocky,tall-grass)."),
    segment_m: float | None = typer.Option(None, "--segment-m", help="course: length of each "
                                           "segment [m] (default 3)."),
    transition_m: float | None = typer.Option(None, "--transition-m", help="course: blend "
                                              "width at each boundary [m] (default 0.5)."),
) -> None:
    """Generate a terrain: scene.xml (robot included), heightfield, terrain.yaml, preview.png."""
    from hexpipe import options
    from hexpipe.stages import build_terrain as stage

    options.check("build-terrain", {"--seed": seed, "--difficulty": difficulty,
                                    "--segment-m": segment_m, "--transition-m": transition_m})
    if stage.is_course_name(name):
        if size is not None:
            fail("--size is not for a course: its length comes from --sequence and --segment-m")
        result = stage.run_course(sequence=sequence, segment_m=segment_m,
                                  transition_m=transition_m, seed=seed, difficulty=difficulty,
                                  out=out, preview=preview)
        typer.echo(f"wrote {result.out_dir}/ ({', '.join(result.files)}) in "
                   f"{result.seconds:.2f} s")
        for seg in result.segments:
            typer.echo(f"  segment {seg['index']}: {seg['label']:<10} x {seg['begin_m']:6.2f} .. "
                       f"{seg['end_m']:6.2f} m  drag {seg['drag_pa_s']:g} Pa*s")
        typer.echo(f"scene: {result.scene}   preview: {result.preview}")
        typer.echo(f"view it: python -m mujoco.viewer --mjcf={result.scene}")
        return
    if sequence is not None or segment_m is not None or transition_m is not None:
        fail("--sequence, --segment-m and --transition-m are for `build-terrain course`")
    result = stage.run(name, seed=seed, size=size or "10x5", difficulty=difficulty, out=out,
                       preview=preview)
    typer.echo(f"wrote {result.out_dir}/ ({', '.join(result.files)}) in {result.seconds:.2f} s")
    typer.echo(f"scene: {result.scene}   preview: {result.preview}")
    typer.echo(f"view it: python -m mujoco.viewer --mjcf={result.scene}")

# ---- end section: robot + terrain ------------------------------------------------------------

# ---- section: cpg (issue 3) ------------------------------------------------------------------
@app.command("cpg")
@user_errors
def cpg_cmd(
    gait: str = typer.Option("tripod", "--gait", help="tripod, tetrapod, ripple or wave."),
    seconds: float = typer.Option(10.0, "--seconds", help="Length of the run [s]."),
    out: Path = typer.Option(Path("cpg.csv"), "--out",
                             help="CSV of joint references (t + 18 joints, rad); a .json "
                                  "with the parameters and the measured gait lands beside."),
    plot: Path | None = typer.Option(None, "--plot", help="PNG like the paper's Figure 3."),
    to: str | None = typer.Option(None, "--to", help="Gait to switch to (eqs. 6-7)."),
    at: float | None = typer.Option(None, "--at", help="Switch time [s] (default: half way)."),
    rate: float | None = typer.Option(None, "--rate",
                                         help="Gait rate N [cycles/min] (default: the gait's)."),
    cpg_dt: float | None = typer.Option(None, "--cpg-dt", help="CPG step [s] (0.005)."),
    sigma: float | None = typer.Option(None, "--sigma", help="Limit-cycle convergence rate."),
    coupling: float | None = typer.Option(None, "--lambda", help="Hip coupling gain [1/s]."),
    kappa: float | None = typer.Option(None, "--kappa", help="Transition rate [1/s]."),
    freq_form: str | None = typer.Option(None, "--freq-form",
                                            help="switch (eq. 5) or sigmoid (eq. 2)."),
    seed: int | None = typer.Option(None, "--seed",
                                       help="Start from random oscillator states (this seed)."),
) -> None:
    """Run the CPG open loop: joint references to CSV, parameters + measured gait to JSON."""
    from hexpipe import guards, options
    from hexpipe.cpg.network import DEFAULT_CPG_DT_S, CPGParams
    from hexpipe.stages import cpg_trace as stage

    options.check("cpg", {"--seconds": seconds, "--at": at, "--rate": rate, "--cpg-dt": cpg_dt,
                          "--sigma": sigma, "--lambda": coupling, "--kappa": kappa,
                          "--seed": seed})
    dt = DEFAULT_CPG_DT_S if cpg_dt is None else cpg_dt
    if seconds / dt > options.MAX_CPG_STEPS:
        fail(f"--seconds {seconds:g} at --cpg-dt {dt:g} is {seconds / dt:.0f} steps; at most "
             f"{options.MAX_CPG_STEPS} (shorten the run or raise --cpg-dt)")
    if at is not None and at > seconds:
        fail(f"--at {at:g} lies after the end of the run (--seconds {seconds:g})")
    guards.set_wall_limit(60 + seconds / dt * 1e-4, f"cpg of {seconds:g} s ran past its limit")

    params = stage.params_with(CPGParams(), sigma=sigma, coupling_lambda=coupling, kappa=kappa,
                               freq_form=freq_form)
    result = stage.run(gait=gait, seconds=seconds, out=out, plot=plot, to=to, at_s=at,
                       rate_cpm=rate, params=params, seed=seed,
                       cpg_dt_s=DEFAULT_CPG_DT_S if cpg_dt is None else cpg_dt)
    for name, m in result["metrics"].items():
        if m.get("ok"):
            typer.echo(f"{name}: period {m['period_s']:.3f} s ({m['period_error_rel']:+.2%}), "
                       f"stance error max {m['stance_error_max']:.3f}, "
                       f"phase error max {m['phase_error_max_rad']:.3f} rad")
            if m.get("transition_remaining", 0.0) > 0.01:
                typer.echo(f"  (measured while the transition ran: {m['transition_remaining']:.0%}"
                           " of it was left; run longer or raise --kappa)")
        else:
            typer.echo(f"{name}: not measured ({m.get('reason')})")
    files = result["files"]
    typer.echo("wrote " + ", ".join(str(p) for p in files.values() if p))
# ---- end section: cpg ------------------------------------------------------------------------

# ---- section: sim env / randomize / eval (issue 3) -------------------------------------------
@app.command("randomize")
@user_errors
def randomize_cmd(
    config: Path | None = typer.Option(None, "--config", help="dr.yaml (randomization)."),
    n: int = typer.Option(32, "--n", help="Number of parameter sets."),
    seed: int = typer.Option(0, "--seed"),
    out: Path = typer.Option(Path("data/randomization"), "--out"),
    force: bool = typer.Option(False, "--force", help="Write into an existing --out folder "
                               "(replaces only set_*.yaml and index.json)."),
) -> None:
    """Sample physical parameter sets (friction, masses, servo gains, latency, noise, ...)."""
    from hexpipe import options
    from hexpipe.stages import randomize as stage

    options.check("randomize", {"--n": n, "--seed": seed})
    path = stage.run(config, n, out, seed, force=force)
    typer.echo(f"wrote {n} parameter sets and index.json to {path}")

@app.command("eval")
@user_errors
def eval_cmd(
    terrain: str = typer.Option(..., "--terrain", help="flat, low-grass, rocky, tall-grass, or "
                                "a course: course[:SEQUENCE[:SEGMENT_M]] or its scene.xml."),
    policy: Path | None = typer.Option(None, "--policy",
                                          help="Model dir, SB3 zip or policy.onnx."),
    open_loop: bool = typer.Option(False, "--open-loop", help="CPG with zero policy action."),
    hold: bool = typer.Option(False, "--hold", help="With --open-loop: behind the --config's "
                              "heading hold (the baseline 'CPG + hold, nothing learned')."),
    episodes: int = typer.Option(5, "--episodes"),
    seed: int = typer.Option(0, "--seed", help="First episode seed (held-out terrain seeds)."),
    episode_s: float | None = typer.Option(None, "--episode-s", help="Episode length [s] "
                                           "(default 20; a course: the time to its finish "
                                           "line at 1.25 x the target speed)."),
    out: Path | None = typer.Option(None, "--out", help="Output dir (metrics.json, PNGs)."),
    params: Path | None = typer.Option(None, "--params", help="Physical parameter set "
                                       "(YAML/JSON, e.g. calibration.yaml); default nominal."),
    sensors: str | None = typer.Option(None, "--sensors", help="Sensor preset: robot (the "
                                       "JetHexa's numbers) or train; default: the policy's own."),
    start: str = typer.Option("walking", "--start", help="walking (CPG on its cycle) or "
                              "standing (standstill, CPG at rest: time to v_tar from rest)."),
    sensing: str | None = typer.Option(None, "--sensing", help="robot (LX bus round-robin, "
                                       "estimated velocity) or ideal (every joint every step, "
                                       "true velocity); preset robot unless --sensors."),
    config: Path | None = typer.Option(None, "--config", help="Training config (a model's "
                                       "config.yaml or a --config file) whose env section to "
                                       "use, e.g. open loop under a policy's reward weights. "
                                       "On a course or with --policies: only its reward and "
                                       "v_tar_mps (one score for every controller)."),
    policies: Path | None = typer.Option(
        None, "--policies", help="Policy switching: folder with <terrain>/policy.onnx per "
                                 "classifier label (e.g. models/); needs --classifier."),
    classifier: Path | None = typer.Option(
        None, "--classifier", help="Terrain classifier (classifier.onnx or its folder) that picks the policy."),
    hysteresis: int | None = typer.Option(
        None, "--hysteresis", min=1, max=500,
        help="Consistent decisions before a switch (default: the classifier's)."),
    oracle: bool = typer.Option(False, "--oracle", help="With --policies: the sim's "
                                "ground-truth terrain picks the policy instead of the "
                                "classifier (an upper bound for switching; the classifier "
                                "file gives the labels)."),
    video: Path | None = typer.Option(None, "--video", help="Render the episode(s) to this "
                                      ".mp4 or .gif (follow camera, 320x240, 25 fps)."),
    video_episodes: int = typer.Option(1, "--video-episodes", help="How many episodes (the "
                                       "first N, one after the other) --video renders."),
) -> None:
    """Evaluate a policy (or the open-loop CPG) with the paper's metrics."""
    from hexpipe import guards, options
    from hexpipe.stages import eval as stage

    if video is not None:  # before mujoco is imported: it picks its GL backend then
        from hexpipe.analysis.video import check_path, prefer_headless_gl

        prefer_headless_gl()
        check_path(video)
        if policies is not None or classifier is not None:
            fail("--video is not supported with policy switching yet; drop --video")

    options.check("eval", {"--episodes": episodes, "--seed": seed, "--episode-s": episode_s,
                           "--hysteresis": hysteresis, "--video-episodes": video_episodes})
    if out is not None:
        from hexpipe.atomic import check_writable_parent

        check_writable_parent(out / "metrics.json", "--out")
    # 60 s to load, then at worst a sixth of real time (measured: ~10x real time on one free
    # core; a 10 x 20 s eval beside three trainings on 2 shared cores ran past 2x real time).
    from hexpipe.stages.eval_course import default_episode_s

    wall_s = episode_s if episode_s is not None else default_episode_s(terrain, 0.1)
    # --video: ~60 ms a frame measured (benchmarks/bench_video.py, load 8); 0.5 s allowed.
    film_s = 0.5 * 25 * video_episodes * wall_s if video is not None else 0.0
    guards.set_wall_limit(60 + 6.0 * episodes * wall_s + film_s,
                          f"eval of {episodes} x {wall_s:g} s episodes ran past its limit")
    if oracle and policies is None:
        fail("--oracle needs --policies DIR and --classifier FILE (policy switching)")
    if policies is not None or classifier is not None:  # policy switching (issue 14b)
        if policies is None or classifier is None or policy is not None or open_loop or hold:
            fail("policy switching needs --policies DIR and --classifier FILE, without "
                 "--policy / --open-loop / --hold")
        from hexpipe.stages import switching_eval

        m = switching_eval.run(terrain, policies, classifier, episodes, seed, out, episode_s,
                               params=params, sensors=sensors, hysteresis=hysteresis,
                               config=config, oracle=oracle)
        c = m["classifier"]
        typer.echo(f"{m['terrain']} ({m['policy']}): reward {m['mean_episode_reward']:.1f}, speed "
                   f"{m['mean_forward_speed']:.3f} m/s, falls {m['falls']}; classifier "
                   f"accuracy {c['accuracy'] * 100:.1f}% (pure windows "
                   f"{c['accuracy_pure'] * 100:.1f}%), {m['n_switches']} switches, boundary "
                   f"delay mean {m['boundary_delay_s']['mean']} s")
        return
    m = stage.run(terrain, policy, open_loop, episodes, seed, out, episode_s, params=params,
                  sensors=sensors, start=start, sensing=sensing, config=config, video=video,
                  video_episodes=video_episodes, hold=hold)
    ttt = m.get("time_to_target_speed_s")
    typer.echo(f"{m['terrain']}: reward {m['mean_episode_reward']:.1f}, speed "
               f"{m['mean_forward_speed']:.3f} m/s, lateral (2 m) "
               f"{m['max_lateral_deviation_m']:.3f} m, falls {m['falls']}, time to v_tar "
               f"({start} start) " + ("never" if ttt is None else f"{ttt:.2f} s"))
    if m.get("selection_overlap_terrain_seeds"):
        from hexpipe.sim.randomization import EVAL_TERRAIN_SEED_BASE

        seeds = m["selection_overlap_terrain_seeds"]
        span = f"{seeds[0]}" if len(seeds) == 1 else f"{seeds[0]}-{seeds[-1]}"
        typer.echo(f"note: terrain seeds {span} ({len(seeds)} of {episodes} "
                   "episodes) also chose this checkpoint in training (its eval_seed_base); "
                   f"--seed {seeds[-1] - EVAL_TERRAIN_SEED_BASE + 1} or above scores it on unseen ground only")
    for seg in m.get("per_segment", []):  # a course
        speed = seg["mean_forward_speed"]
        typer.echo(f"  segment {seg['index']} {seg['label']:<10} reached {seg['reached']}/"
                   f"{seg['episodes']}, speed "
                   + (f"{speed:.3f} m/s" if speed is not None else "-")
                   + f", falls {seg['falls']}")
    if "video" in m:
        v = m["video"]
        typer.echo(f"video: {v['path']} ({v['frames']} frames, {v['size'][0]}x{v['size'][1]} at "
                   f"{v['fps']:g} fps, first {v['episodes']} episode(s), {v['bytes'] / 1e6:.2f} MB)")

# ---- end section: sim env / randomize / eval -------------------------------------------------

# ---- section: train (issue 4) ----------------------------------------------------------------
@app.command("train")
@user_errors
def train_cmd(
    terrain: str | None = typer.Option(None, "--terrain", help="flat, low-grass, rocky, "
                                          "tall-grass (or terrain1..3), or a course: "
                                          "course[:SEQUENCE[:SEGMENT_M]]."),
    steps: int | None = typer.Option(None, "--steps", help="Total env steps."),
    seed: int | None = typer.Option(None, "--seed"),
    algo: str | None = typer.Option(None, "--algo", help="sac (default), ppo or crossq (sb3-contrib)."),
    controller: str | None = typer.Option(None, "--controller",
                                             help="cpg (default) or joints."),
    config: Path | None = typer.Option(None, "--config", help="train.yaml overrides."),
    out: Path | None = typer.Option(None, "--out", help="Run directory."),
    resume: Path | None = typer.Option(None, "--resume", help="Continue this run."),
    progress: bool | None = typer.Option(
        None, "--progress/--no-progress", help="A live progress bar [default: on a terminal; "
        "without one (nohup, CI, a sweep) one plain line per evaluation]."),
    params: Path | None = typer.Option(None, "--params", help="Centre domain randomization on "
                                       "this parameter set (e.g. calibration.yaml)."),
    init_from: Path | None = typer.Option(None, "--init-from", help="Fine-tune: start from this "
                                          "policy (model folder, run folder or SB3 zip)."),
) -> None:
    """Train SAC (or PPO, CrossQ) on the CPG env (or the joint env); checkpoints, evals, best model."""
    from hexpipe import guards, options
    from hexpipe.stages import train as stage

    options.check("train", {"--steps": steps, "--seed": seed})
    guards.set_signal_grace(120.0)  # Ctrl-C saves a checkpoint (model + replay buffer)
    if progress is None:  # rich draws nothing useful into a file: plain lines there instead
        progress = sys.stderr.isatty()
    summary = stage.run(terrain, steps, seed, algo, controller, config, out, resume, progress,
                        params=params, init_from=init_from)
    typer.echo(f"trained {summary['num_timesteps']} steps in {summary['wall_s']:.0f} s -> "
               f"{summary['run_dir']}")

@app.command("plot-training")
@user_errors
def plot_training_cmd(
    runs: list[Path] = typer.Argument(..., help="Run directories (config.yaml inside)."),
    smooth: int = typer.Option(1, "--smooth", help="Moving-average window [points]."),
    source: str = typer.Option("auto", "--source", help="eval, train or auto."),
    out: Path = typer.Option(Path("curves.png"), "--out"),
    force: bool = typer.Option(False, "--force", help="Replace an existing --out PNG / JSON."),
) -> None:
    """Reward against env steps for several runs; mean and band over seeds."""

    from hexpipe import options
    from hexpipe.atomic import atomic_output, check_output, write_text_atomic
    from hexpipe.learn.curves import plot_training

    options.check("plot-training", {"--smooth": smooth, "--source": source})
    check_output(out, force, "--out")
    check_output(out.with_suffix(".json"), force, "--out (its .json)")
    with atomic_output(out) as tmp:
        result = plot_training(runs, tmp.with_suffix(out.suffix or ".png"), smooth, source)
        tmp.with_suffix(out.suffix or ".png").replace(tmp)
    write_text_atomic(out.with_suffix(".json"), jsonio.dumps(result, indent=2))
    for row in result["runs"]:
        typer.echo(f"{row['label']:<12} seed {row['seed']}: best {row['best_reward']:.1f}, "
                   f"steps to threshold {row['steps_to_threshold']}")
    typer.echo(f"wrote {out}")

# ---- end section: train ----------------------------------------------------------------------

# ---- section: export (issue 5) ---------------------------------------------------------------
@app.command("export")
@user_errors
def export_cmd(
    model: Path | None = typer.Argument(None, help="model directory (policy.zip + config.yaml) "
                                        "or an SB3 SAC/PPO .zip"),
    fmt: str = typer.Option("onnx", "--format", help="onnx, or tensorrt (engine where trtexec "
                            "exists, else a build-and-verify bundle for the robot)"),
    out: Path | None = typer.Option(None, "--out", help="output .onnx (default: "
                                    "MODEL/policy.onnx, or the zip's name with .onnx)"),
    fp16: bool = typer.Option(False, "--fp16", help="build the TensorRT engine in FP16"),
    rollout_obs: Path | None = typer.Option(
        None, "--rollout-obs", help="(N, 46) .npy of recorded observations for the parity "
        "check (default: env rollouts, else MODEL/rollout_obs.npy, else synthetic gait states)"),
    terrain: str | None = typer.Option(None, "--terrain", help="terrain of the env rollouts"),
    n_obs: int = typer.Option(1000, "--n-obs", help="observations per parity source (>= 1000)"),
    seed: int = typer.Option(0, "--seed", help="seed of the random parity observations"),
    open_loop: bool = typer.Option(False, "--open-loop", help="no MODEL: the open-loop CPG "
                                   "behind --config's heading hold as a policy file (action "
                                   "0; e.g. a model's tuned_cpg.yaml)"),
    config: Path | None = typer.Option(None, "--config", help="with --open-loop: the config "
                                       "whose env (CPG rate, hold, filter, sensors) it carries"),
) -> None:
    """Export a trained policy to ONNX (opset 13, metadata inside) and check parity."""
    from hexpipe import options
    from hexpipe.stages.export import run, run_open_loop

    options.check("export", {"--n-obs": n_obs, "--seed": seed})
    if out is not None:
        from hexpipe.atomic import check_output

        check_output(out, True, "--out")
    if open_loop:
        run_open_loop(model, config, fmt=fmt, out=out, fp16=fp16, rollout_obs=rollout_obs,
                      terrain=terrain, n_obs=n_obs, seed=seed)
        return
    if model is None:
        raise HexpipeError("give a MODEL to export (a model directory or an SB3 .zip), or "
                           "--open-loop --config FILE for the open-loop CPG")
    if config is not None:
        raise HexpipeError("--config applies to --open-loop; a model exports with its own "
                           "config.yaml")
    run(model, fmt=fmt, out=out, fp16=fp16, rollout_obs=rollout_obs, terrain=terrain,
        n_obs=n_obs, seed=seed)
# ---- end section: export ---------------------------------------------------------------------

# ---- section: run / recording / inspect / recover (issue 5) ----------------------------------
# -- runtime: run (owner: hexpipe/runtime) --
@app.command("run")
@user_errors
def run_cmd(
    backend: str = typer.Option("sim", "--backend", help="sim (MuJoCo stand-in) or hiwonder."),
    policy: Path | None = typer.Option(None, "--policy", help="policy.onnx from export."),
    open_loop: bool = typer.Option(False, "--open-loop",
                                   help="Run the CPG with zero action, no policy."),
    terrain: str = typer.Option("flat", "--terrain", help="sim: terrain name or scene .xml."),
    duration: float | None = typer.Option(
        None, "--duration", help="Seconds to run, then stand down (default: sim 10 s; "
                                 "robot: until Ctrl-C / SIGTERM)."),
    record: Path | None = typer.Option(None, "--record", help="Write an MCAP recording."),
    rate: float | None = typer.Option(None, "--rate",
                                         help="Loop rate [Hz]; default 1 / policy_dt."),
    params: Path | None = typer.Option(None, "--params",
                                          help="sim: physical parameter set (YAML/JSON)."),
    realtime: bool = typer.Option(True, "--realtime/--fast",
                                  help="sim: pace at wall-clock rate, or as fast as possible."),
    seed: int = typer.Option(0, "--seed", help="Seed of sensor noise, CPG start and terrain."),
    start: str = typer.Option("walking", "--start",
                              help="walking (CPG on its cycle) or standing (CPG at rest: the "
                                   "gait grows from standstill, as `hexpipe eval --start "
                                   "standing`)."),
    serial_port: str = typer.Option("/dev/ttyTHS1", "--serial-port", help="hiwonder: servo bus."),
    i2c_bus: int = typer.Option(1, "--i2c-bus", help="hiwonder: I2C bus of the MPU6050."),
    calibration: Path | None = typer.Option(None, "--calibration",
                                               help="hiwonder: servo calibration file."),
    max_tilt_deg: float = typer.Option(45.0, "--max-tilt-deg",
                                       help="Safety: stop and hold beyond this body tilt."),
    rt_priority: int | None = typer.Option(
        None, "--rt-priority", help="Run the loop under SCHED_FIFO at this priority (root)."),
    force: bool = typer.Option(False, "--force", help="Replace an existing --record file."),
    sensors: str = typer.Option("robot", "--sensors",
                                help="sim: sensor preset, robot or train."),
    bus: str = typer.Option("lx115200", "--bus",
                            help="sim: servo bus model, lx115200 (round-robin reads, as the "
                                 "robot) or ideal (every joint every tick)."),
    policies: Path | None = typer.Option(
        None, "--policies", help="Policy switching: folder with <terrain>/policy.onnx per "
                                 "classifier label (e.g. models/); needs --classifier."),
    classifier: Path | None = typer.Option(
        None, "--classifier", help="Terrain classifier (classifier.onnx or its folder) that picks the policy."),
    hysteresis: int | None = typer.Option(
        None, "--hysteresis", min=1, max=500,
        help="Consistent decisions before a switch (default: the classifier's)."),
    excite: str | None = typer.Option(
        None, "--excite", help="Excitation recording for calibrate: chirp or multisine on "
                               "--joints instead of policy/CPG (robot on a stand; "
                               "docs/calibrate.md)."),
    joints: str = typer.Option("*", "--joints",
                               help="--excite: joints to drive (glob/regex over joint names, "
                                    "e.g. 'knee', 'RF_*', 'LF_hip,RR_knee'); others hold."),
    amplitude_rad: float = typer.Option(0.2, "--amplitude-rad",
                                        help="--excite: amplitude around the stand pose [rad]."),
    seconds: float = typer.Option(20.0, "--seconds", help="--excite: length of the signal [s]."),
) -> None:
    """Run the fixed-rate control loop (sensors -> estimator -> policy -> CPG -> safety)."""
    import dataclasses

    from hexpipe import options

    options.check("run", {"--duration": duration, "--rate": rate, "--seed": seed,
                          "--i2c-bus": i2c_bus, "--max-tilt-deg": max_tilt_deg,
                          "--rt-priority": rt_priority, "--hysteresis": hysteresis,
                          "--amplitude-rad": amplitude_rad, "--seconds": seconds})
    if record is not None:
        from hexpipe.atomic import check_output

        check_output(record, force, "--record")

    from hexpipe.config import from_dict
    from hexpipe.control.sensor_model import SensorConfig
    from hexpipe.runtime.config import HiwonderConfig, RunConfig
    from hexpipe.runtime.safety import SafetyConfig
    from hexpipe.stages.run import format_summary, run

    cfg = RunConfig(
        backend=backend, policy=str(policy) if policy else None, open_loop=open_loop,
        policies=str(policies) if policies else None,
        classifier=str(classifier) if classifier else None, hysteresis=hysteresis,
        terrain=terrain, duration_s=duration, record=str(record) if record else None,
        rate_hz=rate, params=str(params) if params else None, realtime=realtime, seed=seed,
        start=start, rt_priority=rt_priority,
        safety=dataclasses.replace(SafetyConfig(), max_tilt_deg=max_tilt_deg),
        sensors=from_dict(SensorConfig, {"preset": sensors, "bus": bus}, "run options"),
        hiwonder=HiwonderConfig(serial_port=serial_port, i2c_bus=i2c_bus,
                                calibration=str(calibration) if calibration else None),
        excite=excite, excite_joints=joints, excite_amplitude_rad=amplitude_rad,
        excite_seconds=seconds)
    summary = run(cfg, progress=sys.stderr.isatty())
    for line in format_summary(summary):
        typer.echo(line)
    if summary["end_reason"] == "abort":
        typer.secho("interrupted twice: stopped at once (no stand-down)", err=True,
                    fg=typer.colors.YELLOW)
        raise typer.Exit(130)
    if summary["end_reason"] == "safety_stop":
        reasons = [t["reason"] for t in summary["safety"]["trips"]]
        hint = {"sim_unstable": "the simulation went unstable (NaN or huge accelerations); "
                                "check --params",
                "sensor_stalled": "the sensor clock stopped advancing (a stuck driver or a huge "
                                  "latency in --params)"}
        why = "; ".join(hint[r] for r in reasons if r in hint) or \
            "the robot holds its last safe pose"
        typer.secho(f"safety stop ({', '.join(reasons)}): {why}", err=True,
                    fg=typer.colors.YELLOW)
        raise typer.Exit(3)
# -- end runtime: run --
# -- logs: inspect / recover (owner: hexpipe/logs) --
@app.command("inspect")
@user_errors
def inspect_cmd(
    path: Path = typer.Argument(..., help="A .mcap, a ROS 1 .bag or a ROS 2 bag directory."),
    as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON instead."),
) -> None:
    """Show a log's topics, types, counts, rates, duration and metadata names."""
    from hexpipe.logs.inspect import inspect, print_inspect

    summary = inspect(path)
    if as_json:

        typer.echo(jsonio.dumps(summary, indent=2))
    else:
        print_inspect(summary)


@app.command("recover")
@user_errors
def recover_cmd(
    broken: Path = typer.Argument(..., help="An MCAP whose writer died (no footer/index)."),
    out: Path = typer.Option(..., "--out", "-o", help="Where to write the repaired MCAP."),
    force: bool = typer.Option(False, "--force", help="Replace an existing --out file."),
) -> None:
    """Rebuild a valid, indexed MCAP from every complete chunk of a broken one."""
    from hexpipe.atomic import check_output
    from hexpipe.logs.recover import recover

    check_output(out, force, "--out")
    stats = recover(broken, out)
    state = stats.state_sentence()
    typer.echo(f"{broken} {state}: recovered {stats.messages_recovered} messages in "
               f"{stats.chunks_recovered} chunks ({stats.chunks_corrupt} corrupt, "
               f"{stats.bytes_dropped} bytes dropped), {stats.metadata_recovered} metadata "
               f"records -> {out}")
    for topic, count in sorted(stats.messages_per_topic.items()):
        typer.echo(f"  {topic}: {count}")
# -- end logs: inspect / recover --
# ---- end section: run / recording ------------------------------------------------------------

# ---- section: deploy / logs pull (issue 6) ---------------------------------------------------
def _ssh_target(host: str, user: str | None, port: int | None, identity: Path | None,
                known_hosts: Path | None, accept_new_host_key: bool = False):
    from hexpipe.deploy.target import SshTarget

    return SshTarget.create(host, user=user, port=port, identity=identity,
                            known_hosts=known_hosts, accept_new_host_key=accept_new_host_key)


_ACCEPT_NEW_HELP = ("first contact: trust an unknown robot host key and add it to known_hosts "
                    "(a changed key is still refused)")


_HOST_HELP = "robot host, ~/.ssh/config alias or IP (user@host works too)"
_RDIR_HELP = "deployment folder on the robot (relative: in the robot user's home)"


@app.command("deploy")
@user_errors
def deploy_cmd(
    host: str = typer.Option(..., "--host", help=_HOST_HELP),
    user: str | None = typer.Option(None, "--user", help="ssh login (default: ssh config)"),
    port: int | None = typer.Option(None, "--port", help="ssh port (default: ssh config)"),
    identity: Path | None = typer.Option(None, "--identity", help="ssh private key file"),
    known_hosts: Path | None = typer.Option(
        None, "--known-hosts", help="check the robot's host key against this file instead of "
        "~/.ssh/known_hosts (checking is always on)"),
    accept_new_host_key: bool = typer.Option(False, "--accept-new-host-key",
                                             help=_ACCEPT_NEW_HELP),
    policy: Path | None = typer.Option(
        None, "--policy", help="policy.onnx, or a model dir (exported with parity on the fly); "
        "default: the DVC pipeline's output, else the shipped model of params.yaml's terrain"),
    remote_dir: str = typer.Option("hexpipe", "--remote-dir", help=_RDIR_HELP),
    setup: bool = typer.Option(False, "--setup", help="also ship an offline wheelhouse and make "
                               "DIR/venv on the robot from it (pip --no-index)"),
    robot_python: str = typer.Option("3.8", "--robot-python",
                                     help="--setup: the robot's Python (major.minor, or "
                                     "auto: read over ssh, as --robot-platform/--robot-glibc)"),
    robot_platform: str = typer.Option("manylinux2014_aarch64", "--robot-platform",
                                       help="--setup: the robot's wheel platform tag"),
    robot_glibc: str = typer.Option("2.27", "--robot-glibc",
                                    help="--setup: the robot's glibc (Ubuntu 18.04: 2.27)"),
    build_engine: bool = typer.Option(
        False, "--build-engine", help="build a TensorRT engine on the robot and check parity"),
    trtexec: str = typer.Option("auto", "--trtexec", help="trtexec on the robot (default: "
                                "PATH, then /usr/src/tensorrt/bin/trtexec)"),
    start: bool = typer.Option(False, "--start/--no-start",
                               help="(re)start the runner on the new release"),
    dry_run: bool = typer.Option(False, "--dry-run",
                                 help="build the bundle and print the plan; touch no robot"),
    show_status: bool = typer.Option(
        False, "--status", help="show the live release, verify it, and the runner's state; "
        "exit 1 if a file changed"),
    do_rollback: bool = typer.Option(False, "--rollback", help="make the previous release live"),
    do_stop: bool = typer.Option(False, "--stop", help="stop the runner on the robot"),
    runtime_config: Path | None = typer.Option(
        None, "--runtime-config", help="YAML merged over the bundle's runtime.yaml (e.g. "
        "runner.command)"),
    calibration: Path | None = typer.Option(
        None, "--calibration", help="servo calibration YAML (default: the hiwonder one)"),
    wheel: Path | None = typer.Option(None, "--wheel", help="a built hexpipe wheel to ship "
                                      "(default: built from this source, cached)"),
    work_dir: Path = typer.Option(Path("runs/deploy"), "--work-dir",
                                  help="where bundles, the wheel cache and reports go"),
    bwlimit: int | None = typer.Option(None, "--bwlimit", help="copy at most this many KiB/s"),
    policies: Path | None = typer.Option(
        None, "--policies", help="policy switching: folder with <terrain>/policy.onnx for each "
        "classifier label (e.g. models/); ships all of them, needs --classifier"),
    classifier: Path | None = typer.Option(
        None, "--classifier", help="terrain classifier (classifier.onnx, or its folder) to ship with --policies"),
) -> None:
    """Ship a policy to the robot: bundle, copy, verify (sha256), switch atomically."""
    from hexpipe import options
    from hexpipe.stages import deploy as stage

    options.check("deploy", {"--port": port, "--bwlimit": bwlimit})
    target = _ssh_target(host, user, port, identity, known_hosts, accept_new_host_key)
    if sum([show_status, do_rollback, do_stop]) > 1:
        raise HexpipeError("give one of --status, --rollback, --stop")
    if show_status:
        report = stage.status(target, remote_dir)
        typer.echo(stage.format_report(report))
        if not report["ok"]:
            raise typer.Exit(1)
        return
    if do_rollback:
        report = stage.rollback(target, remote_dir)
    elif do_stop:
        report = stage.stop(target, remote_dir)
    else:
        report = stage.run(target, policy=policy, remote_dir=remote_dir, work_dir=work_dir,
                           build_engine=build_engine, trtexec=trtexec, start=start,
                           dry_run=dry_run, runtime_config=runtime_config,
                           calibration=calibration, wheel=wheel, bwlimit_kbps=bwlimit,
                           setup=setup, robot_python=robot_python,
                           robot_platform=robot_platform, robot_glibc=robot_glibc,
                           policies=policies, classifier=classifier)
    typer.echo(stage.format_report(report))


logs_app = typer.Typer(no_args_is_help=True, help="Recordings on the robot.")
app.add_typer(logs_app, name="logs")


@logs_app.command("pull")
@user_errors
def logs_pull_cmd(
    host: str = typer.Option(..., "--host", help=_HOST_HELP),
    user: str | None = typer.Option(None, "--user", help="ssh login (default: ssh config)"),
    port: int | None = typer.Option(None, "--port", help="ssh port (default: ssh config)"),
    identity: Path | None = typer.Option(None, "--identity", help="ssh private key file"),
    known_hosts: Path | None = typer.Option(None, "--known-hosts", help="known-hosts file"),
    accept_new_host_key: bool = typer.Option(False, "--accept-new-host-key",
                                             help=_ACCEPT_NEW_HELP),
    remote_dir: str = typer.Option("hexpipe", "--remote-dir", help=_RDIR_HELP),
    out: Path = typer.Option(Path("runs/robot-logs"), "--out", help="local folder"),
    delete_remote: bool = typer.Option(
        False, "--delete-remote", help="delete on the robot what was pulled and verified"),
    settle_s: int = typer.Option(10, "--settle-s", help="skip files written to this recently "
                                 "(a recording in progress) [s]"),
) -> None:
    """Fetch the robot's MCAP recordings: resumable, checksummed, nothing deleted unless asked."""
    from hexpipe import options
    from hexpipe.stages import deploy as stage

    options.check("logs pull", {"--port": port, "--settle-s": settle_s})
    target = _ssh_target(host, user, port, identity, known_hosts, accept_new_host_key)
    report = stage.logs_pull(target, remote_dir, out, delete_remote=delete_remote,
                             settle_s=settle_s)
    typer.echo(stage.format_report(report))
# ---- end section: deploy ---------------------------------------------------------------------

# ---- section: compare (issue 7) --------------------------------------------------------------
@app.command("compare")
@user_errors
def compare_cmd(
    log: Path = typer.Argument(..., help="Recording: .mcap, ROS 1 .bag or ROS 2 bag directory."),
    log_b: Path | None = typer.Argument(
        None, help="Second recording: compare the two logs instead of replaying through sim."),
    out: Path = typer.Option(Path("runs/compare"), "--out", help="Report directory."),
    terrain: str | None = typer.Option(
        None, "--terrain", help="Replay terrain name or scene .xml [default: the one the log "
        "records; flat, with a warning, when it records none]."),
    seed: int = typer.Option(0, "--seed", help="Terrain seed (default: the log's, else 0)."),
    params: Path | None = typer.Option(None, "--params",
                                          help="Physical parameter set (YAML/JSON); "
                                               "default nominal physics."),
    joints_topic: str | None = typer.Option(None, "--joints-topic",
                                               help="JointState topic [default: detect]."),
    commands_topic: str | None = typer.Option(None, "--commands-topic",
                                                 help="Joint command topic [default: detect]."),
    imu_topic: str | None = typer.Option(None, "--imu-topic",
                                            help="Imu topic [default: detect]."),
    joint_map: str | None = typer.Option(None, "--joint-map",
                                            help="hexpipe, jethexa or a YAML map "
                                                 "[default: detect]."),
    grid_hz: float | None = typer.Option(None, "--grid-hz",
                                            help="Analysis rate [default: fastest topic]."),
    max_lag: float = typer.Option(0.5, "--max-lag-s", help="Alignment search window [s]."),
    v_tar: float = typer.Option(0.1, "--v-tar", help="Target speed of the speed metrics [m/s]."),
    move_time: float | None = typer.Option(
        None, "--move-time-s", help="Servo move time per command [s] (0: hold) "
                                    "[default: from the log, else one command period]."),
    imu_offset: float | None = typer.Option(
        None, "--imu-offset-s", help="The IMU clock runs this far ahead of the joints' [s] "
                                     "[default: from header vs log times]."),
    closed_loop: bool = typer.Option(False, "--closed-loop",
                                     help="Run --policy in sim over the log's time span and "
                                          "compare the two runs (instead of the replay)."),
    policy: Path | None = typer.Option(None, "--policy", help="policy.onnx for --closed-loop."),
    video: Path | None = typer.Option(None, "--video", help="Render the two sides side by "
                                      "side (log left, sim right) to this .mp4 or .gif."),
    video_s: float | None = typer.Option(None, "--video-s", help="Render only the first "
                                         "SECONDS of the aligned pair (default: all of it)."),
    video_layout: str = typer.Option("side", "--video-layout", help="side (two panels) or "
                                     "ghost (the sim as a translucent robot over the log's)."),
) -> None:
    """Replay a robot log through the sim and report sim vs real (or compare two logs)."""
    if video is not None:  # before mujoco is imported: it picks its GL backend then
        from hexpipe.analysis.video import check_path, prefer_headless_gl

        prefer_headless_gl()
        check_path(video)
    from hexpipe import options
    from hexpipe.atomic import check_writable_parent
    from hexpipe.stages.compare import CompareConfig, run

    options.check("compare", {"--seed": seed, "--grid-hz": grid_hz, "--max-lag-s": max_lag,
                              "--v-tar": v_tar, "--move-time-s": move_time,
                              "--imu-offset-s": imu_offset, "--video-s": video_s})
    if video_s is not None and video is None:
        fail("--video-s limits --video; add --video FILE or drop --video-s")
    check_writable_parent(out / "metrics.json", "--out")
    from hexpipe import guards

    # Wall-clock guard from the logs' size: a recording is ~50 kB per second of robot time
    # (measured on `run` recordings); the replay runs faster than real time, so 5 s per 50 kB.
    size = sum(p.stat().st_size for lg in (log, log_b) if lg is not None and lg.exists()
               for p in ([lg] if lg.is_file() else lg.rglob("*")) if p.is_file())
    # --video: 2 panels x 25 frames per second of log, ~60 ms a render; 0.5 s allowed.
    film_s = 0.0 if video is None else 0.5 * 2 * 25 * (
        min(video_s, size / 50_000) if video_s is not None else size / 50_000)
    guards.set_wall_limit(300 + 5.0 * size / 50_000 + film_s,
                          f"compare of {size / 1e6:.1f} MB of logs ran past its limit")
    cfg = CompareConfig(
        log=str(log), log_b=str(log_b) if log_b else None, out=str(out), terrain=terrain,
        seed=seed, params=str(params) if params else None, joints_topic=joints_topic,
        commands_topic=commands_topic, imu_topic=imu_topic, joint_map=joint_map,
        grid_hz=grid_hz, max_lag_s=max_lag, v_tar_mps=v_tar, move_time_s=move_time,
        imu_offset_s=imu_offset, closed_loop_policy=str(policy) if closed_loop else None)
    if closed_loop and policy is None:
        fail("--closed-loop needs --policy policy.onnx (the policy to run in sim)")
    if policy is not None and not closed_loop:
        fail("--policy is used with --closed-loop; add --closed-loop or drop --policy")
    metrics = run(cfg, progress=sys.stderr.isatty(), video=video, video_s=video_s,
                  video_layout=video_layout)
    a, b = ("a", "b") if (log_b or closed_loop) else ("real", "sim")
    for issue in metrics.get("input", {}).get("issues", []):  # clock trouble: say it here
        if issue.get("kind") in ("out_of_order", "duplicate_stamps", "bad_stamps", "gap"):
            typer.secho(f"warning: {issue['topic']}: {issue['kind']} x{issue['count']}: "
                        f"{issue['detail']}", err=True, fg=typer.colors.YELLOW)
    joints = metrics.get("joints") or {}
    al = metrics["alignment"]
    typer.echo(f"aligned: lag {al['lag_s']:+.3f} s (imu {al['imu_lag_s']:+.3f} s), "
               f"overlap {al['overlap_s']:.1f} s")
    if joints:
        typer.echo(f"joints: mean RMSE {joints['mean_rmse_rad']:.4f} rad, worst "
                   f"{joints['worst_joint']} {joints['max_rmse_rad']:.4f} rad")
    # the time-to-speed pair reads as the paper's Fig. 15 on a `hexpipe run --start standing` log
    for name in ("mean_forward_speed", "vertical_accel_std", "roll_angular_accel_std",
                 "pitch_angular_accel_std", "max_lateral_deviation_m",
                 "time_to_reach_target_speed_s", "time_to_target_speed_s"):
        va, vb = metrics[a].get(name), metrics[b].get(name)
        fa = "-" if va is None else f"{va:.4g}"
        fb = "-" if vb is None else f"{vb:.4g}"
        typer.echo(f"{name}: {a} {fa}, {b} {fb}")
    typer.echo(f"report: {out / 'report.html'}  (metrics: {out / 'metrics.json'})")
    if video is not None:
        v = metrics["input"]["video"]
        where = ("left", "right") if v["layout"] == "side" else ("solid", "ghost")
        typer.echo(f"video: {v['path']} ({v['frames']} frames at {v['fps']:g} fps, {v['left']} "
                   f"{where[0]}, {v['right']} {where[1]}; base of {v['left']}: {v['base'][0]}; "
                   f"{v['bytes'] / 1e6:.2f} MB)")
# ---- end section: compare --------------------------------------------------------------------

# ---- section: calibrate (issue 12) -----------------------------------------------------------
@app.command("calibrate")
@user_errors
def calibrate_cmd(
    logs: list[Path] = typer.Argument(..., help="Robot logs (.mcap, ROS 1 .bag, ROS 2 bag dir)."),
    terrain: str = typer.Option("flat", "--terrain", help="Terrain the logs were recorded on."),
    joint_map: str | None = typer.Option(None, "--joint-map",
                                         help="hexpipe, jethexa or a YAML map [default: detect]."),
    out: Path = typer.Option(..., "--out", help="Output directory (refused if it exists)."),
    holdout: Path | None = typer.Option(None, "--holdout", help="Log for before/after metrics."),
    fit: str | None = typer.Option(None, "--fit", help="Comma list of parameters or groups "
                                   "(kp, damping, armature, frictionloss, torso_mass, friction, "
                                   "delay) [default: all]."),
    seed: int = typer.Option(0, "--seed", help="Terrain seed."),
    window_s: float = typer.Option(1.0, "--window-s", help="Fit window length [s]."),
    max_windows: int = typer.Option(8, "--max-windows", help="Windows per log."),
    max_nfev: int = typer.Option(20, "--max-nfev", help="Residual evaluations per fit."),
    move_time: float | None = typer.Option(
        None, "--move-time-s", help="Servo move time per command [s] (0: hold) [default: from "
        "the log, else one command period]."),
    force: bool = typer.Option(False, "--force", help="Replace an existing --out."),
) -> None:
    """Fit the sim's physical parameters to robot logs; writes DIR/calibration.yaml (+ json,
    report.html) for --params of run / compare / eval."""
    from hexpipe.stages.calibrate import CalibrateConfig, run

    if not 1 <= max_windows <= 200:
        raise HexpipeError(f"--max-windows = {max_windows} is out of range; allowed: 1 .. 200")
    if not 1 <= max_nfev <= 1000:
        raise HexpipeError(f"--max-nfev = {max_nfev} is out of range; allowed: 1 .. 1000")
    if not 0 <= seed < 2**32:
        raise HexpipeError(f"--seed = {seed} is out of range; allowed: 0 .. 2^32-1")
    if move_time is not None and not 0 <= move_time <= 1:
        raise HexpipeError(f"--move-time-s = {move_time:g} is out of range; allowed: 0 .. 1")
    s = run(CalibrateConfig(tuple(str(p) for p in logs), str(out), terrain, joint_map,
                            str(holdout) if holdout else None, fit, seed, window_s, max_windows,
                            max_nfev, move_time, force), progress=True)
    for n in s["notes"]:
        typer.echo(f"note: {n}")
    for name, p in s["parameters"].items():
        state = f"frozen ({p['reason']})" if p["frozen"] else "fitted"
        typer.echo(f"{name:>20s} {p['value']:10.4g}  {state}")
    typer.echo(f"wrote {out}/calibration.yaml, calibration.json, report.html")


# ---- end section: calibrate ------------------------------------------------------------------

# ---- section: sweep (issue 13) ---------------------------------------------------------------
@app.command("sweep")
@user_errors
def sweep_cmd(
    config: Path = typer.Option(..., "--config", help="sweep.yaml (base, grid, search, ...)."),
    out: Path = typer.Option(..., "--out", help="Sweep directory (runs/, results.csv, ...)."),
    address: str | None = typer.Option(None, "--address",
                                       help="auto or HOST:PORT of a running Ray cluster "
                                            "(default: a private local Ray)."),
    resume: bool = typer.Option(False, "--resume", help="Finish a stopped sweep in --out."),
    progress: bool = typer.Option(True, "--progress/--no-progress"),
) -> None:
    """Many `hexpipe train` runs (grid x Optuna search) on Ray Tune, locally or on a cluster."""
    from hexpipe.stages import sweep as stage

    result = stage.run(config, out, address, resume, progress)
    for row in result["rows"]:
        reward = row["best_eval_reward"]
        typer.echo(f"{row['trial_id']}: {row['status'].lower()}, best eval reward "
                   f"{'-' if reward is None else f'{reward:.2f}'}")
    typer.echo(f"{result['n_trials']} trials in {result['wall_s']:.0f} s -> {out}/results.csv, "
               f"summary.md, curves.png")
    if result["failed"]:
        first = result["failed"][0]
        fail(f"{len(result['failed'])} of {result['expected_trials']} trials failed (first: "
             f"{first['trial_id']}: {first['error']}); fix the cause and continue with "
             f"hexpipe sweep --config {config} --out {out} --resume", code=1)
    if not result["complete"]:
        fail(f"sweep stopped with {result['finished']} of {result['expected_trials']} trials "
             f"finished; continue with hexpipe sweep --config {config} --out {out} --resume",
             code=1)

# ---- end section: sweep ----------------------------------------------------------------------


@app.command("demo")
@user_errors
def demo_cmd(
    out: Path = typer.Option(Path("runs/demo"), "--out"),
    model: Path = typer.Option(Path("models/rocky"), "--model", help="Shipped model dir."),
    terrain: str = typer.Option("rocky", "--terrain"),
    seconds: float = typer.Option(30.0, "--seconds", help="Sim-backend run length [s]."),
) -> None:
    """The whole pipeline on defaults: terrain, export, sim run + MCAP, compare, report."""
    from hexpipe import demo, guards, options
    from hexpipe.atomic import check_writable_parent

    options.check("demo", {"--seconds": seconds})
    check_writable_parent(out / "report.html", "--out")
    guards.set_wall_limit(900 + 20 * seconds, f"demo of {seconds:g} s ran past its limit")
    demo.run(out, model, terrain, seconds)


# ---- section: bring-up: robot scan / calibrate / check (issue 15) ----------------------------
_PORT_HELP = "servo bus serial port (/dev/ttyTHS1 on the Nano)"
_IDS_HELP = "servo ids to look for, e.g. 1-18 or 1-10,20"


def _open_bus(port: str, ids_text: str):
    from hexpipe.runtime.hiwonder import bringup
    from hexpipe.runtime.hiwonder.servo_bus import ServoBus

    try:
        ids = bringup.parse_ids(ids_text)
    except ValueError as exc:
        raise HexpipeError(f"--ids {ids_text!r}: {exc}") from None
    holders = bringup.port_holders(port)
    if holders:
        raise HexpipeError(bringup.port_busy_message(port, holders))
    try:
        return ServoBus(port), ids
    except (OSError, ValueError) as exc:
        raise HexpipeError(f"cannot open serial port {port} ({exc}); check the path and that "
                           "your user is in the dialout group") from exc


@robot_app.command("scan")
@user_errors
def robot_scan_cmd(
    serial_port: str = typer.Option("/dev/ttyTHS1", "--serial-port", help=_PORT_HELP),
    ids: str = typer.Option("1-30", "--ids", help=_IDS_HELP),
) -> None:
    """Which servo ids answer on the bus, with each one's voltage, temperature and position."""
    from hexpipe.runtime.hiwonder import bringup

    bus, id_list = _open_bus(serial_port, ids)
    with bus:
        rows = bringup.scan(bus, id_list)
    for r in rows:
        volt = "-" if r["voltage_v"] is None else f"{r['voltage_v']:.2f} V"
        temp = "-" if r["temperature_c"] is None else f"{r['temperature_c']} C"
        typer.echo(f"id {r['id']:3d}: position {r['position_units']:4d} units, {volt}, {temp}")
    typer.echo(f"{len(rows)} servo(s) answer among ids {ids}")
    if not rows:
        raise typer.Exit(1)


class _CliOperator:
    def __init__(self, yes: bool) -> None:
        self.yes = yes

    def say(self, text: str) -> None:
        typer.echo(text)

    def request(self, step: str, joint: str | None, text: str) -> None:
        typer.echo(f"-> {text}")
        if step == "stance" and not self.yes:
            typer.prompt("press Enter when the robot is in the stance", default="",
                         show_default=False)

    def confirm(self, text: str) -> bool:
        return True if self.yes else typer.confirm(text, default=False)


@robot_app.command("calibrate")
@user_errors
def robot_calibrate_cmd(
    out: Path = typer.Option(..., "--out", help="calibration YAML to write"),
    serial_port: str = typer.Option("/dev/ttyTHS1", "--serial-port", help=_PORT_HELP),
    ids: str = typer.Option("1-30", "--ids", help=_IDS_HELP),
    yes: bool = typer.Option(False, "--yes", help="answer yes to every question (scripted)"),
    move_rad: float = typer.Option(0.1, "--move-rad", help="size of the powered check moves"),
    watch_timeout_s: float = typer.Option(20.0, "--watch-timeout-s",
                                          help="how long to wait for each hand move [s]"),
    calibration: Path | None = typer.Option(
        None, "--calibration", help="the wiring you expect (default: the packaged JetHexa "
        "default); findings are differences from it"),
) -> None:
    """Guided calibration: ids, directions, offsets, limits, checked moves (docs/robot.md)."""
    from hexpipe.runtime.hiwonder import bringup

    if not 0.0 < move_rad <= 0.3:
        fail("--move-rad must be in (0, 0.3] rad")
    if not 0.0 < watch_timeout_s <= 600.0:
        fail("--watch-timeout-s must be in (0, 600]")
    from hexpipe.runtime.hiwonder.calibration import Calibration

    expected = Calibration.load(calibration)
    bus, id_list = _open_bus(serial_port, ids)
    with bus:
        result = bringup.calibrate(bus, _CliOperator(yes), expected=expected, ids=id_list,
                                   move_rad=move_rad, yes=yes,
                                   watch_timeout_s=watch_timeout_s)
    result.calibration.save(out)
    for f in result.findings:
        typer.echo(f"{f.kind}: {f.message}")
    state = "complete (verified: true)" if result.calibration.verified else \
        "INCOMPLETE (verified: false): fix the findings above and run it again"
    typer.echo(f"wrote {out}: {len(result.found)}/18 joints found, {state}")
    if not result.calibration.verified:
        raise typer.Exit(1)


@robot_app.command("check")
@user_errors
def robot_check_cmd(
    serial_port: str = typer.Option("/dev/ttyTHS1", "--serial-port", help=_PORT_HELP),
    ids: str = typer.Option("1-18", "--ids", help=_IDS_HELP),
    i2c_bus: int = typer.Option(1, "--i2c-bus", help="I2C bus of the MPU6050"),
    imu: bool = typer.Option(True, "--imu/--no-imu", help="check the IMU at rest"),
    write: bool = typer.Option(False, "--write", help="also time a write to every servo "
                               "(holds them where they are; asks unless --yes)"),
    yes: bool = typer.Option(False, "--yes", help="answer yes to every question"),
    samples: int = typer.Option(200, "--samples", help="IMU samples at rest"),
    calibration: Path | None = typer.Option(
        None, "--calibration", help="calibration YAML (IMU address and axes; default: the "
        "packaged one)"),
) -> None:
    """Health check: serial port free, bus timing, IMU at rest (gravity, tilt, gyro bias)."""
    from hexpipe.runtime.hiwonder import bringup

    if not 10 <= samples <= 10000:
        fail("--samples must be 10..10000")
    problems: list[str] = []
    bus, id_list = _open_bus(serial_port, ids)
    typer.echo(f"{serial_port}: no other process holds it")
    with bus:
        present = bus.scan(id_list)
        missing = sorted(set(id_list) - set(present))
        typer.echo(f"servos answering: {len(present)} of {len(id_list)}"
                   + (f" (missing: {missing})" if missing else ""))
        if missing:
            problems.append(f"servo ids {missing} do not answer")
        if write and not yes and not typer.confirm("time a write (servos hold where they are)?"):
            write = False
        t = bringup.bus_timing(bus, present, write=write)
    typer.echo(f"bus: POS_READ p50 {t['read_ms_p50']:.2f} ms, p99 {t['read_ms_p99']:.2f} ms, "
               f"max {t['read_ms_max']:.2f} ms (wire model {t['read_wire_model_ms']:.2f} ms); "
               f"all {len(present)} servos {t['full_readback_ms_p50']:.1f} ms; "
               f"{t['failures']} failed reads")
    if "write_wire_ms" in t:
        typer.echo(f"bus: write of {len(present)} moves {t['write_bytes']} bytes, "
                   f"{t['write_wire_ms']:.1f} ms on the wire")
    if t["failures"]:
        problems.append(f"{t['failures']} servo reads failed")
    if imu:
        from hexpipe.runtime.hiwonder.calibration import Calibration
        from hexpipe.runtime.hiwonder.mpu6050 import MPU6050, ImuError, open_smbus

        cal = Calibration.load(calibration)
        try:
            sensor = MPU6050(open_smbus(i2c_bus), address=cal.imu_address,
                             axis_map=cal.imu_axis_map)
            sensor.open()
            r = bringup.imu_at_rest(sensor, samples)
        except (ImuError, OSError) as exc:
            raise HexpipeError(f"IMU on I2C bus {i2c_bus}: {exc}") from None
        bias = ", ".join(f"{math.degrees(b):+.2f}" for b in r["gyro_bias_radps"])
        typer.echo(f"imu: gravity {r['gravity_mps2']:.3f} m/s^2, tilt {r['tilt_deg']:.1f} deg, "
                   f"gyro bias [{bias}] deg/s")
        problems += r["problems"]
    for p in problems:
        typer.echo(f"problem: {p}")
    typer.echo("ok" if not problems else f"{len(problems)} problem(s)")
    if problems:
        raise typer.Exit(1)
# ---- end section: bring-up -------------------------------------------------------------------


# ---- section: recordings for ROS tools (issue 15) --------------------------------------------
@app.command("export-log")
@user_errors
def export_log_cmd(
    log: Path = typer.Argument(..., help="A hexpipe .mcap recording."),
    to: str = typer.Option(..., "--to", help="ros1 (a .bag file) or ros2 (a bag folder)."),
    out: Path | None = typer.Option(None, "--out", "-o",
                                    help="Output (default: LOG.bag or LOG_ros2/)."),
    force: bool = typer.Option(False, "--force", help="Replace an existing output."),
) -> None:
    """Convert a whole recording to a ROS 1 or ROS 2 bag (JSON topics as std_msgs/String)."""
    from hexpipe.logs.export import export_log

    result = export_log(log, to, out, force=force)
    total = sum(result["messages"].values())
    typer.echo(f"wrote {result['out']} ({to}): {total} messages on "
               f"{len(result['messages'])} topics")
# ---- end section: recordings for ROS tools ---------------------------------------------------


# ---- section: terrain classifier + policy switching (issue 14b) -----------------------------
@app.command("train-classifier")
@user_errors
def train_classifier_cmd(
    out: Path = typer.Option(Path("models/classifier"), "--out",
                             help="Output folder (classifier.onnx, metrics.json, confusion.png, "
                                  "config.yaml)."),
    episodes: int = typer.Option(24, "--episodes", help="Training episodes per terrain (the "
                                 "drivers, shipped policies and the open-loop CPG, take turns)."),
    heldout: int = typer.Option(8, "--heldout", help="Held-out episodes per terrain and "
                                "physics (randomized, nominal)."),
    nominal: int = typer.Option(12, "--nominal", help="Extra training episodes per terrain with "
                                "nominal physics (what eval runs)."),
    course_episodes: int = typer.Option(10, "--course-episodes", help="Held-out course "
                                        "episodes (detection delay after each boundary)."),
    course_train_episodes: int = typer.Option(40, "--course-train-episodes", help="Training "
                                              "course episodes (randomized physics)."),
    course: str = typer.Option("course", "--course", help="Course for the detection delay: "
                               "course[:SEQUENCE[:SEGMENT_M]]."),
    course_episode_s: float = typer.Option(0.0, "--course-episode-s", help="Course episode "
                                           "length [s]; 0: long enough for the whole course."),
    data: Path | None = typer.Option(None, "--data", help="Cache of the rollouts (.npz): "
                                     "reused when it holds the same collection settings."),
    seed: int = typer.Option(0, "--seed", help="Seed of rollouts, splicing and training."),
    episode_s: float = typer.Option(20.0, "--episode-s", help="Episode length [s]."),
    window: int = typer.Option(100, "--window", help="Window length in policy ticks (100 = two "
                               "gait cycles at 60 cycles/min)."),
    epochs: int = typer.Option(40, "--epochs"),
    width: int = typer.Option(48, "--width", help="Conv channels of the CNN."),
    stem_stride: int = typer.Option(2, "--stem-stride", help="Stride of the first convolution "
                                    "(4 halves the cost of a call)."),
    policies: Path = typer.Option(Path("models"), "--policies",
                                  help="Driver policies: DIR/<terrain>/policy.onnx."),
    torch_threads: int = typer.Option(1, "--torch-threads"),
    demean: bool = typer.Option(True, "--demean/--no-demean", help="Remove each window's own "
                                "mean inside the graph (per-episode offsets carry no terrain)."),
    dropout: float = typer.Option(0.3, "--dropout", help="Dropout before the last layer."),
    splice_min_new_frac: float = typer.Option(
        0.4, "--splice-min-new-frac", help="Share of a window on the new terrain from which a "
        "window across a terrain change is labelled with the new terrain (lower: earlier "
        "switches, more mixed windows called for the new ground)."),
    hysteresis: int = typer.Option(0, "--hysteresis", help="Consistent windows before a switch "
                                   "(the runtime default in the ONNX metadata); 0: chosen by "
                                   "the sweep over the held-out course episodes."),
    force: bool = typer.Option(False, "--force", help="Write into a non-empty --out."),
) -> None:
    """Train the blind terrain classifier (sim rollouts -> 1-D CNN -> ONNX) and score it."""
    from hexpipe import options
    from hexpipe.stages import train_classifier as stage

    options.check("train-classifier", {
        "--episodes": episodes, "--heldout": heldout, "--nominal": nominal, "--seed": seed,
        "--episode-s": episode_s, "--window": window, "--epochs": epochs, "--width": width,
        "--torch-threads": torch_threads, "--dropout": dropout,
        "--course-episodes": course_episodes, "--course-train-episodes": course_train_episodes,
        "--course-episode-s": course_episode_s, "--splice-min-new-frac": splice_min_new_frac,
        "--hysteresis": hysteresis, "--stem-stride": stem_stride})
    overrides = {"episodes": episodes, "heldout_episodes": heldout, "seed": seed,
                 "nominal_episodes": nominal, "course_episodes": course_episodes,
                 "course_train_episodes": course_train_episodes,
                 "course": course, "course_episode_s": course_episode_s,
                 "episode_s": episode_s, "window": window, "epochs": epochs, "width": width,
                 "policies_dir": str(policies), "torch_threads": torch_threads,
                 "demean": demean, "dropout": dropout,
                 "splice_min_new_frac": splice_min_new_frac, "hysteresis": hysteresis,
                 "stem_stride": stem_stride}
    m = stage.run(out, overrides, force=force, progress=sys.stderr.isatty(), say=typer.echo,
                  data=data)
    acc = ", ".join(f"{k} {v * 100:.1f}%" for k, v in m["heldout_accuracy_per_terrain"].items())
    d = m["detection_delay"]
    typer.echo(f"held-out accuracy: {acc}; detection delay mean {d['mean_s']} s, max "
               f"{d['max_s']} s ({d['missed']} missed of {d['n']}); wrote {out}")
# ---- end section: terrain classifier + policy switching --------------------------------------


# ---- section: packaging (issue 15) -----------------------------------------------------------
# The base install runs on the robot's Python 3.8: typer evaluates the annotations above
# (`Path | None`), which 3.8 cannot; hexpipe.compat rewrites them (a no-op on 3.10+).
# Keep this after every command is registered.
from hexpipe.compat import fix_typer_app  # noqa: E402

fix_typer_app(app)
# ---- end section: packaging ------------------------------------------------------------------


def main() -> None:  # pragma: no cover - entry point
    app()


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
