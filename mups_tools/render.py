"""``python -m mups_tools.render objective=mups design=[9040,0.1196,0.1115,0.0236]``: look at a rollout.

Rolls one design out on the objective's own simulator (``MupsObjective.rollout``, so fitness and
flags are exactly the optimizer's) and writes into its run directory (``conf/render.yaml``):

- ``rollout.gif``: the rollout rendered offscreen with MuJoCo, a tracking side view of the x-z
  (gantry) plane. The frames are replayed, not re-simulated: the Trajectory's base (x, z, pitch)
  and joint angles (hip, knee) are the model's qpos in its joint order, so each frame is
  ``qpos = (x, z, pitch, hip, knee)``, ``mj_forward``, render. The render model is the objective's
  MJCF plus visual-only additions (checker floor, light, target-height line) made with MjSpec in
  :mod:`objectives.mups.visual`, beside the MJCF; the objective's physics is untouched.
- ``timeseries.png``: hip height (with the target), pitch, knee angle, spring torque, motor
  torques and foot contact on one time axis; a fall or divergence is marked.
- ``summary.json``: design, fitness and its terms, flags, a few gait numbers, paths.

Rendering needs an OpenGL backend: ``gl`` (default egl) sets ``MUJOCO_GL`` before mujoco is
imported, unless the environment already sets it. If EGL fails, the run is retried once in a fresh
process with OSMesa (``apt-get install libosmesa6``); if that fails too, one line names both errors
(exit code 3). Config errors (e.g. a ``design`` of the wrong length) exit with code 2.
"""
from __future__ import annotations

import logging
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from omegaconf import DictConfig, ListConfig, OmegaConf

from objectives.space import ConfigError
from surge_bench import claims
from surge_bench.cli import hydra_entry
from surge_bench.provenance import git_commit, versions
from surge_bench.records import now_iso, write_json

log = logging.getLogger("mups_tools.render")

GL_BACKENDS = ("egl", "osmesa", "glfw")
EGL_ERROR_ENV = "SURGE_RENDER_EGL_ERROR"  # set on the OSMesa retry: the EGL failure, for the final message


class RenderError(RuntimeError):
    """No OpenGL backend could render (the message says which were tried and why they failed)."""


# ---------------------------------------------------------------------------------------------
# config


def _check_settings(cfg: DictConfig) -> None:
    for key, lo in (("width", 16), ("height", 16), ("fps", 1)):
        v = cfg.get(key)
        if isinstance(v, bool) or not isinstance(v, int) or v < lo:
            raise ConfigError(f"{key}: must be an integer >= {lo}, got {v!r}")
    for key in ("steps", "max_frames"):
        v = cfg.get(key)
        if v is not None and (isinstance(v, bool) or not isinstance(v, int) or v < 1):
            raise ConfigError(f"{key}: must be null or an integer >= 1, got {v!r}")
    if cfg.gl not in GL_BACKENDS:
        raise ConfigError(f"gl: unknown backend {cfg.gl!r}; allowed: {', '.join(GL_BACKENDS)}")
    cam = cfg.camera
    if not (isinstance(cam.lookat, ListConfig) and len(cam.lookat) == 3):
        raise ConfigError(f"camera.lookat: expected [x, y, z] in m, got {cam.lookat!r}")
    if not float(cam.distance) > 0:
        raise ConfigError(f"camera.distance: must be > 0 m, got {cam.distance!r}")


def select_gl(requested: str) -> str:
    """Set MUJOCO_GL (before mujoco is imported) and return the backend mujoco will use."""
    env = os.environ.get("MUJOCO_GL", "").strip().lower()
    if "mujoco" in sys.modules:  # the backend was fixed when mujoco was imported
        if env != requested:
            log.warning("mujoco is already imported with MUJOCO_GL=%r; gl=%s has no effect", env, requested)
        return env or "default"
    if env:
        if env != requested:
            log.warning("MUJOCO_GL=%s from the environment overrides gl=%s", env, requested)
        return env
    os.environ["MUJOCO_GL"] = requested
    return requested


