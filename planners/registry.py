"""Policies by name, and the one parser of policy strings.

A policy string is ``NAME`` or ``NAME:ARG``, split at the first colon:

* ``ga-mpc``, ``mppi``, ``pure-pursuit``, ``nmpc``: ``ARG`` is a comma-separated list of
  ``field=value`` options for the planner's config dataclass (:class:`planners.ga_mpc.GAConfig`,
  :class:`planners.mppi.MPPIConfig`, :class:`planners.pure_pursuit.PurePursuitConfig`,
  :class:`planners.nmpc.NMPCConfig`; ``nmpc`` needs the ``nmpc`` extra), e.g.
  ``ga-mpc:n_pop=100,n_gen=20`` or ``pure-pursuit:lookahead_time=1.2``.
* ``ga-mpc-adaptive``, ``mppi-adaptive``: the same planners with an online friction estimate
  (:mod:`planners.adaptive`); options are the planner's plus the estimator's
  (:class:`planners.estimation.FrictionEstimatorConfig`), e.g.
  ``ga-mpc-adaptive:load_gate=0.2,n_pop=100``.
* ``ppo``: the shipped PPO model; ``ppo:PATH`` / ``sac:PATH``: any SB3 zip. ``ARG`` is the
  path, verbatim (it may contain ``:``, ``=`` and ``,``). SB3 policies take no options.
* a policy of another package, registered under its name in the entry-point group
  :data:`ENTRY_POINT_GROUP` (``NAME`` or ``NAME:field=value,...``), or named by where it is,
  ``MODULE:FACTORY`` or ``MODULE:FACTORY:field=value,...`` (``MODULE`` a dotted module path,
  ``FACTORY`` an attribute of it; a string of that form is read so, before an entry point's name,
  whenever ``FACTORY`` is a dotted name and ``MODULE`` is not one of ours). Either one is a
  :class:`PolicyEntry` (options checked against its config dataclass, as for ours) or a plain
  factory ``factory(context, **options) -> Policy`` (options checked against its signature, values
  as the factory takes them). It is looked up again in each worker process or Ray task, so it must
  be importable there too (installed, or on ``PYTHONPATH``); docs/extending.md §2. A name of ours
  is never replaced by an entry point of the same name.

A value is read as a bool (``true`` / ``false``, any case), else an int (``100``), else a
float (``0.8``, ``1e-3``), else a string. Its type is then checked against the field's
annotation (an int is accepted for a float field and widened), and its range by the
dataclass itself. Fields that hold tuples or nested configs (``input_limits``, ``sigma``,
``weights``) are set from Python only: ``make_policy("ga-mpc", ctx, input_limits=(1.0, 4e3))``.

Errors are ValueErrors naming the policy and the option: an unknown field lists the allowed
ones, a bad value carries the dataclass's own message (``GAConfig.n_pop must be ...``).
The string is the policy's name everywhere downstream (metrics' ``policy`` column, figure
names), so runs with different options stay apart.
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import typing
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from importlib.metadata import EntryPoint, entry_points
from typing import Any, NamedTuple

import numpy as np

from planners.base import Policy
from planners.context import PolicyContext
from planners.extras import missing_extra

RL_ALGORITHMS = ("ppo", "sac")
"""SB3 algorithms of ``ALGORITHM:PATH`` policy strings."""
ENTRY_POINT_GROUP = "ga_drive.policies"
"""Entry-point group in which other packages register policies by name."""
OptionValue = bool | int | float | str


def _ga_mpc_config() -> type:
    from planners.ga_mpc import GAConfig

    return GAConfig


def _ga_mpc(context: PolicyContext, config: Any) -> Policy:
    from planners.ga_mpc import GaMpcPolicy

    return GaMpcPolicy(context, config)


def _mppi_config() -> type:
    from planners.mppi import MPPIConfig

    return MPPIConfig


def _mppi(context: PolicyContext, config: Any) -> Policy:
    from planners.mppi import MppiPolicy

    return MppiPolicy(context, config)


def _pure_pursuit_config() -> type:
    from planners.pure_pursuit import PurePursuitConfig

    return PurePursuitConfig


def _pure_pursuit(context: PolicyContext, config: Any) -> Policy:
    from planners.pure_pursuit import PurePursuitPolicy

    return PurePursuitPolicy(context, config)


def _ga_mpc_adaptive_config() -> type:
    from planners.adaptive import GaMpcAdaptiveConfig

    return GaMpcAdaptiveConfig


def _ga_mpc_adaptive(context: PolicyContext, config: Any) -> Policy:
    from planners.adaptive import GaMpcAdaptivePolicy

    return GaMpcAdaptivePolicy(context, config)


def _mppi_adaptive_config() -> type:
    from planners.adaptive import MppiAdaptiveConfig

    return MppiAdaptiveConfig


def _mppi_adaptive(context: PolicyContext, config: Any) -> Policy:
    from planners.adaptive import MppiAdaptivePolicy

    return MppiAdaptivePolicy(context, config)


def _nmpc_config() -> type:
    from planners.nmpc import NMPCConfig

    return NMPCConfig


def _nmpc(context: PolicyContext, config: Any) -> Policy:
    from planners.nmpc.policy import NmpcPolicy  # needs the nmpc extra (CasADi)

    return NmpcPolicy(context, config)


def _shipped_ppo(context: PolicyContext, config: Any) -> Policy:
    from planners.rl.policy import Sb3Policy, shipped_model_path

    return Sb3Policy.load(shipped_model_path(), context, algorithm="ppo")


class PolicyEntry(NamedTuple):
    """How to build one named policy."""

    build: Callable[[PolicyContext, Any], Policy]
    """Factory ``(context, config)``; ``config`` is None for policies without options."""
    config_class: Callable[[], type] | None = None
    """Returns the options dataclass (imported lazily), or None: the policy takes none."""


class KeywordFactory(NamedTuple):
    """A plain factory of another package, ``factory(context, **options) -> Policy``."""

    factory: Callable[..., Policy]
    """Called with the context and the policy string's options as keywords."""


