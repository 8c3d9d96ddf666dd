"""Offline replay: what the node would have published for a recorded run.

:func:`open_source` reads a bag (ROS 1 ``.bag``, ROS 2 bag directory,
``.db3``/``.mcap`` file) or a directory of saved maps as :class:`TimedMap`
items (a :class:`MapStream`: messages or files that cannot be read are skipped
and listed in its ``skipped``); :func:`replay` evaluates them (all, or one every ``every_s`` seconds of
recorded time) with the same code as the node and runs a stopping criterion
over the results; :func:`write_timeseries_csv` writes the table.
"""

from __future__ import annotations

import csv
import io
import os
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from mapcomplete._io import atomic_write_text
from mapcomplete.errors import BagError, ConfigError
from mapcomplete.mapio.rosbag import (
    SkippedMap,
    TimedCounts,
    TimedMap,
    is_bag_path,
    read_occupancy_grids,
)
from mapcomplete.mapio.sequence import read_map_sequence
from mapcomplete.ros2.core import (
    DEFAULT_FRONTIER_COUNT_MAX_AGE_S,
    CompletenessSample,
    EstimatorLike,
    RateGate,
    StopMonitor,
    evaluate_grid,
    make_criterion,
)
from mapcomplete.stopping import Criterion

__all__ = ["CSV_COLUMNS", "MAX_BAD_LISTED", "MapStream", "ReplayResult",
           "check_frontier_count_max_age", "open_source", "replay",
           "write_timeseries_csv"]

#: Columns of ``timeseries.csv``.
CSV_COLUMNS = ("stamp_s", "t_rel_s", "p_explored", "area_fraction", "explored", "known_m2", "latency_ms", "source",
               "judgeable", "p_calibrated", "known_free_m2", "estimated_total_free_m2", "remaining_free_m2",
               "remaining_free_m2_low", "remaining_free_m2_high", "coverage_rate_m2_s", "eta_s", "n_frontiers")
#: How many skipped maps :meth:`ReplayResult.summary` lists with their reasons (all are counted).
MAX_BAD_LISTED = 5


class MapStream(Iterator[TimedMap]):
    """The maps of a source, in order; the ones that could not be read are left out and
    collected in :attr:`skipped` (complete once the stream is exhausted)."""

    def __init__(self, maps: Iterable[TimedMap], skipped: list[SkippedMap]) -> None:
        self._it = iter(maps)
        self.skipped = skipped

    def __iter__(self) -> MapStream:
        return self

    def __next__(self) -> TimedMap:
        return next(self._it)


def open_source(
    source: str | os.PathLike[str],
    *,
    topic: str = "/map",
    period_s: float | None = None,
    clock: Literal["header", "bag"] = "header",
    skip_bad: bool = True,
) -> tuple[str, MapStream]:
    """``(kind, maps)`` of a bag or a directory of saved maps; ``kind`` is ``"bag"`` or ``"directory"``.

    A directory with ``metadata.yaml`` is a ROS 2 bag, any other directory a map
    sequence (:func:`mapcomplete.mapio.sequence.read_map_sequence`, ``period_s``
    applies); a file must be a ``.bag``, ``.db3`` or ``.mcap``. ``topic`` and
    ``clock`` apply to bags (:func:`mapcomplete.mapio.rosbag.read_occupancy_grids`).
    ``skip_bad`` (default): a message or map file that cannot be read is left out
    and listed in ``maps.skipped`` (one corrupt message does not lose the
    recording); ``False``: it raises.
    """
    path = Path(source)
    skipped: list[SkippedMap] = []
    on_bad = skipped.append if skip_bad else None
    if not path.exists():
        raise BagError(f"{path}: file not found")
    if is_bag_path(path):
        if period_s is not None:
            raise ConfigError(f"{path}: period_s (--period-s) applies to directories of saved maps, not to bags")
        return "bag", MapStream(read_occupancy_grids(path, topic=topic, clock=clock, on_bad=on_bad), skipped)
    if path.is_dir():
        return "directory", MapStream(read_map_sequence(path, period_s=period_s, on_bad=on_bad), skipped)
    raise BagError(
        f"{path}: not a bag or a directory of maps; expected a ROS 1 .bag, a ROS 2 bag directory, "
        "a .db3/.mcap file or a directory of map_saver .yaml / .npz maps"
    )


