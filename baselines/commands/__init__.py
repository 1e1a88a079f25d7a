"""The lab's commands of ``mm-envs`` (:mod:`mm_envs.cli`): each module holds a command's
flags (``add_arguments``) and its ``run``, which imports the module doing the work only
when the command runs, so that building the parser imports neither numba nor torch."""
