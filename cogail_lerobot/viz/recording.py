"""Where a recording goes, and the logging pieces every recording of the project shares.

A recording is written headless to an ``.rrd`` file by default; it can instead stream to a native viewer
(``spawn``) or to rerun's web viewer (``serve``). Everything is logged through one explicit
``rr.RecordingStream`` (never rerun's global one) and column-wise with ``send_columns``, so an episode
costs a few calls per entity rather than one per frame.

Time follows ``lerobot-dataset-viz``: a ``frame_index`` sequence timeline and a ``timestamp`` timeline
in seconds, so recordings of the same episode line up with LeRobot's own.
"""

from __future__ import annotations

import contextlib
import time
import uuid
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import quote

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

FRAME_INDEX = "frame_index"
TIMESTAMP = "timestamp"
ENTITY_INFO = "info"
ENTITY_EVENTS = "events"

SERIES_COLORS = ((66, 135, 245), (245, 130, 48), (60, 180, 75), (230, 25, 75), (145, 30, 180), (70, 240, 240))
"""Line colours of a group of time series, in column order."""


@dataclass(frozen=True)
class Output:
    """Where a recording goes: an .rrd file (the default), a spawned native viewer, or a served web viewer."""

    save: Path | None = None
    spawn: bool = False
    serve: bool = False
    web_port: int | None = None
    grpc_port: int | None = None

    def __post_init__(self) -> None:
        if sum((self.save is not None, self.spawn, self.serve)) != 1:
            raise ValueError("Choose exactly one destination for the recording: a file, --spawn or --serve.")


@contextlib.contextmanager
def open_recording(
    application_id: str, blueprint: rrb.Blueprint, output: Output
) -> Iterator[rr.RecordingStream]:
    """A recording stream sending to ``output`` with ``blueprint`` as its default layout.

    A file is written under a temporary name and renamed into place once complete, so a failure never
    leaves a half-written ``.rrd`` behind. A served recording keeps serving until Ctrl-C.
    """
    rec = rr.RecordingStream(application_id, recording_id=uuid.uuid4())
    if output.save is None:
        yield from _stream_live(rec, blueprint, output)
        return
    path = Path(output.save).expanduser()
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_name(f".{path.name}.partial")
    try:
        rec.save(partial, default_blueprint=blueprint)
        yield rec
        rec.flush()
        rec.disconnect()  # writes the footer that readers index the file by
        partial.replace(path)
    except BaseException:
        rec.disconnect()
        partial.unlink(missing_ok=True)
        raise


def _stream_live(rec: rr.RecordingStream, blueprint: rrb.Blueprint, output: Output) -> Iterator:
    if output.spawn:
        rec.spawn(default_blueprint=blueprint)
        yield rec
        rec.flush()
        return
    uri = rec.serve_grpc(grpc_port=output.grpc_port, default_blueprint=blueprint)
    rr.serve_web_viewer(web_port=output.web_port, open_browser=False, connect_to=uri)
    yield rec
    rec.flush()
    port = output.web_port or 9090
    print(f"Serving the recording: open http://localhost:{port}/?url={quote(uri, safe='')} (Ctrl-C to stop).")
    try:
        while True:
            time.sleep(1.0)
    except KeyboardInterrupt:
        pass
    finally:
        rec.disconnect()


def frame_times(frame_index: np.ndarray, timestamp: np.ndarray) -> list[rr.TimeColumn]:
    """The two timelines of a run of frames, as ``send_columns`` indexes."""
    return [
        rr.TimeColumn(FRAME_INDEX, sequence=np.asarray(frame_index, dtype=np.int64)),
        rr.TimeColumn(TIMESTAMP, timestamp=np.asarray(timestamp, dtype=np.float64)),
    ]


def log_series(
    rec: rr.RecordingStream,
    path: str,
    times: Sequence[rr.TimeColumn],
    values: np.ndarray,
    names: Sequence[str],
) -> None:
    """One time series per column of ``values`` (T, C), at ``path/<name>``, each named and coloured."""
    values = np.asarray(values, dtype=np.float64).reshape(len(values), -1)
    if values.shape[1] != len(names):
        raise ValueError(f"{path}: {values.shape[1]} columns of values but {len(names)} names.")
    for column, name in enumerate(names):
        entity = f"{path}/{name}"
        color = SERIES_COLORS[column % len(SERIES_COLORS)]
        rec.log(entity, rr.SeriesLines(names=name, colors=[color]), static=True)
        rec.send_columns(entity, indexes=times, columns=rr.Scalars.columns(scalars=values[:, column]))


def log_events(
    rec: rr.RecordingStream, path: str, frame_index: np.ndarray, timestamp: np.ndarray, texts: Sequence[str]
) -> None:
    """Text-log entries (episode end, success, ...) at the given frames."""
    if len(texts) == 0:
        return
    rec.send_columns(
        path,
        indexes=frame_times(frame_index, timestamp),
        columns=rr.TextLog.columns(text=list(texts), level=[rr.TextLogLevel.INFO] * len(texts)),
    )


def log_info(rec: rr.RecordingStream, path: str, title: str, fields: dict[str, object]) -> None:
    """A static markdown table of ``fields`` under ``title``: what the episode is, visible beside it."""
    rows = "\n".join(f"| {key} | {value} |" for key, value in fields.items())
    text = f"## {title}\n\n| | |\n|---|---|\n{rows}\n"
    rec.log(path, rr.TextDocument(text, media_type=rr.MediaType.MARKDOWN), static=True)
