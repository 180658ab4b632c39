"""``python -m usv_mj.cli``: the ``usv-mj`` command."""
import sys

from usv_mj.cli import main

sys.exit(main())
