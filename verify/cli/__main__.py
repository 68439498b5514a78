"""``python -m verify.cli``: the ``potnav`` command."""

import sys

from verify.cli.entry import main

sys.exit(main())