@dataclass
class ReplayResult:
    """The evaluated maps in time order and when the criterion stopped.

    ``stop_index`` indexes ``samples`` (``None``: the criterion never stopped);
    ``n_maps`` counts every map of the source (the unreadable ones included),
    ``samples`` only the evaluated ones; ``n_empty`` the maps skipped because no
    cell was known yet; ``bad`` the maps skipped because they could not be read;
    ``n_frontiers`` [len(samples)] the explorer's frontier count the criterion was given with
    each sample (``None``: no count, or none fresh enough).
    """

    samples: list[CompletenessSample]
    criterion: str
    n_maps: int
    n_empty: int = 0
    bad: list[SkippedMap] = field(default_factory=list)
    stop_index: int | None = None
    every_s: float | None = None
    settings: dict[str, Any] = field(default_factory=dict)
    n_frontiers: list[int | None] = field(default_factory=list)

    @property
    def sample_frontier_counts(self) -> list[int | None]:
        """:attr:`n_frontiers` aligned with :attr:`samples` (all ``None`` when it was not recorded)."""
        if len(self.n_frontiers) == len(self.samples):
            return list(self.n_frontiers)
        return [None] * len(self.samples)

    @property
    def n_bad(self) -> int:
        return len(self.bad)

    @property
    def start_s(self) -> float:
        return self.samples[0].stamp_s if self.samples else 0.0

    @property
    def stop_sample(self) -> CompletenessSample | None:
        return None if self.stop_index is None else self.samples[self.stop_index]

    @property
    def stop_t_rel_s(self) -> float | None:
        s = self.stop_sample
        return None if s is None else s.stamp_s - self.start_s

    @property
    def end_t_rel_s(self) -> float:
        return self.samples[-1].stamp_s - self.start_s if self.samples else 0.0

    def summary(self) -> dict[str, Any]:
        """JSON-friendly figures: counts, the stop time (absolute and relative) and its sample."""
        stop = self.stop_sample
        return {
            "criterion": self.criterion,
            "n_maps": self.n_maps,
            "n_evaluated": len(self.samples),
            "n_empty": self.n_empty,
            "n_bad": self.n_bad,
            "bad": [b.to_dict() for b in self.bad[:MAX_BAD_LISTED]],
            "n_unjudgeable": sum(1 for s in self.samples if not s.judgeable),
            "every_s": self.every_s,
            "start_stamp_s": self.start_s,
            "end_t_rel_s": self.end_t_rel_s,
            "stopped": stop is not None,
            "stop_index": self.stop_index,
            "stop_stamp_s": None if stop is None else stop.stamp_s,
            "stop_t_rel_s": self.stop_t_rel_s,
            "stop_p_explored": None if stop is None else stop.p_explored,
            "stop_area_fraction": None if stop is None else stop.area_fraction,
            "final_p_explored": self.samples[-1].p_explored if self.samples else None,
            "final_area_fraction": self.samples[-1].area_fraction if self.samples else None,
            "final_estimated_total_free_m2": self.samples[-1].estimated_total_free_m2 if self.samples else None,
            "final_remaining_free_m2": self.samples[-1].remaining_free_m2 if self.samples else None,
            "final_remaining_free_m2_low": self.samples[-1].remaining_free_m2_low if self.samples else None,
            "final_remaining_free_m2_high": self.samples[-1].remaining_free_m2_high if self.samples else None,
            "final_eta_s": self.samples[-1].eta_s if self.samples else None,
            "mean_latency_ms": (sum(s.latency_ms for s in self.samples) / len(self.samples)) if self.samples else None,
            **self.settings,
        }