POLICIES: dict[str, PolicyEntry] = {
    "ga-mpc": PolicyEntry(_ga_mpc, _ga_mpc_config),
    "mppi": PolicyEntry(_mppi, _mppi_config),
    "nmpc": PolicyEntry(_nmpc, _nmpc_config),
    "ga-mpc-adaptive": PolicyEntry(_ga_mpc_adaptive, _ga_mpc_adaptive_config),
    "mppi-adaptive": PolicyEntry(_mppi_adaptive, _mppi_adaptive_config),
    "pure-pursuit": PolicyEntry(_pure_pursuit, _pure_pursuit_config),
    "ppo": PolicyEntry(_shipped_ppo, None),
}

POLICY_EXTRAS = {"nmpc": "nmpc", **dict.fromkeys(RL_ALGORITHMS, "rl")}
"""The optional extra (:data:`planners.extras.EXTRAS`) a policy needs, by its name."""


@dataclass(frozen=True)
class PolicySpec:
    """A parsed policy string: ``name``, SB3 ``path`` (or None) and planner ``options``."""

    name: str
    path: str | None = None
    options: Mapping[str, OptionValue] = field(default_factory=dict)

    def __str__(self) -> str:
        if self.path is not None:
            return f"{self.name}:{self.path}"
        if not self.options:
            return self.name
        items = (f"{k}={str(v).lower() if isinstance(v, bool) else v}"
                 for k, v in self.options.items())
        return f"{self.name}:{','.join(items)}"


def plugin_entry_points() -> dict[str, EntryPoint]:
    """Policies of other packages, by name: the entry points of :data:`ENTRY_POINT_GROUP`.

    Names of ours (:data:`POLICIES`, :data:`RL_ALGORITHMS`) are left out: ours are used.
    """
    return {ep.name: ep for ep in entry_points(group=ENTRY_POINT_GROUP)
            if ep.name not in POLICIES and ep.name not in RL_ALGORITHMS}


def policy_names() -> list[str]:
    """Names accepted by :func:`make_policy`: ours, other packages', ``ppo:PATH``, ``sac:PATH``.

    ``MODULE:FACTORY`` is accepted too (module docstring).
    """
    return [*POLICIES, *plugin_entry_points(), *(f"{a}:PATH" for a in RL_ALGORITHMS)]


def _parse_value(text: str) -> OptionValue:
    if text.lower() in ("true", "false"):
        return text.lower() == "true"
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def _is_dotted_name(text: str) -> bool:
    return bool(text) and all(part.isidentifier() for part in text.split("."))


