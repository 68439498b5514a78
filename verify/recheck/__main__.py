"""``python -m verify.recheck CERTIFICATE``."""

import sys

from verify.recheck.cli import main

sys.exit(main())
