"""The photo pair the examples use: the command line's arguments, else the sample pair that
scripts/setup.sh puts into ~/.cache/facetween/samples."""

import argparse
import os
import sys
from pathlib import Path


def parse(description, out_default):
    cache = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "facetween" / "samples"
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("a", nargs="?", default=cache / "london_001_neutral.jpg", type=Path)
    parser.add_argument("b", nargs="?", default=cache / "london_001_smile.jpg", type=Path)
    parser.add_argument("-o", "--out", default=Path(out_default), type=Path)
    args = parser.parse_args()
    for photo in (args.a, args.b):
        if not photo.is_file():
            # 77: "skipped" for CTest; under CI missing data is a failure.
            print(f"{photo}: no such photo (run scripts/setup.sh, or give A B)", file=sys.stderr)
            sys.exit(1 if os.environ.get("CI") == "true" else 77)
    return args
