# BenchMARL MASAC per scenario (mm-envs train --backend benchmarl --algo masac --scenario S):
# one actor shared by every robot, a centralised critic Q(state, every action).
# `task`: EnvConfig keywords of the BenchMARL task (the residual settings of the SB3
# shared SAC, baselines/hyperparams/sac.yml mm_parking_v1); `experiment`, `algorithm`,
# `model`: fields of BenchMARL's ExperimentConfig, MasacConfig and MlpConfig over their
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
    off_policy_collected_frames_per_batch: 4000
    off_policy_n_envs_per_worker: 20
    off_policy_n_optimizer_steps: 250
    off_policy_train_batch_size: 256
    off_policy_memory_size: 500000
    off_policy_init_random_frames: 0
  algorithm:
    # start near the LbCS: BenchMARL's defaults (initial std 1, entropy weight 1) drove
    # the residual to random exploration at 30 rad/s^2 on w1, and the first run's
    # deterministic policy parked no robot from 400k frames on (docs/results.md)
    scale_mapping: biased_softplus_0.1
    alpha_init: 0.01
  model:
    num_cells: [128, 128]
    activation_class: torch.nn.ReLU

# the same settings on the four-robot task
random4: *default

# and on the layout families (a new layout at every reset, training layouts only; docs/scenarios.md)
layouts2: *default
layouts4: *default
