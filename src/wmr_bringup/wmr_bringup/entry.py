"""The bring-up's executables (``ros2 run wmr_bringup run|loop``), light to import: SIGINT
takes its default action until the command installs its own handling (wmr_common.entry)."""
from __future__ import annotations

from wmr_common.entry import node_main

run = node_main('wmr_bringup.run:main')
loop = node_main('wmr_bringup.loop:main')
