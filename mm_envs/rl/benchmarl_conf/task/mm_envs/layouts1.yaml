# the mm-envs BenchMARL task layouts1 (mm_envs.rl.benchmarl.MMParkingTask.LAYOUTS1, a layout family: a new training layout at every reset): EnvConfig keywords,
# DEFAULT_CONFIG; any other EnvConfig keyword is a task override (docs/environments.md)
action_mode: residual