def _parse_options(text: str, name: str, arg: str) -> dict[str, OptionValue]:
    options: dict[str, OptionValue] = {}
    for item in arg.split(","):
        key, eq, value = (part.strip() for part in item.partition("="))
        if not key.isidentifier() or not eq or not value:
            raise ValueError(f"policy {text!r}: option {item.strip()!r} is not field=value "
                             f"(write {name}:field=value,field=value)")
        if key in options:
            raise ValueError(f"policy {text!r}: option {key!r} is given twice")
        options[key] = _parse_value(value)
    return options


def parse_policy_spec(text: str) -> PolicySpec:
    """Split a policy string (grammar in the module docstring) into a :class:`PolicySpec`.

    Checks the grammar and the name (a ``MODULE:FACTORY`` is imported), not the options (see
    :func:`policy_config`).

    Raises:
        ValueError: naming the allowed policies, or the malformed option.
    """
    name, sep, arg = text.partition(":")
    if name in RL_ALGORITHMS and sep:
        if not arg:
            raise ValueError(f"policy {text!r}: {name}:PATH needs the path of an SB3 zip")
        return PolicySpec(name, path=arg)
    attribute, sep_options, options = arg.partition(":")
    if sep and name not in POLICIES and _is_dotted_name(name) and _is_dotted_name(attribute):
        name, sep, arg = f"{name}:{attribute}", sep_options, options  # MODULE:FACTORY
    elif name not in POLICIES and name not in plugin_entry_points():
        raise ValueError(f"policy must be one of {policy_names()} or MODULE:FACTORY, "
                         f"got {text!r}")
    if not sep:
        return PolicySpec(name)
    if name in POLICIES and POLICIES[name].config_class is None:
        raise ValueError(f"policy {name!r} takes no options, got {text!r}")
    return PolicySpec(name, options=_parse_options(text, name, arg))


def policy_entry(name: str) -> PolicyEntry | KeywordFactory:
    """How to build the policy ``name``: ours, an entry point's or ``MODULE:FACTORY``'s.

    Raises:
        ValueError: the entry point or module cannot be loaded, or holds neither a
            :class:`PolicyEntry` nor a callable.
    """
    if name in POLICIES:
        return POLICIES[name]
    plugins = plugin_entry_points()
    if name in plugins:
        where = f"entry point {name!r} ({plugins[name].value})"
        load = plugins[name].load
    elif ":" in name:
        module, _, attribute = name.partition(":")
        where = f"policy {name!r}"

        def load():
            found = importlib.import_module(module)
            for part in attribute.split("."):
                found = getattr(found, part)
            return found
    else:
        raise ValueError(f"policy must be one of {policy_names()} or MODULE:FACTORY, "
                         f"got {name!r}")
    try:
        found = load()
    except (ImportError, AttributeError) as err:
        raise ValueError(f"{where} cannot be loaded: {type(err).__name__}: {err}") from None
    if isinstance(found, PolicyEntry):
        return found
    if callable(found):
        return KeywordFactory(found)
    raise ValueError(f"{where} must be a planners.registry.PolicyEntry or a factory "
                     f"(context, **options) -> Policy, got {found!r}")


def _type_name(hint: Any) -> str:
    return hint.__name__ if isinstance(hint, type) else str(hint)


def _checked(owner: str, key: str, value: Any, hint: Any, from_text: bool) -> Any:
    """``value`` for the field ``owner.key`` annotated ``hint``; ValueError if of a wrong type."""
    if hint is bool:
        ok = isinstance(value, (bool, np.bool_))
    elif hint is int:
        ok = isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))
    elif hint is float:
        ok = (isinstance(value, (int, float, np.integer, np.floating))
              and not isinstance(value, (bool, np.bool_)))
        value = float(value) if ok else value
    elif hint is str:
        ok = isinstance(value, str)
    elif from_text:
        raise ValueError(f"{owner}.{key} is a {_type_name(hint)} and cannot be set in a policy "
                         f"string; pass it to make_policy(..., {key}=...)")
    else:
        return value  # tuples and nested configs: the dataclass checks them
    if not ok:
        raise ValueError(f"{owner}.{key} must be {_type_name(hint)}, got {value!r}")
    return value


