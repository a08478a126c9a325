"""``python -m glasstwin`` is the same as the ``glasstwin`` command."""

from glasstwin.cli import main

main()
