"""Range and choice checks shared by every config schema; errors name the offending value."""

from __future__ import annotations

import argparse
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
from typing import Any, Callable, Iterable, Sequence

from omegaconf import DictConfig, OmegaConf


class UserError(ValueError):
    """Bad input (a config value, a file that is not what it should be): the command-line tools
    report it in one line, without a traceback (``exit_on_user_error``)."""


class ConfigError(UserError):
    """A configuration value is missing, unknown or out of range."""


def wants_traceback(debug: bool = False) -> bool:
    """``HYDRA_FULL_ERROR=1`` or ``debug=true``: user errors raise with their traceback."""
    return debug or os.environ.get("HYDRA_FULL_ERROR", "") == "1"


def run_command(run: Callable[[list[str]], dict], argv: Sequence[str] | None,
                summary: Callable[[dict], list[str]]) -> int:
    """A ``key=value`` command's main (robustness, sizing, courses): ``run(argv)``; a UserError
    is one line on stderr and exit status 2 (its traceback with HYDRA_FULL_ERROR=1); otherwise
    the ``summary`` lines of the result (the last one before "; wrote:") and the files it
    wrote."""
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        result = run(argv)
    except UserError as err:
        if wants_traceback():
            raise
        print(f"error: {err}", file=sys.stderr)
        return 2
    lines = summary(result)
    print("\n".join(lines[:-1] + [lines[-1] + "; wrote:"]))
    for path in result["files"]:
        print(f"  {path}")
    return 0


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
            remove_empty_run_dir()
            print(f"error: {err}", file=sys.stderr)
            sys.exit(2)

    return run


JOB_ERROR_FILE = "error.txt"


class OneLineArgumentParser(argparse.ArgumentParser):
    """argparse for the command-line tools: a bad argument raises UserError (one line with the
    usage, exit status 2 through ``exit_on_user_error_in``) instead of printing two lines."""

    def error(self, message: str):
        raise UserError(f"{message}; {self.format_usage().strip()}")


def exit_on_user_error_in(main: Callable[..., Any]) -> Callable[..., Any]:
    """Wraps a command's ``main(argv)``: a UserError prints ``error: ...`` on one line and exits
    with status 2 (``HYDRA_FULL_ERROR=1``: the traceback)."""

    @functools.wraps(main)
    def run(*args, **kwargs) -> Any:
        try:
            return main(*args, **kwargs)
        except UserError as err:
            if wants_traceback():
                raise
            print(f"error: {err}", file=sys.stderr)
            sys.exit(2)

    return run


def did_you_mean(name: str, known: Iterable[str], prefix: str = "") -> str:
    """`` (did you mean X?)`` for the closest of ``known`` to ``name``, or "": every command's
    unknown name (a task, a config key, a command-line key) is answered the same way."""
    close = difflib.get_close_matches(str(name), [str(k) for k in known], n=1, cutoff=0.6)
    return f" (did you mean {prefix}{close[0]}?)" if close else ""


def unknown_name(kind: str, name: str, known: Iterable[str]) -> ConfigError:
    """``unknown task 'pogo_singel' (did you mean pogo_single?); known: ...``"""
    known = sorted(str(k) for k in known)
    return ConfigError(f"unknown {kind} {name!r}{did_you_mean(name, known)}; known: "
                       f"{', '.join(known)}")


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
                raise unknown_name(key, option, known)


# Hydra's own flags (--help, --cfg job, -cn NAME, ...): such a command line is left to Hydra
_SWEEP_FLAGS = ("-m", "--multirun")


