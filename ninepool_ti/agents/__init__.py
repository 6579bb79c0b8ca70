"""Players, looked up by name: ``get_agent("greedy")``, or by a spec with options:
``make_agent("greedy:sweep=true,top=8")``.

An agent has ``decide(state, table, rng) -> Decision`` and ``place(state, table, rng) -> xy``
(ball in hand). Agents register themselves with ``@register("name")``.
"""

from __future__ import annotations

from ..errors import ConfigError
from .base import Agent, Decision

_REGISTRY: dict = {}


def register(name: str):
    def deco(cls):
        _REGISTRY[name] = cls
        cls.name = name
        return cls

    return deco


def get_agent(name: str, **kw) -> Agent:
    """An agent instance by registry name (extra keyword arguments go to its constructor).

    The learned agent ``rl`` lives in ``learn`` (torch) and registers itself when ``learn.agent``
    is imported (the CLI does that for ``--agent rl``); nothing here imports ``learn``."""
    _load_builtin()
    if name not in _REGISTRY:
        hint = " (import learn.agent to register it)" if name == "rl" else ""
        raise ConfigError(f"unknown agent {name!r}{hint}; choose one of {names()}")
    return _REGISTRY[name](**kw)


def parse_spec(spec: str):
    """``"name"`` or ``"name:key=value,key=value"`` -> ``(name, kwargs)``; values are read as
    JSON where they parse (``true``, ``8``, ``0.3``), else kept as strings (``fastfiz``)."""
    import json

    name, _, rest = str(spec).partition(":")
    kw = {}
    for item in filter(None, rest.split(",")):
        key, eq, value = item.partition("=")
        if not eq or not key:
            raise ConfigError(f"agent option {item!r} in {spec!r} must be key=value")
        try:
            kw[key] = json.loads(value)
        except json.JSONDecodeError:
            kw[key] = value
    return name, kw


PLANS_FOR_NOISE = ("greedy", "mcts")  # agents that replay their candidates under the noise


def make_agent(spec: str, noise=None, **defaults) -> Agent:
    """``get_agent`` from a spec (``parse_spec``); ``defaults`` fill options the spec leaves
    out, and so does ``noise`` (the execution noise the shots will meet) for the agents that
    plan for it. An option the agent does not take is a ``ConfigError`` that lists the ones
    it does."""
    import inspect

    name, kw = parse_spec(spec)
    if name in PLANS_FOR_NOISE and noise not in (None, "none"):
        defaults = {"noise": noise, **defaults}
    for k, v in defaults.items():
        kw.setdefault(k, v)
    _load_builtin()
    cls = _REGISTRY.get(name)
    if cls is not None:
        sig = inspect.signature(cls.__init__).parameters
        params = [p for p in sig if p != "self"]
        bad = sorted(set(kw) - set(params))
        if bad and not any(p.kind is p.VAR_KEYWORD for p in sig.values()):
            raise ConfigError(
                f"agent {name!r} has no option {', '.join(map(repr, bad))}; it takes "
                + ", ".join(params)
            )
        for key, value in kw.items():
            default = sig[key].default if key in sig else None
            _check_option(name, key, value, default)
    return get_agent(name, **kw)


def _check_option(agent: str, key: str, value, default) -> None:
    """An option must have its default's type (a bool for a bool, a number for a number)."""
    if isinstance(default, bool):
        ok = isinstance(value, bool)
        want = "true or false"
    elif isinstance(default, int):
        ok = isinstance(value, int) and not isinstance(value, bool)
        want = "an integer"
    elif isinstance(default, float):
        ok = isinstance(value, (int, float)) and not isinstance(value, bool)
        want = "a number"
    else:
        return  # None or a string default: the agent checks the value itself
    if not ok:
        raise ConfigError(f"agent {agent!r} option {key!r} must be {want}, not {value!r}")


def names() -> list:
    _load_builtin()
    return sorted(_REGISTRY)


def _load_builtin():
    from . import greedy, mcts, random_agent  # noqa: F401


__all__ = ["Agent", "Decision", "register", "get_agent", "make_agent", "names", "parse_spec"]
