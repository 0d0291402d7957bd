"""A bench command run with a temporary folder that refuses its scratch files, as a full disk would."""

import os
import subprocess
import sys
from pathlib import Path

FILE_LIMIT_BYTES = 1 << 17   # 128 KiB: any scratch file of a few thousand rows exceeds it


def bench_with_full_tmpdir(args: list[str], tmpdir: Path) -> subprocess.CompletedProcess:
    """`bench ARGS` in a child with TMPDIR at `tmpdir` and files limited to FILE_LIMIT_BYTES (a write
    past it fails with EFBIG, as ENOSPC fails on a full disk)."""
    script = ("import resource, signal, sys\n"
              "signal.signal(signal.SIGXFSZ, signal.SIG_IGN)\n"
              f"resource.setrlimit(resource.RLIMIT_FSIZE, ({FILE_LIMIT_BYTES}, {FILE_LIMIT_BYTES}))\n"
              "from bench.cli import main\n"
              f"sys.exit(main({[str(a) for a in args]!r}))\n")
    return subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          env={**os.environ, "TMPDIR": str(tmpdir)}, timeout=120)
