# RLlib APPO (mm-envs train --backend rllib --algo appo): asynchronous PPO with V-trace,
# env runners sampling while the learner updates; keys as in rllib_ppo.yml.
mm_parking_v1:
  scenario: random2
  total_timesteps: 20000000
  time_limit_s: 3600
  eval_every: 200000
  eval_episodes: 100
  env_config:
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
    num_env_runners: 1
    num_envs_per_env_runner: 8
  training:
    lr: 3.0e-4
    gamma: 0.99
    train_batch_size_per_learner: 2000
    clip_param: 0.2
    entropy_coeff: 0.0
    vf_loss_coeff: 0.5
  model:
    fcnet_hiddens: [128, 128]
    fcnet_activation: tanh
