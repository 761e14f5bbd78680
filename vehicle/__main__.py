"""``python -m vehicle``: one AUV of a distributed run (``vehicle.process``)."""

import sys

from vehicle.process import main

sys.exit(main())
