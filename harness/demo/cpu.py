"""Per-service CPU and peak memory of a stack's child processes, from ``/proc``.

A ``CpuMeter`` thread reads each live child's ``/proc/<pid>/stat`` (user and
system time, its waited-for children included) and ``/proc/<pid>/status``
(``VmHWM``, the peak resident set) once per ``period_s``; the last reading
before a child exits stands for its whole life, so the figures are low by at
most one period of CPU. Processes are grouped by service name: the explorer's
passes (``explore-1``, ``explore-2``) add up as ``explore``.
"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

from mecanav.benchmark import Metric

TICKS_PER_S = os.sysconf("SC_CLK_TCK")


@dataclass
class Usage:
    """What one service used: CPU seconds, seconds alive, peak RSS."""

    cpu_s: float = 0.0
    alive_s: float = 0.0
    peak_rss_mib: float = 0.0

    @property
    def cpu_percent(self) -> float:
        """CPU time over wall time alive, in % of one core."""
        return 100.0 * self.cpu_s / self.alive_s if self.alive_s > 0 else 0.0


@dataclass
class _Reading:
    service: str
    started: float
    cpu_s: float = 0.0
    seen: float = 0.0
    rss_mib: float = 0.0


def since_boot_s() -> float:
    """The clock ``/proc/<pid>/stat`` gives start times in."""
    return time.clock_gettime(time.CLOCK_BOOTTIME)


def read_cpu_s(pid: int, children: bool = True) -> tuple[float, float]:
    """User + system CPU seconds of ``pid`` (and of its reaped children), and
    when it started (seconds since boot)."""
    with open(f"/proc/{pid}/stat") as f:
        # The command name may hold spaces: fields start after its ")".
        fields = f.read().rsplit(")", 1)[1].split()
    utime, stime, cutime, cstime = (int(v) for v in fields[11:15])
    ticks = utime + stime + (cutime + cstime if children else 0)
    return ticks / TICKS_PER_S, int(fields[19]) / TICKS_PER_S


def read_peak_rss_mib(pid: int) -> float:
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024.0
    return 0.0


@dataclass
class CpuMeter:
    """Sample ``processes()`` (name → pid of the live children) every period."""

    processes: Callable[[], Mapping[str, int]]
    period_s: float = 0.5
    _readings: dict[int, _Reading] = field(default_factory=dict)
    _stop: threading.Event = field(default_factory=threading.Event)
    _thread: threading.Thread | None = None
    _lock: threading.Lock = field(default_factory=threading.Lock)

    def __enter__(self) -> CpuMeter:
        self._thread = threading.Thread(target=self._run, name="cpu-meter", daemon=True)
        self._thread.start()
        return self

    def __exit__(self, *exc_info) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join()

    def _run(self) -> None:
        while not self._stop.wait(self.period_s):
            self.sample()

    def sample(self) -> None:
        """One reading of every live child (also called by the owner before it
        stops a child, so its last seconds count)."""
        now = since_boot_s()
        for name, pid in dict(self.processes()).items():
            try:
                # This process's reaped children are the services measured.
                cpu_s, started = read_cpu_s(pid, children=pid != os.getpid())
                rss = read_peak_rss_mib(pid)
            except (OSError, ValueError, IndexError):
                continue  # gone between the listing and the read
            with self._lock:
                reading = self._readings.setdefault(
                    pid, _Reading(service=name.split("-")[0], started=started)
                )
                reading.cpu_s, reading.seen = cpu_s, now
                # A zombie (exited, not yet reaped) has no VmHWM any more.
                reading.rss_mib = max(reading.rss_mib, rss)

    def usage(self) -> dict[str, Usage]:
        """Per service, so far."""
        out: dict[str, Usage] = {}
        with self._lock:
            for r in self._readings.values():
                u = out.setdefault(r.service, Usage())
                u.cpu_s += r.cpu_s
                u.alive_s += r.seen - r.started
                u.peak_rss_mib = max(u.peak_rss_mib, r.rss_mib)
        return out


HARNESS = "demo"
PI_SIDE = ("base_driver", "lidar", "imu_bridge", "fusion")
LAPTOP_SIDE = ("slam", "amcl", "planner", "explore", "console")
# Issue #17's budget at 1x real time, in % of one core.
TARGETS = {"planner": 10.0, "slam": 10.0, "pi": 15.0, "sim": 15.0, "stack": 60.0}


def cpu_metrics(usage: Mapping[str, Usage]) -> dict[str, Metric]:
    """``cpu_percent_<service>``, ``rss_mib_<service>`` and the sides' totals.

    A side's total is the sum of its services' shares, as if all ran at
    once (slam and amcl take turns in the demo; on a robot one of them runs);
    the stack's is every service's (and a router process's, where the stack
    runs one: the demo's router is its own node, so it counts under ``demo``,
    the harness, which the stack total leaves out).
    """

    def percent(name: str, value: float) -> Metric:
        target = TARGETS.get(name)
        better = "lower" if target is not None else None
        return Metric(value=value, unit="% of a core", target=target, better=better)

    metrics: dict[str, Metric] = {}
    for name, u in sorted(usage.items()):
        metrics[f"cpu_percent_{name}"] = percent(name, u.cpu_percent)
        metrics[f"rss_mib_{name}"] = Metric(value=u.peak_rss_mib, unit="MiB")

    def side(names: tuple[str, ...]) -> float:
        return sum(usage[n].cpu_percent for n in names if n in usage)

    metrics["cpu_percent_pi"] = percent("pi", side(PI_SIDE))
    metrics["cpu_percent_laptop"] = percent("laptop", side(LAPTOP_SIDE))
    metrics["cpu_percent_sim"] = percent("sim", side(("sim",)))
    # Every child's; the demo's own process (harness and router) is not.
    stack = sum(u.cpu_percent for name, u in usage.items() if name != HARNESS)
    metrics["cpu_percent_stack"] = percent("stack", stack)
    return metrics
