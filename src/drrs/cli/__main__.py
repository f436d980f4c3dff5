"""``python -m drrs.cli``: the ``drrs`` command line."""

from drrs.cli import main

if __name__ == "__main__":
    raise SystemExit(main())