def check_design(objective, design) -> np.ndarray:
    """The physical active design (n,) from the config value (None = the objective's x0); a design
    outside the box or whose model MjSpec cannot compile is a ConfigError (objectives/mups/design_check.py)."""
    space = objective.space
    names = list(space.names)
    if design is None:
        return space.to_physical(space.x0)
    values = OmegaConf.to_container(design) if isinstance(design, ListConfig) else design
    expect = f"a list of {space.dim} physical values for the objective's active parameters {names}"
    if not isinstance(values, (list, tuple)):
        raise ConfigError(f"design: expected {expect}, got {values!r}")
    if len(values) != space.dim:
        raise ConfigError(f"design: expected {expect}, got {len(values)} value(s) {list(values)}")
    try:
        d = np.array([float(v) for v in values])
    except (TypeError, ValueError):
        raise ConfigError(f"design: expected {expect}, got {list(values)}") from None
    if not np.all(np.isfinite(d)):
        raise ConfigError(f"design: values must be finite, got {list(values)}")
    from objectives.mups import design_check  # after select_gl: the package imports mujoco

    problem = design_check.problems(objective, space.to_normalised(d)[None])[0]
    if problem:  # outside the box, or a morphology MjSpec cannot compile
        raise ConfigError(f"design: {problem} (physical values for {names}); give a design inside the objective's box")
    return d


# ---------------------------------------------------------------------------------------------
# rendering


def render_model(objective, cfg: DictConfig):
    """The objective's MJCF with visual-only additions (objectives.mups.visual); same qpos layout."""
    from objectives.mups.visual import visual_model

    target = float(objective.cost_settings.z_des) if cfg.show_target else None
    return visual_model(int(cfg.width), int(cfg.height), target_height=target)


def make_renderer(model, width: int, height: int, backend: str):
    """mujoco.Renderer, or RenderError naming the backend and its failure."""
    import mujoco

    try:
        return mujoco.Renderer(model, height=height, width=width)
    except Exception as exc:  # ImportError, RuntimeError, AttributeError, mujoco.FatalError ...
        raise RenderError(f"MUJOCO_GL={backend}: {type(exc).__name__}: {exc}") from exc


def frame_steps(tr, stride: int, max_frames: int | None) -> np.ndarray:
    """Recorded state indices to render: every stride-th up to the last real state (Trajectory.last_real)."""
    last = int(tr.last_real[0])
    idx = np.arange(0, last + 1, stride)
    if idx[-1] != last:
        idx = np.append(idx, last)
    return idx[:max_frames] if max_frames else idx


def render_frames(renderer, model, tr, steps: np.ndarray, cfg: DictConfig, dt: float) -> list[np.ndarray]:
    """Offscreen frames of a trajectory's states at the given steps, from the configured camera."""
    import mujoco

    from objectives.mups.visual import VISUAL_GROUP, state_qpos

    data = mujoco.MjData(model)
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.distance = float(cfg.camera.distance)
    cam.azimuth = float(cfg.camera.azimuth)
    cam.elevation = float(cfg.camera.elevation)
    lookat = np.array(cfg.camera.lookat, dtype=float)
    opt = mujoco.MjvOption()
    opt.geomgroup[VISUAL_GROUP] = 1
    failed, last = bool(tr.fail_step[0] >= 0), int(tr.last_real[0])
    frames = []
    for k in steps:
        data.qpos[:] = state_qpos(tr.base[0, k], tr.q[0, k])
        data.qvel[:] = 0.0
        mujoco.mj_forward(model, data)
        cam.lookat[:] = lookat
        if cfg.camera.track:
            cam.lookat[0] = tr.base[0, k, 0]
        renderer.update_scene(data, camera=cam, scene_option=opt)
        img = renderer.render().copy()
        if cfg.overlay:
            status = ""
            if failed and k >= last:
                status = tr.reason[0]
            img = _overlay(img, f"t = {k * dt:4.2f} s", status)
        frames.append(img)
    return frames


