# the mm-envs BenchMARL task random2 (mm_envs.rl.benchmarl.MMParkingTask.RANDOM2): EnvConfig keywords,
# DEFAULT_CONFIG; any other EnvConfig keyword is a task override (docs/environments.md)
action_mode: residual
