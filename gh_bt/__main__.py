"""``python -m gh_bt`` is the same as the ``gh-bt`` command."""

from gh_bt.cli import main

raise SystemExit(main())