def policy_config(text: str | PolicySpec, **options: Any) -> Any:
    """The config dataclass of a policy string plus ``options``; None for SB3 policies.

    ``options`` (Python values) join those of the string; naming one in both is an error.
    For a plain factory of another package (:class:`KeywordFactory`) the config is the dict
    of keywords it is called with, checked against its signature.

    Raises:
        ValueError: naming the policy and the option (unknown field, wrong type, given twice),
            or the dataclass's own error for a value out of range.
    """
    spec = text if isinstance(text, PolicySpec) else parse_policy_spec(text)
    entry = None if spec.path is not None else policy_entry(spec.name)
    if isinstance(entry, KeywordFactory):
        return _factory_options(spec, entry.factory, options)
    if entry is None or entry.config_class is None:
        if options or spec.options:
            raise ValueError(f"policy {str(spec)!r} takes no options, got "
                             f"{sorted({**spec.options, **options})}")
        return None
    cls = entry.config_class()
    allowed = [f.name for f in dataclasses.fields(cls) if f.init]
    hints = typing.get_type_hints(cls)
    values = {}
    for source, from_text in ((spec.options, True), (options, False)):
        for key, value in source.items():
            if key not in allowed:
                raise ValueError(f"policy {spec.name!r} has no option {key!r}; allowed: "
                                 f"{', '.join(allowed)}")
            if key in values:
                raise ValueError(f"policy {str(spec)!r}: option {key!r} is given twice")
            values[key] = _checked(cls.__name__, key, value, hints[key], from_text)
    return cls(**values)


def _factory_options(spec: PolicySpec, factory: Callable, options: Mapping[str, Any]) -> dict:
    """The keywords of a :class:`KeywordFactory` call, checked against its signature."""
    values = dict(spec.options)
    for key, value in options.items():
        if key in values:
            raise ValueError(f"policy {str(spec)!r}: option {key!r} is given twice")
        values[key] = value
    try:
        signature = inspect.signature(factory)
    except (TypeError, ValueError):  # a builtin without a signature: the call checks
        return values
    try:
        signature.bind(None, **values)
    except TypeError as err:
        allowed = [p.name for p in list(signature.parameters.values())[1:]
                   if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)]
        raise ValueError(f"policy {spec.name!r} does not take these options ({err}); "
                         f"allowed: {', '.join(allowed) or 'none'}") from None
    return values


def validate_policy_name(name: str) -> PolicySpec:
    """Parse ``name`` and build its config, so bad names and options fail before any episode.

    Raises:
        ValueError: as :func:`parse_policy_spec` and :func:`policy_config`.
    """
    spec = parse_policy_spec(name)
    policy_config(spec)
    return spec


def check_buildable(name: str) -> None:
    """ValueError unless the policy ``name`` can be built here, beyond its string and options.

    A policy of :data:`POLICY_EXTRAS` needs its extra; SB3 policies (``ppo``, ``ppo:PATH``,
    ``sac:PATH``) also a readable model file of their algorithm; the others need nothing more
    than :func:`validate_policy_name` checks.
    """
    spec = parse_policy_spec(name)
    extra = POLICY_EXTRAS.get(spec.name)
    missing = missing_extra(extra, f"policy {name!r}") if extra else None
    if missing:
        raise ValueError(missing)
    if spec.name not in RL_ALGORITHMS:
        return
    from planners.rl.model_file import read_metadata
    from planners.rl.policy import shipped_model_path

    try:
        meta = read_metadata(spec.path or shipped_model_path())
    except ValueError as err:  # naming the file: missing, not a model file, ...
        raise ValueError(f"policy {name!r}: {err}") from None
    if meta.algorithm != spec.name:
        raise ValueError(f"policy {name!r}: the file holds a {meta.algorithm} policy; use "
                         f"{meta.algorithm}:{spec.path}")


def make_policy(name: str, context: PolicyContext, **options: Any) -> Policy:
    """Build the policy of the string ``name`` (with ``options``) from what the env makes public.

    Example: ``make_policy("ga-mpc", ctx, n_pop=100)`` is ``make_policy("ga-mpc:n_pop=100",
    ctx)``: a :class:`planners.ga_mpc.GaMpcPolicy` with ``GAConfig(n_pop=100)``.
    """
    spec = parse_policy_spec(name)
    config = policy_config(spec, **options)
    if spec.path is None:
        entry = policy_entry(spec.name)
        if isinstance(entry, KeywordFactory):
            return entry.factory(context, **config)
        return entry.build(context, config)
    from planners.rl.policy import Sb3Policy

    return Sb3Policy.load(spec.path, context, algorithm=spec.name)
