"""``python -m meshseg``: the same as the ``meshseg`` command."""

from .cli import run

if __name__ == "__main__":
    run()
