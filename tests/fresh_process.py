"""Run a snippet in a fresh Python process with an empty numba cache and read back which of
the package's compiled functions it compiled, with their signatures (a warm cache loads only
the entry points, so their callees would show no signatures at all)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

_REPORT = """
import json, sys
from numba.core.registry import CPUDispatcher
sigs = {}
for name, mod in list(sys.modules.items()):
    if name.startswith("ccrobot"):
        for key, obj in vars(mod).items():
            if isinstance(obj, CPUDispatcher) and obj.__module__ == name:
                sigs[f"{name}.{key}"] = [str(s) for s in obj.signatures]
print(json.dumps(sigs))
"""


def compiled_signatures(snippet: str, cache_dir: Path, timeout_s: float) -> dict[str, list[str]]:
    """{module.function: [signature, ...]} of every ``ccrobot`` dispatcher after ``snippet``
    ran in a fresh process whose ``NUMBA_CACHE_DIR`` is ``cache_dir`` (empty: cold)."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache_dir))
    out = subprocess.run(
        [sys.executable, "-c", snippet + _REPORT],
        env=env,
        capture_output=True,
        text=True,
        check=True,
        timeout=timeout_s,
    ).stdout
    return json.loads(out.splitlines()[-1])
