"""The Hydra configs of the BenchMARL tasks (``task/mm_envs/<scenario>.yaml``), a package so that
Hydra finds them as ``pkg://mm_envs.rl.benchmarl_conf`` (:mod:`mm_envs.rl.benchmarl_hydra`)."""
