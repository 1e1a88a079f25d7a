# SAC hyperparameters per env id (rl-baselines3-zoo style). `env_kwargs` go to the env
# (any field of mm_envs.envs.config.EnvConfig); `policy_kwargs` is a Python expression.
MMParkingRandom-v1:
  n_envs: 8
  n_timesteps: 300000
  policy: MlpPolicy
  learning_rate: 3.0e-4
  buffer_size: 300000
  batch_size: 256
  learning_starts: 5000
  gamma: 0.99
  tau: 0.005
  train_freq: 8
  gradient_steps: 2
  ent_coef: auto
  policy_kwargs: "dict(net_arch=[128, 128], log_std_init=-2.0)"
  env_kwargs:
    time_limit: 40.0
    reward_weights: {progress: 1.0, parking: 20.0, violation: 20.0, effort: 0.01}
  residual_env_kwargs:  # with --residual (they override env_kwargs)
    # the residual needs authority: the LbCS damps rates with delta = 15 1/s, so a residual
    # acceleration r moves a rate by only about r / 15; 30 rad/s^2 on w1 lets it steer
    reward_weights: {progress: 0.5, progress_offset: 0.01, guide: 1.0, parking: 20.0, violation: 20.0, effort: 0.05}
    action_scale: [1.0, 30.0, 0.6, 0.6]
    action_deadband: 0.1
    speed_guard: 0.2
    # the heading within pi of its target: the LbCS turns the short way round, L still never
    # increases (docs/environments.md, wrap_heading)
    wrap_heading: always
    # the integrator's tolerance in training: a third of the right-hand-side evaluations per
    # interval; validation and the benchmark run at the default 1e-7 (docs/environments.md)
    integrator_rtol: 1.0e-4
  residual_overrides:  # with --residual: train up to 30 min of wall time, keep the best validated policy
    n_timesteps: 4000000  # constant learning rate, so this only caps the run
    time_limit_s: 1800  # [s], setup and validation included
    eval_every: 100000  # env steps; 100 validation starts (suite seed 1), about 4 s each time


MMParking-v1:
  n_envs: 8
  n_timesteps: 300000
  policy: MlpPolicy
  learning_rate: 3.0e-4
  buffer_size: 300000
  batch_size: 256
  learning_starts: 5000
  gamma: 0.99
  train_freq: 8
  gradient_steps: 2
  policy_kwargs: "dict(net_arch=[128, 128], log_std_init=-2.0)"
  env_kwargs:
    time_limit: 60.0
    reward_weights: {progress: 1.0, parking: 20.0, violation: 20.0, effort: 0.01}
  residual_env_kwargs:
    action_scale: [1.5, 3.0, 0.6, 0.6]
    integrator_rtol: 1.0e-4


# the multi-agent env: one shared policy for every robot (slot = agent), through the
# batched adapter. With --residual it trains on a mix of robot counts and bays: n_envs
# envs of each of random1, random2 and random4 (7 n_envs slots), every agent seeing K = 3
# neighbour blocks (empty ones where there are fewer robots), so one network serves
# 1 to 4 robots (and more, seeing the 3 nearest).
# Exploration (the override in the README; untrained as a preset): gSDE, a 0.5 s action
# filter and the discounted shaping with the learner's gamma in place of the progress term (from
# scratch: the action filter is a policy option the warm start's policy lacks):
#   --hyperparams warm_start=null use_sde=true sde_sample_freq=8 env_kwargs.action_filter=0.5
#     env_kwargs.reward_weights.progress=0 env_kwargs.reward_weights.shaping=0.5
mm_parking_v1:
  n_envs: 4
  n_timesteps: 300000
  policy: MlpPolicy
  learning_rate: 3.0e-4
  buffer_size: 300000
  batch_size: 256
  learning_starts: 5000
  gamma: 0.99
  train_freq: 8
  gradient_steps: 2
  policy_kwargs: "dict(net_arch=[128, 128], log_std_init=-2.0)"
  env_kwargs:
    scenario: random2
    time_limit: 40.0
    reward_weights: {progress: 1.0, parking: 20.0, violation: 20.0, effort: 0.01}
  residual_env_kwargs:  # with --residual: the single-robot residual settings of MMParkingRandom-v1
    scenario: [random1, random2, random4]
    neighbour_slots: 3
    reward_weights: {progress: 0.5, progress_offset: 0.01, guide: 1.0, parking: 20.0, violation: 20.0, effort: 0.05}
    action_scale: [1.0, 30.0, 0.6, 0.6]
    action_deadband: 0.1
    speed_guard: 0.2
    wrap_heading: always
    integrator_rtol: 1.0e-4
    # the staged LbCS (docs/model.md, section 5): each robot led to a waypoint before its bay's
    # mouth, 6 m where the bay's surroundings allow it, else 4.5 or 3 m, then to its target;
    # from scratch (a policy option the shipped single-robot policies lack)
    approach_waypoint: [6.0, 4.5, 3.0]
    # routed: a robot whose straight leg to its waypoint passes a bay line is led round the
    # line's end first (random4's robots behind a bay wall, docs/results.md)
    approach_route: true
  residual_overrides:
    # issue 25: 16 envs of each scenario (112 agent slots), batch 1024 at a replay ratio of 2.3
    # (one update per 4 x 112 agent steps), gamma 0.995 (docs/results.md)
    warm_start: null
    # the entropy coefficient from 0.01, not SB3's 1.0: from 1.0 the first 8M agent steps
    # parked nothing on validation while it fell below 1e-3 (docs/results.md)
    ent_coef: auto_0.01
    n_envs: 16
    n_timesteps: 60000000  # agent steps: a cap; the wall-time limit below ends the run
    buffer_size: 2000000
    batch_size: 1024
    learning_starts: 20000
    gamma: 0.995
    train_freq: 4
    gradient_steps: 1
    time_limit_s: 3600  # [s]: about 45M agent steps on one core
    eval_every: 4000000  # agent steps; 50 validation starts of each scenario (suite seed 1)
    eval_episodes: 50
