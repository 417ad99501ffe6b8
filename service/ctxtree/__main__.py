"""``python -m ctxtree`` is the ``ctxtree`` command."""

from ctxtree.cli import main

raise SystemExit(main())
