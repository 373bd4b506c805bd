"""``python -m constrained_mocap_ros`` runs the ``constrained-mocap`` command."""

from __future__ import annotations

import sys

from constrained_mocap_ros.cli import main

sys.exit(main())
