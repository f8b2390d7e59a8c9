"""Build every supercav FMU into build/fmus/ (or --out DIR). Same as `supercav build`."""

from cosim.cli import main

if __name__ == "__main__":
    import sys

    raise SystemExit(main(["build", *sys.argv[1:]]))
