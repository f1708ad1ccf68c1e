"""`python -m sitl_stub` is `sitl-stub`."""

import sys

from sitl_stub.cli import main

sys.exit(main())
