"""What the benchmarks share: the machine they ran on, --preset (tiny: a smoke run of seconds), seeds and jobs,
the learn config folder, latency percentiles, medians and a stopwatch.

Every bench prints ``machine_line()`` first: the CPU model, cores, the BLAS kernel numpy runs, numpy's and
numba's versions and the commit, so that a figure pasted anywhere says where it was measured.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TINY = "tiny"


# ------------------------------------------------------------------ the machine

def cpu_model() -> str:
    """The CPU's model name: lscpu's, else /proc/cpuinfo's, else platform's."""
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, timeout=10).stdout
        for line in out.splitlines():
            if line.strip().startswith("Model name:"):
                return line.split(":", 1)[1].strip()
    except (OSError, subprocess.SubprocessError):
        pass
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def blas_kernel() -> str:
    """The BLAS library numpy loaded and the kernel it runs (threadpoolctl), e.g. 'openblas Zen'."""
    try:
        __import__("numpy")  # loads the BLAS that threadpoolctl then finds
        from threadpoolctl import threadpool_info
    except ImportError:
        return "unknown"
    blas = [i for i in threadpool_info() if i.get("user_api") == "blas"]
    return ", ".join(sorted({f"{i.get('internal_api')} {i.get('architecture')}" for i in blas})) or "none"


def versions() -> str:
    out = []
    for name in ("numpy", "numba"):
        try:
            out.append(f"{name} {__import__(name).__version__}")
        except ImportError:
            out.append(f"{name} missing")
    return ", ".join(out)


def commit() -> str:
    """The checkout's commit (short), '+' when the tree has changes; 'unknown' outside git."""
    try:
        head = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True,
                              text=True, timeout=10)
        dirty = subprocess.run(["git", "-C", str(ROOT), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    if head.returncode != 0:
        return "unknown"
    return head.stdout.strip() + ("+" if dirty.stdout.strip() else "")


def machine() -> str:
    """CPU model, cores (the short form check_numerics writes into its JSON)."""
    return f"{cpu_model()}, {os.cpu_count()} cores"


def machine_line() -> str:
    return (f"machine: {machine()}; BLAS {blas_kernel()}; {versions()}; Python {platform.python_version()}; "
            f"commit {commit()}")


def print_machine() -> None:
    """The machine line; and symrl_learning's log on stderr as ``[learn] ...`` lines, as the learn command
    shows it (the library adds no handler of its own)."""
    print(machine_line(), flush=True)
    from symrl_learning.report.progress import log_to_stderr

    log_to_stderr("learn")


# ------------------------------------------------------------------ arguments

def learning_parser(doc: str, preset: str) -> argparse.ArgumentParser:
    """The arguments every bench that records and learns per seed takes: --out, --seeds, --preset (the learn
    config's, default ``preset``), --jobs."""
    ap = argparse.ArgumentParser(description=doc, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, help="where the runs write (required but with --preset tiny: a temporary one)")
    add_seeds(ap)
    add_preset(ap, preset, learn=True)
    add_jobs(ap)
    return ap


def add_preset(ap: argparse.ArgumentParser, default: str = "full", learn: bool = False) -> None:
    """--preset: 'tiny' is the smoke run (small sizes, seconds to a minute). With ``learn``, the option is also
    the learn config's preset (its own 'tiny' included), as it was before the smoke mode."""
    if learn:
        ap.add_argument("--preset", default=default,
                        help=f"a preset of the learn config (default {default}); tiny: also the smoke run's sizes")
    else:
        ap.add_argument("--preset", choices=("full", TINY), default=default,
                        help="full: the measurement (default); tiny: a smoke run, small sizes")


def add_seeds(ap: argparse.ArgumentParser, default=(0, 1, 2)) -> None:
    ap.add_argument("--seeds", type=int, nargs="+", default=None,
                    help=f"seeds, one run each (default {' '.join(map(str, default))}; --preset tiny: 0)")


def add_jobs(ap: argparse.ArgumentParser, default: int | None = 2) -> None:
    default = default or os.cpu_count() or 1
    ap.add_argument("--jobs", type=int, default=default, help=f"worker processes (default {default})")


def sized(args: argparse.Namespace, full: dict, tiny: dict) -> argparse.Namespace:
    """Every option in ``full`` left unset (None) takes its --preset tiny size from ``tiny`` (where named there)
    or its full size."""
    for key, value in full.items():
        if getattr(args, key, None) is None:
            setattr(args, key, tiny.get(key, value) if args.preset == TINY else value)
    return args


def free_out(path: Path, prog: str) -> bool:
    """False (and a line why) when ``path`` exists: a bench never writes over an earlier one."""
    if path.exists():
        print(f"{prog}: {path} exists; choose another --out", file=sys.stderr)
        return False
    return True


def temp_out(prefix: str) -> Path:
    return Path(tempfile.mkdtemp(prefix=prefix))


def out_of(ap: argparse.ArgumentParser, args: argparse.Namespace, prog: str) -> Path | None:
    """--out, required but with --preset tiny (a new temporary folder's out/); None (and a line why) when it
    exists already."""
    if args.out is None:
        if args.preset != TINY:
            ap.error("--out is required")
        args.out = temp_out(f"{prog}_") / "out"
    return Path(args.out) if free_out(Path(args.out), prog) else None


# ------------------------------------------------------------------ configs

def config_dir() -> Path:
    """symrl_learning's installed config folder (protocols and learn configs)."""
    from ament_index_python.packages import get_package_share_directory

    return Path(get_package_share_directory("symrl_learning")) / "config"


def with_preset(config: Path, name: str, preset: dict, folder: Path | None = None) -> Path:
    """A copy of the learn config ``config`` with one more preset ``name`` (a preset's mapping), in ``folder``
    (default: a new temporary one)."""
    import yaml

    from symrl_learning.io.yamlfile import load_yaml_text

    doc = load_yaml_text(Path(config).read_text())
    doc.setdefault("presets", {})[name] = preset
    path = Path(folder or tempfile.mkdtemp()) / Path(config).name
    path.write_text(yaml.safe_dump(doc))
    return path


# ------------------------------------------------------------------ figures

def spread(values_ms) -> dict:
    """p50, p99 (numpy's interpolated percentiles), max and count of a sample of milliseconds."""
    import numpy as np

    ms = np.asarray(values_ms, dtype=float)
    p50, p99 = np.percentile(ms, [50, 99])
    return {"p50_ms": float(p50), "p99_ms": float(p99), "max_ms": float(ms.max()), "n": int(len(ms))}


def median(values) -> float:
    return float(statistics.median(values))


class Stopwatch:
    """Seconds since it was made (``elapsed``), on the monotonic clock."""

    def __init__(self):
        self.t0 = time.monotonic()

    @property
    def elapsed(self) -> float:
        return time.monotonic() - self.t0
