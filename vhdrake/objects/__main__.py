"""Command line of the object library: ``python -m vhdrake.objects --list | --write-models DIR``."""

import argparse

from vhdrake.objects.registry import list_objects, write_library_models


def main(argv=None) -> None:
    """Command line: list the library or write the shipped primitive models."""
    parser = argparse.ArgumentParser(prog="python -m vhdrake.objects", description=main.__doc__)
    parser.add_argument("--list", action="store_true", help="print the known object names")
    parser.add_argument("--write-models", metavar="DIR", help="write primitive SDFs into DIR")
    args = parser.parse_args(argv)
    if args.list:
        print("\n".join(list_objects()))
    if args.write_models:
        for path in write_library_models(args.write_models):
            print(path)


if __name__ == "__main__":
    main()
