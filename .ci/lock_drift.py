"""Print the installed packages whose version differs from the lock (the CI's first stage).

``python .ci/lock_drift.py .ci/constraints.txt`` lists every package of the lock that the
current environment has at another version, so that a test failing against the newest
releases names the packages that moved.
"""

import importlib.metadata
import re
import sys


def pinned(path):
    """``{name: version}`` of the ``name==version`` lines of a lock file."""
    pins = {}
    with open(path, encoding="utf-8") as stream:
        for line in stream:
            match = re.match(r"^([A-Za-z0-9_.\-]+)==([^\s;]+)", line)
            if match:
                pins[re.sub(r"[-_.]+", "-", match[1]).lower()] = match[2]
    return pins


def main(path):
    """Print one line per package that differs from the lock; always succeeds."""
    moved = []
    for name, locked in sorted(pinned(path).items()):
        try:
            installed = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            installed = "not installed"
        if installed != locked:
            moved.append(f"  {name}: {installed} (lock {locked})")
    if moved:
        print(f"newer than the lock ({len(moved)}):", *moved, sep="\n")
    else:
        print("the newest releases are the lock's")


if __name__ == "__main__":
    main(sys.argv[1])
