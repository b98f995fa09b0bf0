"""Reading ``.rrd`` recordings back: :func:`read_recording`."""

from __future__ import annotations

import warnings
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from hydraulic_hop.recording._util import _clean_path

_SCALAR_COLUMN = "Scalars:scalars"
_ROW_ID_COLUMN = "rerun.controls.RowId"
_RERUN_TIMELINES = frozenset({"log_time", "log_tick"})
_CONTAINER_KINDS = {1: "tabs", 2: "horizontal", 3: "vertical", 4: "grid"}


def _boundary(value: Any) -> Any:
    """A time-range boundary as read back: the absolute time (a sequence number, or ns), or
    its kind's name for a cursor-relative or infinite one."""
    if isinstance(value, dict):  # a union: {"kind": ..., "time": ...} in some versions
        return value.get("time", value.get("kind"))
    return value


def read_recording(
    path: str | Path,
    entity: str | Iterable[str] | None = None,
    *,
    timeline: str | None = None,
) -> dict[str, Any]:
    """Summarise an ``.rrd`` file with ``rerun.chunk.RrdReader`` (works with or without footer).

    Returns a dict with

    * ``application_id``, ``recording_id``: of the (first) recording store;
    * ``entity_paths``: sorted entity paths without the leading ``/`` (e.g. ``"train/loss"``;
      includes Rerun's ``__properties``);
    * ``timelines``: sorted names of all timelines (includes Rerun's ``log_time``);
    * ``has_footer``: ``False`` for a file whose writer was not closed (``store()`` refuses it);
    * ``blueprints``: one dict per blueprint store, in the order they were sent (the viewer
      shows the last one sent as active): ``application_id``, ``recording_id``,
      ``entity_paths`` (``viewport``, ``container/<uuid>``, ``view/<uuid>``...) and ``views``, a
      list of ``{"class_identifier": "3D" | "TimeSeries" | ..., "name", "origin", "contents",
      "path"}`` sorted by name (a time-series view also with ``"time_ranges"``, its visible
      time ranges ``[{"timeline", "start", "end"}]``, ``"x_range"``, its x axis's
      ``(start, end)``, and ``"legend_visible"``, where set), ``containers``, a list of
      ``{"kind": "tabs" | "horizontal" | "vertical" | "grid", "name", "contents", "path"}``
      (contents: ``view/<uuid>`` and ``container/<uuid>`` paths), and ``timeline``, the
      timeline its time panel opens on (``None``: unset);
    * ``series``: for each scalar ``entity`` asked for, ``(time, values)`` sorted by time;
      ``time`` is ``int64`` for a sequence timeline and float seconds for a duration or
      timestamp one; ``values`` is 1-D when each row holds one scalar (else 2-D).
      ``timeline=None`` picks the entity's only timeline other than ``log_time``/``log_tick``.
    """
    from rerun.chunk import RrdReader

    with warnings.catch_warnings():
        # A file without footer makes the reader warn; we report ``has_footer`` instead.
        warnings.filterwarnings("ignore", message=".*no footer.*")
        reader = RrdReader(path)
        try:
            reader.store()
            has_footer = True
        except (RuntimeError, ValueError):
            has_footer = False
        recordings = reader.recordings()
        if not recordings:
            raise ValueError(f"{path}: no recording store in the file")
        chunks = list(reader.stream(store=recordings[0]))
        blueprints = [_read_blueprint(reader, bp) for bp in reader.blueprints()]
        # In the order they were sent (row ids are time-ordered TUIDs): the viewer shows the last.
        blueprints.sort(key=lambda bp: bp.pop("_first_row"))

    wanted = [] if entity is None else [entity] if isinstance(entity, str) else list(entity)
    wanted_paths = {"/" + _clean_path(e, "entity"): e for e in wanted}
    entity_paths: set[str] = set()
    timelines: set[str] = set()
    parts: dict[str, list[Any]] = {e: [] for e in wanted_paths}
    for chunk in chunks:
        entity_paths.add(chunk.entity_path.lstrip("/"))
        timelines.update(chunk.timeline_names)
        if chunk.entity_path in wanted_paths and not chunk.is_static:
            batch = chunk.to_record_batch()
            if _SCALAR_COLUMN in batch.schema.names:
                parts[chunk.entity_path].append(batch)

    series: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for ep, name in wanted_paths.items():
        if not parts[ep]:
            raise KeyError(f"{path}: no scalar data at entity {name!r}")
        series[name] = _scalar_series(parts[ep], timeline, name)

    rec = recordings[0]
    return {
        "application_id": rec.application_id,
        "recording_id": rec.recording_id,
        "entity_paths": sorted(entity_paths),
        "timelines": sorted(timelines),
        "has_footer": has_footer,
        "blueprints": blueprints,
        "series": series,
    }


