"""``python -m hawkmoth_gym``: the same command line as ``hawkmoth``."""

from .cli import main

if __name__ == "__main__":
    raise SystemExit(main())
