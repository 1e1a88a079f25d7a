"""The package's own exception types that report a user's mistake, for the command lines
(``mm-envs``, ``python -m baselines.train``): one message and exit code 2, never a traceback.

Standard library only, and lazy: a type is looked up only if its module has been loaded, so an
error path never imports numba (an exception of a module that was never imported cannot have
been raised).
"""

from __future__ import annotations

import sys

__all__ = ["loaded_user_errors"]

# (module, type): a bad scenario, a failed integration, a missing extra
_USER_ERRORS = (
    ("mm_envs.scenario", "ScenarioError"),
    ("mm_envs.core.integrator", "IntegrationError"),
    ("mm_envs.core._extras", "MissingExtraError"),
)


def loaded_user_errors() -> tuple[type[BaseException], ...]:
    """The package's user-error types whose modules are loaded."""
    kinds = (getattr(sys.modules.get(m), n, None) for m, n in _USER_ERRORS)
    return tuple(k for k in kinds if k is not None)