def _scalar_series(batches: list[Any], timeline: str | None,
                   name: str) -> tuple[np.ndarray, np.ndarray]:
    import pyarrow as pa

    if timeline is None:
        candidates = set.intersection(*(_index_names(b) for b in batches)) - _RERUN_TIMELINES
        if len(candidates) != 1:
            raise ValueError(
                f"entity {name!r} has timelines {sorted(candidates)}; pass timeline= to pick one"
            )
        timeline = candidates.pop()
    times, values, counts = [], [], []
    for batch in batches:
        if timeline not in batch.schema.names:
            raise ValueError(f"entity {name!r} has no timeline {timeline!r}")
        col = batch.column(timeline)
        if pa.types.is_integer(col.type):
            times.append(col.to_numpy(zero_copy_only=False).astype(np.int64))
        else:  # duration / timestamp in ns -> float seconds
            times.append(col.cast(pa.int64()).to_numpy(zero_copy_only=False) / 1e9)
        scal = batch.column(_SCALAR_COLUMN)
        counts.append(scal.value_lengths().fill_null(0).to_numpy(zero_copy_only=False))
        values.append(scal.flatten().to_numpy(zero_copy_only=False).astype(np.float64))
    t = np.concatenate(times)
    per_row = np.concatenate(counts)
    v = np.concatenate(values)
    if np.all(per_row == 1):
        vals = v
    elif per_row.size and np.all(per_row == per_row[0]):
        vals = v.reshape(-1, int(per_row[0]))
    else:
        raise ValueError(f"entity {name!r} has rows with different numbers of scalars")
    order = np.argsort(t, kind="stable")
    return t[order], vals[order]


def _index_names(batch: Any) -> set[str]:
    names = set()
    for field in batch.schema:
        meta = field.metadata or {}
        if meta.get(b"rerun:kind") == b"index":
            names.add(field.name)
    return names


def _read_blueprint(reader: Any, store: Any) -> dict[str, Any]:
    def first(batch: Any, column: str) -> Any:
        if column not in batch.schema.names:
            return None
        cell = batch.column(column).to_pylist()[-1]
        return cell[0] if isinstance(cell, list) and len(cell) == 1 else cell

    paths: set[str] = set()
    views: dict[str, dict[str, Any]] = {}
    queries: dict[str, Any] = {}
    properties: dict[str, dict[str, Any]] = {}  # view path -> its properties read back
    containers: dict[str, dict[str, Any]] = {}
    first_row = b"\xff" * 16
    timeline = None
    for chunk in reader.stream(store=store):
        path = chunk.entity_path.lstrip("/")
        paths.add(path)
        batch = chunk.to_record_batch()
        if _ROW_ID_COLUMN in batch.schema.names and batch.num_rows:
            first_row = min(first_row, min(batch.column(_ROW_ID_COLUMN).to_pylist()))
        if "ViewBlueprint:class_identifier" in batch.schema.names:
            views[path] = {
                "class_identifier": first(batch, "ViewBlueprint:class_identifier"),
                "name": first(batch, "ViewBlueprint:display_name"),
                "origin": first(batch, "ViewBlueprint:space_origin"),
            }
        view_path = path.rsplit("/", 1)[0]
        if "VisibleTimeRanges:ranges" in batch.schema.names:
            ranges = batch.column("VisibleTimeRanges:ranges").to_pylist()[-1] or []
            properties.setdefault(view_path, {})["time_ranges"] = [
                {"timeline": r["timeline"], "start": _boundary(r["range"]["start"]),
                 "end": _boundary(r["range"]["end"])} for r in ranges]
        if "TimeAxis:view_range" in batch.schema.names:
            rng = first(batch, "TimeAxis:view_range")
            properties.setdefault(view_path, {})["x_range"] = (
                _boundary(rng["start"]), _boundary(rng["end"]))
        if "PlotLegend:visible" in batch.schema.names:
            properties.setdefault(view_path, {})["legend_visible"] = bool(
                first(batch, "PlotLegend:visible"))
        if "ContainerBlueprint:container_kind" in batch.schema.names:
            contents = (batch.column("ContainerBlueprint:contents").to_pylist()[-1]
                        if "ContainerBlueprint:contents" in batch.schema.names else None)
            containers[path] = {
                "kind": _CONTAINER_KINDS.get(first(batch, "ContainerBlueprint:container_kind")),
                "name": first(batch, "ContainerBlueprint:display_name"),
                "contents": list(contents or []), "path": path}
        if "TimePanelBlueprint:timeline" in batch.schema.names:
            timeline = first(batch, "TimePanelBlueprint:timeline")
        if "ViewContents:query" in batch.schema.names:
            queries[path.rsplit("/", 1)[0]] = batch.column("ViewContents:query").to_pylist()[-1]
    for path, view in views.items():
        view["contents"] = queries.get(path)
        view["path"] = path
        view.update(properties.get(path, {}))
    return {
        "application_id": store.application_id,
        "recording_id": store.recording_id,
        "entity_paths": sorted(paths),
        "views": sorted(views.values(), key=lambda v: (str(v["name"]), str(v["origin"]))),
        "containers": sorted(containers.values(), key=lambda c: (str(c["name"]), c["path"])),
        "timeline": timeline,
        "_first_row": first_row,
    }