def check_overrides(argv: list[str], conf_dir: Path, config_name: str, schema: type) -> None:
    """The overrides on a Hydra command line, parsed and composed as Hydra will, so that what
    Hydra would answer in a multi-line merge error (``seed=abc``, ``algo.loss.gama=1``, an override
    its grammar cannot parse) is a ConfigError naming the override. A sweep is composed once
    for every value of every swept key (each such config is one of its jobs). The schemas
    must be registered with Hydra's ConfigStore first."""
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.errors import ConfigCompositionException, HydraException

    if any(a.startswith("-") and a not in _SWEEP_FLAGS for a in argv):
        return
    parser, parsed = OverridesParser.create(), []
    for arg in (a for a in argv if a not in _SWEEP_FLAGS):
        try:
            parsed.append(parser.parse_override(arg))
        except HydraException as err:
            raise ConfigError(f"cannot parse the override {arg!r}: {_first_line(err)} (quote a "
                              "value with brackets or commas: key='...')") from err
    ours = [o for o in parsed if not o.key_or_group.startswith("hydra")]
    fixed = [o.input_line for o in ours if not o.is_sweep_override()]
    swept: list[tuple[str, list[str]]] = []
    for override in (o for o in ours if o.is_sweep_override()):
        try:
            swept.append((override.get_key_element(), list(override.sweep_string_iterator())))
        except HydraException:  # glob(), interval(): their values are Hydra's to find
            continue
    # the sweep's first job, then each swept value in it in turn: every one is a job of the sweep
    first = fixed + [f"{key}={values[0]}" for key, values in swept]
    variants = [first] + [first[:len(fixed) + i] + [f"{key}={value}"] + first[len(fixed) + i + 1:]
                          for i, (key, values) in enumerate(swept) for value in values[1:]]
    if GlobalHydra.instance().is_initialized():
        return
    with initialize_config_dir(config_dir=str(conf_dir), version_base="1.3"):
        for overrides in variants:
            try:
                compose(config_name=config_name, overrides=overrides)
            except ConfigCompositionException as err:
                raise _composition_error(err, overrides, schema) from err
            except Exception as err:  # omegaconf's asserts, e.g. a key set below a null node
                raise _culprit_error(err, overrides, compose, config_name) from err


def _culprit_error(err: Exception, overrides: list[str], compose, config_name: str) -> ConfigError:
    """An error that does not say which override caused it: the first override without which
    the config composes, and the node above its key where that one is null."""
    for i, override in enumerate(overrides):
        try:
            cfg = compose(config_name=config_name, overrides=overrides[:i] + overrides[i + 1:])
        except Exception:
            continue
        key = override.lstrip("+~").partition("=")[0]
        parts = key.split(".")
        for depth in range(1, len(parts)):
            parent = ".".join(parts[:depth])
            if OmegaConf.select(cfg, parent, default="absent") is None:
                return ConfigError(f"{override}: {parent} is null in this config, so it has no "
                                   f"key {'.'.join(parts[depth:])!r}")
        return ConfigError(f"{override}: {_first_line(err)}")
    return ConfigError(f"cannot compose {overrides}: {_first_line(err)}")


def _first_line(err: BaseException) -> str:
    return str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__


def _composition_error(err: Exception, overrides: list[str], schema: type) -> ConfigError:
    """Hydra's merge error as one line: the override it was and what was wrong with it."""
    from omegaconf.errors import ConfigAttributeError, ConfigKeyError

    cause = err.__cause__ or err
    key = getattr(cause, "full_key", None)
    if isinstance(cause, (ConfigKeyError, ConfigAttributeError)) and key:
        return unknown_key(str(key), schema)
    given = [o for o in overrides if key and o.lstrip("+~").partition("=")[0] == key]
    where = given[-1] if given else "the command line"
    return ConfigError(f"{where}: {_first_line(cause)}")


def unknown_key(path: str, schema: type) -> ConfigError:
    """``unknown config key 'algo.loss.gama' (did you mean algo.loss.gamma?)``: the closest
    field of the dataclass where ``path`` leaves ``schema``, or the fields there."""
    prefix, node = "", schema
    for part in path.split("."):
        hints = typing.get_type_hints(node)
        child = _dataclass_of(hints[part]) if part in hints else None
        if child is None:
            names = [f.name for f in dataclasses.fields(node)]
            if part in hints:  # a leaf with a key below it: the leaf's path is the error
                break
            hint = did_you_mean(part, names, prefix) or (
                f"; the keys here are {', '.join(prefix + n for n in names)}")
            return ConfigError(f"unknown config key {path!r}{hint}")
        prefix, node = f"{prefix}{part}.", child
    return ConfigError(f"unknown config key {path!r}")


def exit_on_bad_command_line(conf_dir: Path, config_name: str, schema: type,
                             argv: list[str] | None = None,
                             checks: tuple[Callable[[list[str]], None], ...] = ()) -> None:
    """A command's Hydra command line checked before Hydra composes it (an unknown group
    choice, the command's own ``checks``, then ``check_overrides``): a bad one is one line and
    exit status 2 (with ``HYDRA_FULL_ERROR=1`` or ``debug=true``, the traceback)."""
    argv = sys.argv[1:] if argv is None else argv
    try:
        check_group_choices(argv, conf_dir)
        for check in checks:
            check(argv)
        check_overrides(argv, conf_dir, config_name, schema)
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


def remove_empty_run_dir() -> None:
    """The run directory Hydra made for this run, if it holds nothing but ``.hydra``: a run
    stopped before it wrote anything leaves nothing behind."""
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
            hint = did_you_mean(key, names, prefix) or (
                f"; the keys here are {', '.join(prefix + n for n in names)}")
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
