"""Allow ``python -m mgsim``."""

from mgsim.cli import main

main()
