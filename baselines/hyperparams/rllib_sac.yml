# RLlib SAC (mm-envs train --backend rllib --algo sac): off-policy, a multi-agent episode
# replay buffer shared by every robot; keys as in rllib_ppo.yml.
mm_parking_v1:
  scenario: random2
  total_timesteps: 5000000
  time_limit_s: 3600
  eval_every: 100000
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
    num_envs_per_env_runner: 4
  training:
    actor_lr: 3.0e-4
    critic_lr: 3.0e-4
    alpha_lr: 3.0e-4
    gamma: 0.99
    tau: 0.005
    initial_alpha: 0.01
    train_batch_size_per_learner: 256
    num_steps_sampled_before_learning_starts: 5000
    replay_buffer_config: {type: MultiAgentEpisodeReplayBuffer, capacity: 500000}
  model:
    fcnet_hiddens: [128, 128]
