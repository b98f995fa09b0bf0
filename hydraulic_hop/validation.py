"""Range and choice checks shared by every config schema; errors name the offending value."""

from __future__ import annotations

import dataclasses
import difflib
import functools
import math
import os
import re
import shutil
import sys
import typing
from pathlib import Path
from typing import Any, Callable

from omegaconf import DictConfig, OmegaConf


class UserError(ValueError):
    """Bad input (a config value, a file that is not what it should be): the command-line tools
    report it in one line, without a traceback (``exit_on_user_error``)."""


class ConfigError(UserError):
    """A configuration value is missing, unknown or out of range."""


def wants_traceback(debug: bool = False) -> bool:
    """``HYDRA_FULL_ERROR=1`` or ``debug=true``: user errors raise with their traceback."""
    return debug or os.environ.get("HYDRA_FULL_ERROR", "") == "1"


def exit_on_user_error(main: Callable[[DictConfig], Any]) -> Callable[[DictConfig], Any]:
    """Wraps a Hydra task function: a UserError prints ``error: ...`` on one line, removes the
    run directory Hydra made for the failed run (when it holds nothing but ``.hydra``) and exits
    with status 2.

    In a sweep (``-m``) a failing job must not take the others down: any error is written to
    ``error.txt`` in the job's directory (what ``report`` lists it with), printed in one line,
    and raised to Hydra, which records the job as failed while the launcher runs the rest."""

    @functools.wraps(main)
    def run(cfg: DictConfig) -> Any:
        try:
            return main(cfg)
        except Exception as err:
            if _in_sweep():
                _write_job_error(err)
                print(f"error in this job: {err}", file=sys.stderr)
                raise
            if not isinstance(err, UserError) or wants_traceback(bool(cfg.get("debug", False))):
                raise
            _remove_empty_run_dir()
            print(f"error: {err}", file=sys.stderr)
            sys.exit(2)

    return run


JOB_ERROR_FILE = "error.txt"


def check_group_choices(argv: list[str], conf_dir: Path) -> None:
    """Config-group choices on a command line (``task=pogo_jump``, ``algo=td3,td3_leg``) that
    name no file of ``conf_dir/<group>/``: ConfigError naming the value, the closest option and
    all of them (Hydra's own message for this spans a dozen lines). Hydra's groups
    (``hydra/...``) and sweep functions (``glob(*)``, ``range(3)``) are left to Hydra."""
    for arg in argv:
        key, sep, value = arg.partition("=")
        key = key.lstrip("+~")
        if not sep or arg.startswith("-") or key.startswith("hydra") or "." in key:
            continue
        group = conf_dir / key
        if not group.is_dir() or "(" in value or "*" in value:
            continue
        known = sorted(p.stem for p in group.glob("*.yaml"))
        for option in value.split(","):
            if option and option != "null" and option not in known:
                close = difflib.get_close_matches(option, known, n=1)
                hint = f" (did you mean {close[0]}?)" if close else ""
                raise ConfigError(f"unknown {key} {option!r}{hint}; known: {', '.join(known)}")


def exit_on_unknown_choice(conf_dir: Path, argv: list[str] | None = None,
                           checks: tuple[Callable[[list[str]], None], ...] = ()) -> None:
    """``check_group_choices`` and ``checks`` on ``sys.argv`` before Hydra composes: one line,
    exit status 2 (with ``HYDRA_FULL_ERROR=1`` or ``debug=true``, the traceback)."""
    argv = sys.argv[1:] if argv is None else argv
    try:
        check_group_choices(argv, conf_dir)
        for check in checks:
            check(argv)
    except ConfigError as err:
        if wants_traceback("debug=true" in argv):
            raise
        print(f"error: {err}", file=sys.stderr)
        sys.exit(2)


def _in_sweep() -> bool:
    from hydra.core.hydra_config import HydraConfig
    from hydra.types import RunMode

    try:
        return HydraConfig.get().mode == RunMode.MULTIRUN
    except ValueError:  # called outside Hydra
        return False


def _write_job_error(err: Exception) -> None:
    import traceback

    from hydra.core.hydra_config import HydraConfig

    run_dir = Path(HydraConfig.get().runtime.output_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    text = f"{type(err).__name__}: {err}\n\n" + "".join(traceback.format_exception(err))
    (run_dir / JOB_ERROR_FILE).write_text(text)


def _remove_empty_run_dir() -> None:
    from hydra.core.hydra_config import HydraConfig

    try:
        run_dir = Path(HydraConfig.get().runtime.output_dir)
    except ValueError:  # called outside Hydra
        return
    if run_dir.is_dir() and {p.name for p in run_dir.iterdir()} <= {".hydra"}:
        shutil.rmtree(run_dir)
        if re.fullmatch(r"\d{4}-\d{2}-\d{2}", run_dir.parent.name):
            try:
                run_dir.parent.rmdir()  # outputs/<date>/ (conf/config.yaml), if now empty
            except OSError:
                pass


def check_range(name: str, value: float, low: float = -math.inf, high: float = math.inf,
                *, low_open: bool = False, high_open: bool = False) -> None:
    """Raise ConfigError naming ``name`` unless ``low <(=) value <(=) high``."""
    too_low = value <= low if low_open else value < low
    too_high = value >= high if high_open else value > high
    if too_low or too_high or (isinstance(value, float) and math.isnan(value)):
        left = "(" if low_open else "["
        right = ")" if high_open else "]"
        raise ConfigError(f"{name}={value!r} is out of range {left}{low}, {high}{right}")


def check_choice(name: str, value: str, choices: tuple[str, ...]) -> None:
    if value not in choices:
        raise ConfigError(f"{name}={value!r} is not one of {list(choices)}")


def check_known_keys(node: Any, schema: type, prefix: str = "") -> None:
    """Every key of the composed config ``node`` must be a field of the dataclass ``schema``
    (recursively): a misspelled key, ``+algo.gama=0.9`` say, stops the run with the closest
    valid names instead of running with the default silently kept."""
    hints = typing.get_type_hints(schema)
    names = [f.name for f in dataclasses.fields(schema)]
    for key in node.keys():
        path = f"{prefix}{key}"
        if key not in hints:
            close = difflib.get_close_matches(str(key), names, n=3, cutoff=0.6)
            hint = (" (did you mean " + " or ".join(f"{prefix}{c}" for c in close) + "?)"
                    if close else f"; the keys here are {', '.join(prefix + n for n in names)}")
            raise ConfigError(f"unknown config key {path!r}{hint}")
        child = _dataclass_of(hints[key])
        if child is None or OmegaConf.is_missing(node, key):
            continue
        value = node[key]
        if hasattr(value, "keys"):
            check_known_keys(value, child, f"{path}.")


def _dataclass_of(annotation: Any) -> type | None:
    """The dataclass a field holds (``X`` or ``Optional[X]``), or None."""
    if dataclasses.is_dataclass(annotation):
        return annotation
    for arg in typing.get_args(annotation):
        if dataclasses.is_dataclass(arg):
            return arg
    return None
