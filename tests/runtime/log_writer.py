"""Subprocess for test_log.py: a sim run as fast as possible, logging with a short flush
period; prints the rows of every stream each time a flush has reached the file (from the
log's writer thread; then the parent SIGKILLs it)."""

import sys

from ccrobot.runtime import log as runtime_log
from ccrobot.runtime.session import RunOptions, run_session


def report(self):
    print("flushed", self.rows_flushed["gauges"], self.rows_flushed["ft"], flush=True)


runtime_log.SessionLog._flushed = report
run_session(
    RunOptions(
        backend="sim", realtime=False, log=sys.argv[1], flush_period_s=0.05, estimate="shape"
    )
)
