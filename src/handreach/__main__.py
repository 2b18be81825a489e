"""``python -m handreach``: the same as the ``handreach`` command."""
import sys

from .cli import main

if __name__ == "__main__":
    sys.exit(main())
