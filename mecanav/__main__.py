"""``python -m mecanav``: the same as the ``mecanav`` command."""

from mecanav.cli import main

raise SystemExit(main())
