# the mm-envs BenchMARL task random1 (mm_envs.rl.benchmarl.MMParkingTask.RANDOM1): EnvConfig keywords,
# DEFAULT_CONFIG; any other EnvConfig keyword is a task override (docs/environments.md)
action_mode: residual
