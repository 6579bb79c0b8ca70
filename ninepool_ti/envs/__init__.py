"""Gymnasium environments (``pip install ninepool[gym]``): importing this package registers
``ninepool/NineBallRunOut-v0``, the paper's run-out protocol (``envs/runout.py`` documents the
spaces, rewards, seeding and autoreset)::

    import gymnasium as gym
    import ninepool_ti.envs  # noqa: F401  (registers the environment)

    env = gym.make("ninepool/NineBallRunOut-v0", noise="fastfiz", observation="balls")
    envs = gym.make_vec("ninepool/NineBallRunOut-v0", num_envs=1024,
                        vectorization_mode="vector_entry_point")

``gym.make("ninepool_ti.envs:ninepool/NineBallRunOut-v0")`` imports this package itself.
Gymnasium 1.x loads no plugins through entry points, so an import is what registers it. The
rest of ninepool never imports this package, so it needs no gymnasium.
"""

try:
    import gymnasium  # optional heavy dependency: the ``gym`` extra
except ImportError as e:  # pragma: no cover - depends on the installation
    raise ImportError("ninepool_ti.envs needs gymnasium >= 1.0: pip install 'ninepool[gym]'") from e

from ninepool_ti.envs.core import OBSERVATIONS, Engine, Options, parse_options
from ninepool_ti.envs.runout import NineBallRunOutEnv, NineBallRunOutVectorEnv

ENV_ID = "ninepool/NineBallRunOut-v0"


def register_envs() -> None:
    """Register ``ENV_ID`` with Gymnasium (once; importing this package does it)."""
    if ENV_ID in gymnasium.registry:
        return
    gymnasium.register(
        id=ENV_ID,
        entry_point="ninepool_ti.envs.runout:NineBallRunOutEnv",
        vector_entry_point="ninepool_ti.envs.runout:NineBallRunOutVectorEnv",
    )


register_envs()

__all__ = [
    "ENV_ID",
    "register_envs",
    "NineBallRunOutEnv",
    "NineBallRunOutVectorEnv",
    "Engine",
    "Options",
    "parse_options",
    "OBSERVATIONS",
]
