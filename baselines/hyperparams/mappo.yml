# BenchMARL MAPPO per scenario (mm-envs train --backend benchmarl --algo mappo --scenario S):
# one actor shared by every robot, a centralised critic V(state).
# `task`: EnvConfig keywords of the BenchMARL task (the residual settings of the SB3
# shared SAC, baselines/hyperparams/sac.yml mm_parking_v1); `experiment`, `algorithm`,
# `model`: fields of BenchMARL's ExperimentConfig, MappoConfig and MlpConfig over their
# YAML defaults. Frames are steps of one env (n agent steps each).
random2: &default
  time_limit_s: 3600  # [s], setup and validation included
  eval_every: 200000  # frames; 100 validation starts (suite seed 1)
  eval_episodes: 100
  task:
    action_mode: residual
    time_limit: 40.0
    neighbour_slots: 3
    reward_weights: {progress: 0.5, progress_offset: 0.01, guide: 1.0, parking: 20.0, violation: 20.0, effort: 0.05}
    action_scale: [1.0, 30.0, 0.6, 0.6]
    action_deadband: 0.1
    speed_guard: 0.2
    wrap_heading: always
    integrator_rtol: 1.0e-4  # training only: validation and the benchmark run at the default 1e-7
  experiment:
    max_n_frames: 20000000  # the time limit ends the run
    gamma: 0.99
    lr: 3.0e-4
    on_policy_collected_frames_per_batch: 8000
    on_policy_n_envs_per_worker: 20
    on_policy_n_minibatch_iters: 10
    on_policy_minibatch_size: 1000
  algorithm:
    lmbda: 0.95
  model:
    num_cells: [128, 128]
    activation_class: torch.nn.Tanh

# the same settings on the four-robot task
random4: *default

# and on the layout families (a new layout at every reset, training layouts only; docs/scenarios.md)
layouts2: *default
layouts4: *default
