# DAgger: one single-robot specialist per bay, distilled into the shared multi-robot policy
# (baselines/train/distill.py; issue 25, route 1). Keyed by env id, as sac.yml; --residual only
# (the teachers are residual SAC policies), so every setting sits in the residual keys.
mm_parking_v1:
  env_kwargs: {}
  residual_env_kwargs:  # the student's env: the shared SAC preset's (sac.yml mm_parking_v1)
    scenario: [random1, random2, random4]
    neighbour_slots: 3
    reward_weights: {progress: 0.5, progress_offset: 0.01, guide: 1.0, parking: 20.0, violation: 20.0, effort: 0.05}
    action_scale: [1.0, 30.0, 0.6, 0.6]
    action_deadband: 0.1
    speed_guard: 0.2
    wrap_heading: always
    integrator_rtol: 1.0e-4
  residual_overrides:
    # the teacher of robot i of each scenario: a suite (a specialist the run trains: a
    # single-robot residual SAC on that bay alone, the specialist settings below), a checkpoint
    # (a .zip, or a shipped one by name), or CHECKPOINT@SUITE (a checkpoint that drives SUITE's
    # bay, and through a quarter turn every bay the turn maps onto it). The default: on each bay
    # the shipped policy that parks most validation starts there (suite seed 1, 100 each):
    # random1's specialist on random1's bay, also random2's mm1 (79%); the policy trained on
    # new layouts on random2's mm2 (68%), and on random4's mm3 (70%; 45-60% on the other three
    # bays), turned onto each bay of random4 (docs/results.md)
    teachers:
      random1: [sac_residual_wrapped_random1]
      random2: [sac_residual_wrapped_random1, "sac_residual_layouts1@random2[mm2]"]
      random4:
        - "sac_residual_layouts1@random4[mm3]"
        - "sac_residual_layouts1@random4[mm3]"
        - "sac_residual_layouts1@random4[mm3]"
        - "sac_residual_layouts1@random4[mm3]"
    specialist:  # a suite's specialist: mm-envs train --algo sac --env MMParkingRandom-v1 --scenario SUITE, and
      time_limit_s: 1800  # [s] each (the single-robot preset's)
      eval_every: 100000  # env steps; 100 validation starts of the specialist's suite (suite seed 1)
      eval_episodes: 100
    specialist_workers: 2  # the machine's two cores
    n_envs: 16  # envs of each scenario of the mix: 112 agent slots
    n_timesteps: 10000000  # agent steps: the run's budget (its CPU time: docs/results.md)
    time_limit_s: 3600  # [s], the specialists included
    policy_kwargs: "dict(net_arch=[256, 256], log_std_init=-2.0)"
    beta0: 1.0  # round 0: the teachers drive; then the share halves every round
    beta_decay: 0.5
    round_steps: 224000  # agent steps per round (2000 env steps of the 112 slots)
    buffer_size: 3000000  # the newest rows of the aggregated dataset
    batch_size: 1024
    gradient_steps: 1000  # Adam steps after each round
    learning_rate: 1.0e-3
    eval_every: 2000000  # agent steps; 50 validation starts of each scenario (suite seed 1)
    eval_episodes: 50
