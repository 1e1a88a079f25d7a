# The seed sweep behind the shipped single-robot policy
# (baselines/checkpoints/sac_residual_wrapped_random1.zip, docs/results.md "Shipped policy"):
# residual SAC on MMParkingRandom-v1 with baselines/hyperparams/sac.yml as it is (at most
# 4M env steps and 30 min per trial, validation every 100k steps on 100 random1 starts of
# suite seed 1), seeds 0-5, one CPU per trial. Then the six best models are benchmarked on
# the held-out suite (seed 0, 100 episodes) as one configuration, aggregated over seeds,
# beside the LbCS.
#
#   mm-envs sweep baselines/sweeps/sac_residual_wrapped_random1.yml
#
# A trial that reaches 4M steps inside its time limit (4200 env steps/s or more, a free
# core) is deterministic: the same seed gives the same validation and weights. On 2 cores
# with 2 trials at a time the sweep takes about 1.5 h; on a cluster every trial runs at once.
name: sac_residual_wrapped_random1
backend: sb3
algo: sac
env: MMParkingRandom-v1
residual: true
seeds: [0, 1, 2, 3, 4, 5]
trial_cpus: 1
benchmark:
  episodes: 100
  seed: 0
  baselines: [lyapunov, lyapunov-wrapped]
