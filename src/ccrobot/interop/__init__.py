"""Sessions where the field's tools read them: MCAP / ROS 2 export, MCAP, rosbag2 and CSV
import, and live streaming to Foxglove (docs/interop.md).

* :mod:`~ccrobot.interop.topics` - the one table of topics, types and frames
* :mod:`~ccrobot.interop.messages` - ROS 2 messages (rosbags' CDR), stamps, quaternions
* :mod:`~ccrobot.interop.mcap_export` - :func:`export_mcap`, a session to an MCAP file
* :mod:`~ccrobot.interop.mcap_import` - :func:`recording_from_bag`, MCAP / rosbag2 to a session
* :mod:`~ccrobot.interop.csv_import` - :func:`recording_from_csv`, a CSV and a column map
* :mod:`~ccrobot.interop.foxglove_sink` - :class:`FoxgloveSink`, the live loop's topics
* :mod:`~ccrobot.interop.extra` - :class:`MissingExtraError` when the ``interop`` extra is
  not installed (``pip install 'ccrobot[interop]'``)

The third-party libraries are imported only when a function needs them, so importing this
package never fails.
"""

from ccrobot.interop.csv_import import load_column_map, recording_from_csv
from ccrobot.interop.extra import MissingExtraError, require
from ccrobot.interop.foxglove_sink import FoxgloveSink
from ccrobot.interop.mcap_export import ExportSummary, export_mcap
from ccrobot.interop.mcap_import import load_topic_map, recording_from_bag
from ccrobot.interop.topics import TOPICS, Topic

__all__ = [
    "TOPICS",
    "ExportSummary",
    "FoxgloveSink",
    "MissingExtraError",
    "Topic",
    "export_mcap",
    "load_column_map",
    "load_topic_map",
    "recording_from_bag",
    "recording_from_csv",
    "require",
]
