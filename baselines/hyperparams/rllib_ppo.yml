# RLlib PPO (mm-envs train --backend rllib --algo ppo), keyed by env id: one module
# "shared" for every robot of mm_parking_v1 (parameter sharing), new API stack.
# `env_config`: EnvConfig keywords (the residual settings of the SB3 shared SAC,
# baselines/hyperparams/sac.yml mm_parking_v1); `env_runners`: AlgorithmConfig.env_runners
# keywords; `training`: PPOConfig.training keywords; `model`: the RLModuleSpec model_config.
# Steps are env steps (one step of every robot of one env), RLlib's count.
mm_parking_v1:
  scenario: random2  # --scenario: any bundled scenario
  total_timesteps: 20000000  # the time limit ends the run
  time_limit_s: 3600  # [s], setup and validation included
  eval_every: 200000  # env steps; 100 validation starts (suite seed 1)
  eval_episodes: 100
  env_config: &residual
    action_mode: residual
    time_limit: 40.0
    neighbour_slots: 3
    reward_weights: {progress: 0.5, progress_offset: 0.01, guide: 1.0, parking: 20.0, violation: 20.0, effort: 0.05}
    action_scale: [1.0, 30.0, 0.6, 0.6]
    action_deadband: 0.1
    speed_guard: 0.2
    wrap_heading: always
    integrator_rtol: 1.0e-4  # training only: validation and the benchmark run at the default 1e-7
  env_runners:
    num_env_runners: 1  # --num-env-runners; one CPU each
    num_envs_per_env_runner: 8  # --n-envs
  training:
    lr: 3.0e-4
    gamma: 0.99
    lambda_: 0.95
    train_batch_size_per_learner: 8000
    minibatch_size: 1000
    num_epochs: 10
    clip_param: 0.2
    entropy_coeff: 0.0
    vf_clip_param: 100.0
  model:
    fcnet_hiddens: [128, 128]
    fcnet_activation: tanh
