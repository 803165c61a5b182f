"""``python -m deepmotion``: the ``deepmotion`` command."""

import sys

from deepmotion.cli.main import main

sys.exit(main())
