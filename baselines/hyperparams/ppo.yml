# PPO hyperparameters per env id (rl-baselines3-zoo style). `env_kwargs` go to the env
# (any field of mm_envs.envs.config.EnvConfig), `residual_env_kwargs` too but only with
# --residual; `policy_kwargs` is a Python expression.
MMParkingRandom-v1:
  n_envs: 16
  n_timesteps: 2500000
  policy: MlpPolicy
  n_steps: 256
  batch_size: 1024
  n_epochs: 10
  gamma: 0.995
  gae_lambda: 0.95
  learning_rate: 3.0e-4
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs: "dict(net_arch=dict(pi=[128, 128], vf=[128, 128]), log_std_init=-0.5)"
  env_kwargs:
    time_limit: 40.0
    reward_weights: {progress: 1.0, parking: 50.0, violation: 50.0, effort: 0.01}
  # added to env_kwargs with --residual only: the residual's authority, 30% of the
  # default acceleration limits (5, 10, 2, 2)
  residual_env_kwargs:
    action_scale: [1.5, 3.0, 0.6, 0.6]
    # the integrator's tolerance in training: a third of the right-hand-side evaluations per
    # interval; validation and the benchmark run at the default 1e-7 (docs/environments.md)
    integrator_rtol: 1.0e-4

MMParking-v1:
  n_envs: 8
  n_timesteps: 2000000
  policy: MlpPolicy
  n_steps: 256
  batch_size: 512
  n_epochs: 10
  gamma: 0.995
  gae_lambda: 0.95
  learning_rate: 3.0e-4
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: "dict(net_arch=dict(pi=[128, 128], vf=[128, 128]), log_std_init=-1.0)"
  env_kwargs:
    time_limit: 60.0
    reward_weights: {progress: 1.0, parking: 20.0, violation: 20.0, effort: 0.01}
  residual_env_kwargs:
    action_scale: [1.5, 3.0, 0.6, 0.6]
    integrator_rtol: 1.0e-4


# the multi-agent ParallelEnv (one slot per agent, one shared policy); pass --scenario
mm_parking_v1:
  n_envs: 4
  n_timesteps: 2000000
  policy: MlpPolicy
  n_steps: 256
  batch_size: 512
  n_epochs: 10
  gamma: 0.995
  gae_lambda: 0.95
  learning_rate: 3.0e-4
  policy_kwargs: "dict(net_arch=dict(pi=[128, 128], vf=[128, 128]), log_std_init=-1.0)"
  env_kwargs:
    scenario: random2
    time_limit: 40.0
    reward_weights: {progress: 1.0, parking: 20.0, violation: 20.0, effort: 0.01}
  residual_env_kwargs:
    action_scale: [1.5, 3.0, 0.6, 0.6]
    integrator_rtol: 1.0e-4
