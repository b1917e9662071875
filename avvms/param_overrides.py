"""`--param NAME=VALUE` (repeatable): an autopilot parameter set for one run, checked against the autopilot's parameter
specs (`autopilot.params.store.default_specs`) before any process starts (docs/interfaces.md §2).

VALUE is a number or, for an integer parameter whose description enumerates its values ("0 warn, 1 hold, ..."),
one of the names there (case-insensitive: `NAV_DLL_ACT=hold`). `avvms autopilot --param` stores the values in the
run's parameter file before the autopilot is built, as a PARAM_SET would; `avvms scenario run`, `avvms campaign
run` and `avvms sim` pass them to every autopilot they start and record them (report.json and campaign.json
`params`). A later assignment of the same name wins.
"""

from __future__ import annotations

import argparse
import re
from functools import cache
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from autopilot.params.store import ParamSpec, ParamStore

PARAM_FLAG = "--param"
CONTROLLER_PARAM = "CTRL_TYPE"  # the autopilot's controller: a scenario or campaign sets it with --controller
# "<integer> <name>" items of a description after its colon, separated by commas or semicolons
_ENUMERATED = re.compile(r"(?:^|[:,;])\s*(-?\d+)\s+([^,;:()]+?)\s*(?=$|[,;(])")


@cache
def _store() -> ParamStore:
    """The autopilot's parameters at their defaults, without a file: the specs `validate` checks against (imported
    here: the autopilot's gains take a while to import, and only a run with --param needs them)."""
    from autopilot.params.store import ParamStore, default_specs

    return ParamStore(default_specs())


def _is_real(spec: ParamSpec) -> bool:
    from autopilot.params.store import ParamType

    return spec.type == ParamType.REAL32


def enumerated_values(spec: ParamSpec) -> dict[str, int]:
    """The value names an integer parameter's description enumerates (lower case -> value), e.g. NAV_DLL_ACT's
    "GCS loss action: 0 warn, 1 hold, 2 return, 3 land"; empty for a REAL32 parameter or a description without a
    colon."""
    if _is_real(spec) or ":" not in spec.description:
        return {}
    listing = spec.description[spec.description.index(":"):]
    return {label.lower(): int(value) for value, label in _ENUMERATED.findall(listing)}


def parse_param(text: str) -> tuple[str, float]:
    """(name, value) of one NAME=VALUE; ValueError naming the problem (unknown name, not a number or a named value,
    not an integer, out of bounds)."""
    name, sep, value_text = text.partition("=")
    name, value_text = name.strip(), value_text.strip()
    if not sep or not name or not value_text:
        raise ValueError(f"{PARAM_FLAG} {text!r}: expected NAME=VALUE")
    store = _store()
    if name not in store:
        raise ValueError(f"{PARAM_FLAG} {text!r}: unknown parameter {name!r}")
    spec = store.spec(name)
    names = enumerated_values(spec)
    try:
        value = float(names[value_text.lower()]) if value_text.lower() in names else float(value_text)
    except ValueError:
        known = f" or one of {', '.join(names)}" if names else ""
        raise ValueError(f"{PARAM_FLAG} {text!r}: {value_text!r} is not a number{known}") from None
    reason = store.validate(name, value)
    if reason:
        raise ValueError(f"{PARAM_FLAG} {text!r}: {reason}")
    return name, value


def check_params(params: dict[str, float]) -> dict[str, int | float]:
    """`params` validated (`parse_param` on each) and typed as the parameter file stores them (int for an integer
    parameter); ValueError at the first bad one."""
    out: dict[str, int | float] = {}
    for name, value in params.items():
        _, checked = parse_param(f"{name}={value!r}")
        out[name] = checked if _is_real(_store().spec(name)) else int(checked)
    return out


def check_run_params(params: dict[str, float]) -> dict[str, int | float]:
    """`check_params` for a scenario or campaign run, whose controllers come from --controller: CTRL_TYPE is
    refused (ValueError)."""
    checked = check_params(params)
    if CONTROLLER_PARAM in checked:
        raise ValueError(f"{PARAM_FLAG} {CONTROLLER_PARAM}: a scenario's controllers are its --controller list")
    return checked


def params_of(assignments: list[tuple[str, float]] | None) -> dict[str, int | float]:
    """The parsed `--param` assignments as a checked dict (a later one of a name wins)."""
    return check_params(dict(assignments or ()))


def autopilot_param_args(params: dict[str, int | float]) -> tuple[str, ...]:
    """The `avvms autopilot` flags that set `params` (values as exact decimal text)."""
    return tuple(arg for name, value in params.items() for arg in (PARAM_FLAG, f"{name}={value!r}"))


def _assignment(text: str) -> tuple[str, float]:
    """argparse type of `--param`: a bad assignment is a usage error (exit 2) before anything starts."""
    try:
        return parse_param(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from exc


def add_param_flag(parser: argparse.ArgumentParser, what: str) -> None:
    """Add the repeatable `--param NAME=VALUE` to `parser`; `what` says where the values go (help text)."""
    parser.add_argument(PARAM_FLAG, dest="param", type=_assignment, action="append", default=[],
                        metavar="NAME=VALUE", help=f"set an autopilot parameter {what} (repeatable; checked against "
                                                   "the parameter specs before anything starts)")
