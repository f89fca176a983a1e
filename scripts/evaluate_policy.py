"""Run the installed command of the same job from a checkout (see planners.cli)."""

from planners.cli.evaluate import main

if __name__ == "__main__":
    raise SystemExit(main())
