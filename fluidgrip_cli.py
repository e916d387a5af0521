"""The `fluidgrip` console script's entry point, outside the package: the package is imported
inside `main`, so that an interrupt while it imports (about a second) ends as quietly as a
later one, with 130 and no traceback."""

import sys


def main() -> int:
    try:
        from fluidgrip_env.baselines.cli import main as run
    except KeyboardInterrupt:
        print("\ninterrupted", file=sys.stderr)
        return 130
    return run()


if __name__ == "__main__":
    sys.exit(main())
