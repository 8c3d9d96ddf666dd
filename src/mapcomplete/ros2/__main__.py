"""``python -m mapcomplete.ros2 [--ros-args -p NAME:=VALUE ...]`` runs the completeness node."""

import sys

from mapcomplete.ros2.node import main

sys.exit(main())