def replay(
    maps: Iterable[TimedMap],
    estimator: EstimatorLike,
    *,
    criterion: str | Criterion | None = None,
    threshold: float | None = None,
    every_s: float | None = None,
    on_sample: Callable[[CompletenessSample], None] | None = None,
    skipped: Sequence[SkippedMap] | None = None,
    frontier_counts: TimedCounts | None = None,
    frontier_count_max_age_s: float = DEFAULT_FRONTIER_COUNT_MAX_AGE_S,
) -> ReplayResult:
    """Evaluate ``maps`` in order with ``estimator`` and run ``criterion`` over the results.

    ``every_s`` keeps one map every that many seconds of recorded time (the
    first map always); ``criterion`` is a name/spec for
    :func:`mapcomplete.ros2.core.make_criterion` (a bare ``cnn`` takes
    ``theta = threshold``), a criterion, or ``None`` for the default online criterion
    (:data:`mapcomplete.stopping.DEFAULT_ONLINE_CRITERION`). Each sample carries how much is
    left and, from the monitor, the recent coverage rate and the estimated time to
    completion (``eta_s``). Maps with no known cell (a SLAM map
    just started) are skipped. Maps the reader could not read are counted and
    listed in the result: ``skipped``, or by default ``maps.skipped`` of a
    :class:`MapStream` (:func:`open_source`). Stamps must not decrease. Raises
    :class:`BagError` when no map can be evaluated (every map empty or unreadable).

    ``frontier_counts`` (:func:`mapcomplete.mapio.rosbag.read_counts`): the explorer's frontier
    count recorded beside the maps; each map gets the latest count recorded at or before it and
    at most ``frontier_count_max_age_s`` before it, on the bag's recording clock (the map's
    ``bag_time_s``; its ``stamp_s`` outside a bag), as the criterion's ``n_frontiers`` — what
    the node does with its ``frontier_count_topic``.
    """
    crit = make_criterion(criterion, threshold=threshold)
    max_age = check_frontier_count_max_age(frontier_count_max_age_s)
    counts_used: list[int | None] = []
    monitor = StopMonitor(crit)
    gate = RateGate(every_s)
    samples: list[CompletenessSample] = []
    n_maps = 0
    n_empty = 0
    last_s: float | None = None
    for m in maps:
        n_maps += 1
        if last_s is not None and m.stamp_s < last_s:
            raise BagError(
                f"{m.source or 'map'}: time stamp {m.stamp_s:.3f} s is before the previous map's "
                f"({last_s:.3f} s); the recording is out of order"
            )
        last_s = m.stamp_s
        if not m.grid.known_mask.any():
            n_empty += 1
            continue
        if not gate.due(m.stamp_s):
            continue
        sample = evaluate_grid(estimator, m.grid, stamp_s=m.stamp_s, source=m.source)
        n_frontiers = None
        if frontier_counts is not None:
            clock_s = m.stamp_s if m.bag_time_s is None else m.bag_time_s
            n_frontiers = frontier_counts.at(clock_s, max_age_s=max_age)
        monitor.observe(sample, m.grid, n_frontiers=n_frontiers)
        counts_used.append(n_frontiers)
        sample = monitor.last_sample or sample
        samples.append(sample)
        if on_sample is not None:
            on_sample(sample)
    bad = list(skipped if skipped is not None else getattr(maps, "skipped", None) or [])
    n_maps += len(bad)
    if not samples:
        if bad and not n_empty:
            what = f"all {n_maps} maps cannot be read (first: {bad[0].reason})"
        elif bad:
            what = (f"{n_empty} of {n_maps} maps are empty (no known cell) and {len(bad)} cannot be read "
                    f"(first: {bad[0].reason})")
        elif n_maps:
            what = f"all {n_maps} maps are empty (no known cell)"
        else:
            what = "the topic or directory holds no map"
        raise BagError(f"no maps to replay: {what}")
    settings: dict[str, Any] = {}
    if frontier_counts is not None:
        settings = {"frontier_count_topic": frontier_counts.topic, "frontier_counts": len(frontier_counts),
                    "frontier_count_max_age_s": max_age,
                    "maps_with_frontier_count": sum(1 for n in counts_used if n is not None)}
    return ReplayResult(samples=samples, criterion=crit.label, n_maps=n_maps, n_empty=n_empty, bad=bad,
                        stop_index=monitor.stop_index, every_s=gate.every_s, settings=settings,
                        n_frontiers=counts_used)


def check_frontier_count_max_age(value: float) -> float:
    """``value`` as seconds > 0 (finite), or :class:`ConfigError` naming the setting."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0.0 \
            or value == float("inf") or value != value:
        raise ConfigError(f"frontier_count_max_age_s: expected a finite number of seconds > 0, got {value!r}")
    return float(value)


def write_timeseries_csv(result: ReplayResult, path: str | os.PathLike[str]) -> Path:
    """Write ``result.samples`` to ``path`` as CSV with :data:`CSV_COLUMNS` (atomically)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(CSV_COLUMNS)
    t0 = result.start_s

    def opt(v: float | None, fmt: str = ".3f") -> str:
        return "" if v is None else format(v, fmt)

    for s, n in zip(result.samples, result.sample_frontier_counts):
        w.writerow([
            f"{s.stamp_s:.9f}", f"{s.stamp_s - t0:.9f}", f"{s.p_explored:.6f}",
            "" if s.area_fraction is None else f"{s.area_fraction:.6f}",
            int(s.explored), f"{s.known_m2:.6f}", f"{s.latency_ms:.3f}", s.source, int(s.judgeable),
            opt(s.p_calibrated, ".6f"), opt(s.known_free_m2), opt(s.estimated_total_free_m2),
            opt(s.remaining_free_m2), opt(s.remaining_free_m2_low), opt(s.remaining_free_m2_high),
            opt(s.coverage_rate_m2_s, ".6f"), opt(s.eta_s, ".1f"), "" if n is None else str(n),
        ])
    target = Path(path)
    atomic_write_text(target, buf.getvalue())
    return target
