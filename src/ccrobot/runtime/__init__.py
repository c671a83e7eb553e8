"""Live runtime, hardware side: protocol backends, watchdogs, the rig file.

What exists now (see docs/runtime.md):

* :mod:`~ccrobot.runtime.netft` - ATI Net F/T over RDT/UDP: packets, counts to SI, a client
  with a bounded in-order sample ring (newest sample or every sample since the last read)
* :mod:`~ccrobot.runtime.ads` - TwinCAT over ADS (pyads, imported only when a backend opens):
  block sum reads of the PLC's sample ring, counter notifications, setpoints, heartbeat,
  safe-state flag
* :mod:`~ccrobot.runtime.watchdog` - stale data, packet loss, F/T status, EL3164 error bits,
  a silent PLC, loop overruns; latched :class:`SafeState` with a :class:`Fault` reason
* :mod:`~ccrobot.runtime.rig` - the rig TOML file (ms, mm at the edge; SI inside)

The loop, logging, the live view and ``ccrobot run`` are not here yet (issue 12).
"""

from ccrobot.runtime.ads import (
    AdsBackend,
    AdsBlock,
    AdsCommunicationError,
    AdsConfig,
    AdsVariables,
)
from ccrobot.runtime.netft import (
    FTBlock,
    NetFTClient,
    NetFTConfig,
    RdtStats,
    counts_per_unit_from_xml,
)
from ccrobot.runtime.rig import RigConfig, load_rig, rig_from_dict
from ccrobot.runtime.watchdog import Fault, SafeState, Watchdog, WatchdogConfig

__all__ = [
    "AdsBackend",
    "AdsBlock",
    "AdsCommunicationError",
    "AdsConfig",
    "AdsVariables",
    "FTBlock",
    "Fault",
    "NetFTClient",
    "NetFTConfig",
    "RdtStats",
    "RigConfig",
    "SafeState",
    "Watchdog",
    "WatchdogConfig",
    "counts_per_unit_from_xml",
    "load_rig",
    "rig_from_dict",
]
