"""A log to analyze: where it is and how to read it, re-readable and picklable (a worker
process gets it as it is)."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from .csvlog import CONVENTIONS, CsvLayout, read_csv
from .logs import Chunk, LogError

__all__ = ["LogSource", "log_source"]

BAG_SUFFIXES = (".mcap", ".db3")
CSV_SUFFIXES = (".csv", ".txt")


@dataclass(frozen=True)
class LogSource:
    """One log: a CSV file (a layout, maybe a row filter) or a ROS 2 bag / MCAP file
    (topics). :meth:`chunks` reads it from the start, each call anew."""

    path: Path
    """The file or bag folder."""
    kind: str
    """"csv" or "bag"."""
    layout: CsvLayout = CsvLayout()
    """CSV column layout (CSV logs)."""
    where_column: tuple[str, str] | None = None
    """CSV: read only the rows whose column (name, value) matches."""
    topic: str | None = None
    """Bags: the JointState topic of positions (and efforts); None: by convention."""
    effort_topic: str | None = None
    """Bags: a separate JointState topic of the efforts."""
    name: str = ""
    """A name for messages and outputs (default: the file name)."""

    @property
    def label(self) -> str:
        """``name``, else the file or folder name (that of the resolved path for ``.``,
        ``..``: never empty)."""
        if self.name:
            return self.name
        if self.path.name in ("", ".", ".."):
            return self.path.resolve().name or "log"
        return self.path.name

    def chunks(self, robot_names: tuple[str, ...]) -> Iterator[Chunk]:
        """Checked chunks of samples, joints in ``robot_names`` order (LogError on bad data)."""
        if self.kind == "csv":
            return read_csv(self.path, robot_names, self.layout, self.where_column)
        from .baglog import read_bag

        return read_bag(self.path, robot_names, self.topic, self.effort_topic)[1]

    def effort_kind(self, robot_names: tuple[str, ...]) -> str | None:
        """What the log's convention says its effort is ("external", "measured"), or None."""
        if self.kind != "bag":
            return None
        from .baglog import bag_topics, select_topics

        return select_topics(bag_topics(self.path), self.topic, self.effort_topic,
                             str(self.path)).effort_kind


def log_source(path: str | Path, convention: str = "default", layout: CsvLayout | None = None,
               topic: str | None = None, effort_topic: str | None = None) -> LogSource:
    """The LogSource of a path, its kind told by its suffix (a folder is a rosbag2 bag).

    Raises:
        LogError: the path does not exist, has an unknown suffix or convention.
    """
    path = Path(path).expanduser()
    if not path.exists():
        raise LogError(f"log {str(path)!r}: expected an existing CSV file, rosbag2 folder or "
                       ".mcap file, it does not exist")
    if path.is_dir() or path.suffix in BAG_SUFFIXES:
        return LogSource(path=path, kind="bag", topic=topic, effort_topic=effort_topic)
    if path.suffix.lower() in CSV_SUFFIXES:
        if layout is None:
            if convention not in CONVENTIONS:
                raise LogError(f"convention: expected one of {sorted(CONVENTIONS)}, "
                               f"got {convention!r}")
            layout = CONVENTIONS[convention]
        return LogSource(path=path, kind="csv", layout=layout)
    raise LogError(f"log {str(path)!r}: expected a .csv file, a rosbag2 folder, a .db3 or "
                   f"an .mcap file, got suffix {path.suffix!r}")
