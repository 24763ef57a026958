"""`python -m jaxstaple.cli`: the `jaxstaple` command."""
import sys

from . import main

sys.exit(main())
