# python -m mups_tools.render [objective=mups] [design=[9040,0.1196,0.1115,0.0236]]
# One design's rollout on the objective's own simulator -> rollout.gif (offscreen MuJoCo render),
# timeseries.png (hip height, pitch, knee, spring torque, motor torques, contact), summary.json.
defaults:
  - objective: mups
  - _self_

design: null        # physical values of the objective's ACTIVE parameters, in its order
                    # (mups: k_s, l_0, l_r, l_c; mups_slice: k_s, l_0); null = the objective's x0
steps: null         # control steps of the rollout (null = objective.n_steps); fitness is for these steps
max_frames: null    # cap on the GIF's frames (null = the whole rollout)
fps: 25             # GIF frame rate: every round(50 / fps)-th 50 Hz control step, played in real time
width: 480
height: 360
overlay: true       # time and fall status written onto the frames
show_target: true   # a faint line at the hip's target height (objective.cost.z_des); visual only
camera:             # free camera, a side view of the x-z (gantry) plane
  track: true       # lookat x follows the hip (the floor's checker shows the motion)
  lookat: [0.0, 0.0, 0.30]   # m; x is ignored while tracking
  distance: 1.3     # m
  azimuth: 90.0     # deg; 90 looks along +y: the x-z plane face-on, +x to the right
  elevation: -16.0  # deg
gl: egl             # MUJOCO_GL backend: egl | osmesa | glfw; the environment's MUJOCO_GL wins if set.
                    # If EGL fails the run is retried once with osmesa (apt-get install libosmesa6).

overwrite: false   # true: replace an existing hydra.run.dir (default: refuse; surge_bench/run_dir.py)

hydra:
  job:
    name: render   # log file name (the entry is surge_bench.cli.hydra_entry)
  callbacks:
    run_dir_guard:   # claims the run folder before Hydra writes; refuses reuse
      _target_: surge_bench.run_dir.RunDirGuard
  run:
    dir: outputs/render/${now:%Y-%m-%d_%H-%M-%S}_${hydra:runtime.choices.objective}_${surge_bench.uid:}
  help:
    app_name: surge-bench-render
    header: |
      surge-bench-render (python -m mups_tools.render): one design's rollout on the objective's own simulator ->
      rollout.gif (offscreen MuJoCo render), timeseries.png and summary.json in outputs/render/<time>_<objective>/.
      Usage: surge-bench-render [objective=mups] ['design=[9040,0.1196,0.1115,0.0236]'] [width=480] [height=360] [key=value ...]
    footer: |-
      Powered by Hydra (https://hydra.cc); --hydra-help lists Hydra's own options. objective_base/ holds
      shared bases of objective configs, not a choice.
