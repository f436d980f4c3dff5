"""``python -m drrs``: the ``drrs`` command line, as the console script starts it."""

from drrs._entry import main

if __name__ == "__main__":
    raise SystemExit(main())
