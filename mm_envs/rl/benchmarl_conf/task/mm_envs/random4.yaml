# the mm-envs BenchMARL task random4 (mm_envs.rl.benchmarl.MMParkingTask.RANDOM4): EnvConfig keywords,
# DEFAULT_CONFIG; any other EnvConfig keyword is a task override (docs/environments.md)
action_mode: residual
