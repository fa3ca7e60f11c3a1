"""``python -m manipquat.cli``: the ``manipquat`` command."""

import sys

from .app import main

sys.exit(main())