def _overlay(img: np.ndarray, text: str, status: str) -> np.ndarray:
    from PIL import Image, ImageDraw, ImageFont

    size = max(11, img.shape[0] // 24)
    try:
        font = ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1: fixed bitmap font
        font = ImageFont.load_default()
    im = Image.fromarray(img)
    draw = ImageDraw.Draw(im)
    draw.text((8, 6), text, fill=(20, 20, 20), font=font)
    if status:
        draw.text((8, 8 + size + 2), status.upper(), fill=(200, 20, 20), font=font)
    return np.asarray(im)


def write_gif(path: Path, frames: list[np.ndarray], frame_s: float, hold_s: float) -> None:
    """Real-time frames, the last one held for hold_s (marks the loop's end); loops forever."""
    import imageio.v3 as iio

    ms = lambda s: max(10, int(round(s * 100)) * 10)  # GIF durations are whole centiseconds
    durations = [ms(frame_s)] * (len(frames) - 1) + [ms(max(frame_s, hold_s))]
    iio.imwrite(path, np.stack(frames), duration=durations, loop=0)


# ---------------------------------------------------------------------------------------------
# time series


def plot_timeseries(path: Path, objective, tr, ev, design: np.ndarray, dt: float) -> None:
    """Plot a rollout's hip height, pitch, knee angle, spring and motor torques and contact vs time to path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    N = tr.n_steps
    t = np.arange(N + 1) * dt  # states at the start of control step k, and after the last
    hold = lambda a: np.concatenate([a, a[-1:]])  # per-step values held over [t_k, t_k+1): steps-post
    fail = int(tr.fail_step[0])
    z_des = objective.cost_settings.z_des
    base, q, contact = tr.base[0].copy(), tr.q[0].copy(), tr.contact[0].copy()
    tau_spring, tau_motor = tr.tau_spring_sim[0].copy(), tr.tau_motor_sim[0].copy()
    tau_cost = objective.motor_torque(tr)[0].copy()
    if fail >= 0:  # the Trajectory repeats the last state after a failure: plot nothing there
        last = int(tr.last_real[0])
        for a in (base, q, contact):
            a[last + 1:] = np.nan
        for a in (tau_spring, tau_motor, tau_cost):
            a[fail + 1:] = np.nan
    fig, axes = plt.subplots(6, 1, sharex=True, figsize=(8.5, 11), constrained_layout=True,
                             gridspec_kw={"height_ratios": [1.3, 1, 1, 1, 1.2, 0.45]})
    ax = axes[0]
    ax.plot(t, base[:, 1], color="C0", label="hip (torso origin)")
    ax.axhline(z_des, color="C2", ls="--", lw=1, label=f"target {z_des:g} m")
    ax.set_ylabel("hip height [m]")
    ax.legend(loc="lower right", bbox_to_anchor=(1.0, 1.0), fontsize=8, ncol=2, frameon=False,
              borderaxespad=0.2)
    ax = axes[1]
    ax.plot(t, base[:, 2], color="C1")
    limit = objective.sim_settings.pitch_limit
    if np.nanmax(np.abs(base[:, 2])) > 0.5 * limit:
        for s in (-1, 1):
            ax.axhline(s * limit, color="0.5", ls=":", lw=1)
    ax.axhline(0, color="0.8", lw=0.8)
    ax.set_ylabel("pitch [rad]")
    ax = axes[2]
    ax.plot(t, q[:, 1], color="C4")
    ax.set_ylabel("knee angle [rad]")
    ax = axes[3]
    ax.plot(t, hold(tau_spring), color="C5", drawstyle="steps-post")
    ax.axhline(0, color="0.8", lw=0.8)
    ax.set_ylabel("spring torque [N·m]")
    ax = axes[4]
    for j, (name, c) in enumerate((("hip", "C0"), ("knee", "C3"))):
        ax.plot(t, hold(tau_motor[:, j]), color=c, drawstyle="steps-post", label=f"{name} (sim)")
        if objective.cost_settings.torque != "sim_motor":
            ax.plot(t, hold(tau_cost[:, j]), color=c, ls=":", lw=1, drawstyle="steps-post",
                    label=f"{name} (cost PD)")
    ax.axhline(0, color="0.8", lw=0.8)
    ax.set_ylabel("motor torque [N·m]")
    ax.legend(loc="upper right", fontsize=8, ncol=2)
    ax = axes[5]
    ax.fill_between(t, np.nan_to_num(contact), step="post", color="0.35", alpha=0.6, lw=0)
    ax.set_ylim(-0.1, 1.1)
    ax.set_yticks([0, 1], ["flight", "stance"])
    ax.set_ylabel("foot contact")
    ax.set_xlabel("time [s]")
    ax.set_xlim(0, N * dt)
    if fail >= 0:
        t_fail = (fail + 1) * dt
        for ax in axes:
            ax.axvline(t_fail, color="red", lw=1.5)
            ax.axvspan(t_fail, N * dt, color="red", alpha=0.08, lw=0)
        right = fail > 0.6 * N  # a late fall: the text goes left of the line
        axes[0].annotate(tr.reason[0], (t_fail, 0.6), xycoords=("data", "axes fraction"), color="red", fontsize=9,
                         ha="right" if right else "left", va="center", xytext=(-5 if right else 5, 0),
                         textcoords="offset points", bbox=dict(boxstyle="round,pad=0.2", fc="white", ec="none", alpha=0.8))
    for ax in axes:
        ax.grid(alpha=0.3)
    names = objective.space.names
    dtext = ", ".join(f"{n} {v:.4g}" for n, v in zip(names, design))
    status = "ok" if not tr.failed[0] else ("DIVERGED" if tr.diverged[0] else "FELL")
    fig.suptitle(f"{objective.name}: {dtext}\nfitness {ev.fitness[0]:.4g} ({status}), {N} steps of {dt * 1e3:g} ms",
                 fontsize=11)
    fig.savefig(path, dpi=100)
    plt.close(fig)


# ---------------------------------------------------------------------------------------------
# the tool


def render(cfg: DictConfig, run_dir: Path) -> dict:
    """Roll out the configured design, write rollout.gif, timeseries.png and summary.json; returns the summary."""
    _check_settings(cfg)
    node = cfg.objective
    if "_target_" in node and not str(node._target_).startswith("objectives.mups."):
        raise ConfigError(f"objective: the render tool needs a MUPS objective (mups, mups_slice), got {node.get('name')!r}")
    backend = select_gl(cfg.gl)
    logging.getLogger("OpenGL").setLevel(logging.WARNING)  # PyOpenGL's "no OpenGL_accelerate" INFO line
    try:  # mujoco sets its GL backend up on import; a broken one (e.g. osmesa without libOSMesa) fails here
        import mujoco  # noqa: F401
    except Exception as exc:
        raise RenderError(f"MUJOCO_GL={backend}: import mujoco failed: {type(exc).__name__}: {exc}") from exc
    from surge_bench.run import instantiate_plugin

    kwargs = {"n_steps": int(cfg.steps)} if cfg.get("steps") is not None else {}
    objective = instantiate_plugin(node, "objective", **kwargs)
    if not hasattr(objective, "rollout"):
        raise ConfigError(f"objective: the render tool needs a MUPS objective (mups, mups_slice), got {objective.name!r}")
    design = check_design(objective, cfg.design)
    from objectives.mups import constants as C

    model = render_model(objective, cfg)
    renderer = make_renderer(model, int(cfg.width), int(cfg.height), backend)  # before the work: a GL failure is cheap

    X = objective.space.to_normalised(design)[None]
    tr = objective.rollout(X)
    ev = objective.evaluation_from(tr)
    dt = C.CONTROL_DT
    stride = max(1, int(round(1.0 / (cfg.fps * dt))))
    steps = frame_steps(tr, stride, cfg.max_frames)
    try:
        frames = render_frames(renderer, model, tr, steps, cfg, dt)
    finally:
        renderer.close()
    run_dir.mkdir(parents=True, exist_ok=True)
    gif, png = run_dir / "rollout.gif", run_dir / "timeseries.png"
    write_gif(gif, frames, stride * dt, hold_s=1.5 if tr.failed[0] else 0.5)
    plot_timeseries(png, objective, tr, ev, design, dt)

    names = list(objective.space.names)
    real = frame_steps(tr, 1, None)  # the recorded states that happened (a failure's frozen repeats excluded)
    base = tr.base[0, real]
    summary = {
        "kind": "render", "status": "complete", "objective": objective.name, "params": names,
        "design": dict(zip(names, design.tolist())), "design_normalised": X[0].tolist(),
        "full_design": dict(zip(C.PARAM_NAMES, objective.full_design(X)[0].tolist())),
        "fitness": float(ev.fitness[0]), "terms": {k: float(v[0]) for k, v in ev.terms.items()},
        "flagged": bool(ev.flagged[0]), "fell": bool(tr.fell[0]), "diverged": bool(tr.diverged[0]),
        "fail_step": int(tr.fail_step[0]), "reason": tr.reason[0], "steps": tr.n_steps,
        "gait": {"max_hip_height_m": float(base[:, 1].max()), "peak_abs_pitch_rad": float(np.abs(base[:, 2]).max()),
                 "x_drift_m": float(base[-1, 0] - base[0, 0]), "stance_fraction": float(tr.contact[0, real[1:]].mean())},
        "frames": len(frames), "frame_stride_steps": stride, "gif_fps": 1.0 / (stride * dt),
        "size": [int(cfg.width), int(cfg.height)], "gl": backend,
        "files": {"gif": str(gif), "timeseries": str(png), "run_dir": str(run_dir)},
        "versions": versions(), "git_commit": git_commit(), "end_time": now_iso(),
    }
    write_json(run_dir / "summary.json", summary)
    log.info("%s %s: fitness %.4g%s; %d frames (%s) -> %s", objective.name, summary["design"], ev.fitness[0],
             f" ({tr.reason[0]})" if tr.reason[0] else "", len(frames), backend, run_dir)
    return summary


def _retry_with_osmesa(run_dir: Path, egl_error: str) -> int:
    """A fresh process with MUJOCO_GL=osmesa (the GL backend is fixed when mujoco is imported)."""
    drop = ("hydra.run.dir=", "gl=", "+gl=", "++gl=", "overwrite=")
    args = [a for a in sys.argv[1:] if not a.startswith(drop)]
    env = dict(os.environ, MUJOCO_GL="osmesa", PYOPENGL_PLATFORM="osmesa", **{EGL_ERROR_ENV: egl_error})
    print(f"surge-bench: EGL rendering failed ({egl_error}); retrying with OSMesa", file=sys.stderr, flush=True)
    claims.release(run_dir)  # the folder goes to the retry (it would refuse a folder whose owner is alive)
    cmd = [sys.executable, "-m", "mups_tools.render", *args, f"hydra.run.dir='{run_dir}'", "gl=osmesa",
           "overwrite=true"]  # the folder of this failed attempt
    return subprocess.run(cmd, env=env).returncode


def render_tool(cfg: DictConfig, run_dir: Path) -> None:
    """:func:`render`, retried with OSMesa when EGL fails (a config error: one line, exit 2, by the entry)."""
    hc = HydraConfig.get()
    try:
        render(cfg, run_dir)
    except RenderError as exc:
        msg = str(exc)
        first = os.environ.get(EGL_ERROR_ENV)
        if first is None and msg.startswith("MUJOCO_GL=egl") and hc.mode == RunMode.RUN and "'" not in str(run_dir):
            sys.exit(_retry_with_osmesa(run_dir, msg))
        tried = f"{first}; {msg}" if first else msg
        print(f"surge-bench: render error: no OpenGL backend could render offscreen ({tried}). EGL needs a GPU "
              f"driver or Mesa's libEGL; OSMesa needs `apt-get install libosmesa6`; choose with gl=egl|osmesa "
              f"or MUJOCO_GL", file=sys.stderr)
        sys.exit(3)


cli = hydra_entry("render", render_tool, allocation_threads=False)


if __name__ == "__main__":
    cli()
