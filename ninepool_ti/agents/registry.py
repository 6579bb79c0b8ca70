"""The agent registry: players by name (``get_agent("greedy")``) or by a spec with options
(``make_agent("greedy:sweep=true,top=8")``).

Built-in agents register with ``@register("name")``; another package adds its own through the
``ninepool.agents`` entry-point group (``learn`` registers ``rl`` that way), loaded the first
time a name is looked up.
"""

from __future__ import annotations

import functools
import inspect
import json
import math
from importlib.metadata import entry_points

from ninepool_ti.agents.base import Agent
from ninepool_ti.errors import ConfigError
from ninepool_ti.physics.noise import is_noisy

ENTRY_POINT_GROUP = "ninepool.agents"
_REGISTRY: dict = {}


def register(name: str):
    def deco(cls):
        _REGISTRY[name] = cls
        cls.name = name
        return cls

    return deco


def get_agent(name: str, **kw) -> Agent:
    """An agent instance by registry name (extra keyword arguments go to its constructor).

    Agents of other packages (``rl``, from ``learn``) are found through the ``ninepool.agents``
    entry-point group and imported when first asked for."""
    cls = _lookup(name)
    if cls is None:
        raise ConfigError(f"unknown agent {name!r}; choose one of {names()}")
    return cls(**kw)


def parse_spec(spec: str):
    """``"name"`` or ``"name:key=value,key=value"`` -> ``(name, kwargs)``; values are read as
    JSON where they parse (``true``, ``8``, ``0.3``), else kept as strings (``fastfiz``)."""
    name, colon, rest = str(spec).partition(":")
    if colon and name and not rest.strip(", "):
        raise ConfigError(f"agent {spec!r}: no options after ':' (give {name}:key=value or {name})")
    kw = {}
    for item in filter(None, rest.split(",")):
        key, eq, value = item.partition("=")
        if not eq or not key:
            raise ConfigError(f"agent option {item!r} in {spec!r} must be key=value")
        if key in kw:
            raise ConfigError(f"agent option {key!r} is given twice in {spec!r}")
        try:
            kw[key] = json.loads(value)
        except json.JSONDecodeError:
            kw[key] = value
    return name, kw


def make_agent(spec: str, noise=None, **defaults) -> Agent:
    """``get_agent`` from a spec (``parse_spec``); ``defaults`` fill options the spec leaves
    out, and so does ``noise`` (the execution noise the shots will meet) for the agents that
    plan for it. An option the agent does not take is a ``ConfigError`` that lists the ones
    it does."""
    name, kw = parse_spec(spec)
    given = set(kw)  # the options the spec itself names
    cls = _lookup(name)
    if getattr(cls, "plans_for_noise", False) and is_noisy(noise):
        defaults = {"noise": noise, **defaults}
    for k, v in defaults.items():
        kw.setdefault(k, v)
    if cls is not None:
        sig, any_key = _options(cls)
        params = [p for p in sig if p != "self"]
        bad = sorted(set(kw) - set(params))
        if bad and not any_key:
            listed = ", ".join(params) if params else "none"
            raise ConfigError(
                f"agent {name!r} has no option {', '.join(map(repr, bad))}; it takes {listed}"
            )
        hidden = sorted(given & set(getattr(cls, "python_only", ())))
        if hidden:
            raise ConfigError(
                f"agent {name!r} option {hidden[0]!r} takes a Python object: give it in code, "
                "not in a spec"
            )
        for key, value in kw.items():
            default = sig[key].default if key in sig else None
            _check_option(name, key, value, default)
    try:
        return get_agent(name, **kw)
    except ValueError as e:  # a setting the agent's search refuses (SearchConfig's checks)
        raise ConfigError(f"agent {name!r}: {e}") from None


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
        ok = ok and math.isfinite(value)
        want = "a finite number"
    else:
        return  # None or a string default: the agent checks the value itself
    if not ok:
        raise ConfigError(f"agent {agent!r} option {key!r} must be {want}, not {shown(value)}")


def shown(value) -> str:
    """An option's value as the user wrote it in a spec: true, false and null as JSON has
    them (repr's True would not parse back), anything else as repr."""
    return json.dumps(value) if isinstance(value, bool) or value is None else repr(value)


def _options(cls):
    """The parameters of agent class ``cls``'s ``__init__`` and whether it takes any keyword
    (``**kw``). A class without an ``__init__`` of its own takes none (object's takes *args)."""
    if cls.__init__ is object.__init__:
        return {}, False
    sig = inspect.signature(cls.__init__).parameters
    return sig, any(p.kind is p.VAR_KEYWORD for p in sig.values())


def takes(name: str, option: str) -> bool:
    """Whether the agent registered as ``name`` takes ``option`` (True for an unknown name,
    left to ``make_agent`` to refuse, and for an agent that takes any keyword)."""
    cls = _lookup(name)
    if cls is None:
        return True
    sig, any_key = _options(cls)
    return option in sig or any_key


def names() -> list:
    return sorted(set(_REGISTRY) | set(_plugins()))


@functools.lru_cache(maxsize=None)
def _plugins() -> dict:
    """The agents other packages declare, by name (entry points, read once; not yet loaded)."""
    return {ep.name: ep for ep in entry_points(group=ENTRY_POINT_GROUP)}


def _lookup(name: str):
    """The class registered as ``name``, importing its plugin first if need be (or None)."""
    ep = _plugins().get(name)
    if name not in _REGISTRY and ep is not None:
        try:
            cls = ep.load()
        except ImportError as e:
            raise ConfigError(f"agent {name!r} cannot be loaded ({ep.value}): {e}") from None
        if name not in _REGISTRY:
            register(name)(cls)
    return _REGISTRY.get(name)
