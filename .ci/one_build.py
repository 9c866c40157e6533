"""Checks that the README's two commands, and the Python wheel, share one build of the dependencies.

`cargo run -p mason-cli` resolves features for the binary alone; `cargo test --locked` for every
default member with its dev-dependencies. Where a dependency the binary uses comes out with other
features in the second, cargo compiles it (and everything above it) a second time. This prints
each such dependency and the features the tests add, and fails if there is one; the fix is to turn
the features on in mason-cli's own dependencies (see its Cargo.toml).
"""
import subprocess
import sys


def feature_sets(*args):
    out = subprocess.run(
        ["cargo", "tree", "--locked", "--offline", "--prefix", "none", "--no-dedupe", "-f", "{p}|{f}", *args],
        check=True, capture_output=True, text=True,
    ).stdout
    sets = {}
    for line in out.splitlines():
        if "|" not in line:
            continue
        package, features = line.rsplit("|", 1)
        package = package.replace(" (*)", "").strip()
        sets.setdefault(package, set()).add(frozenset(f for f in features.split(",") if f))
    return sets


def added(by, to):
    """The features set `by` turns on that set `to` leaves off, over all their builds of a package."""
    return sorted(set().union(*by) - set().union(*to))


binary = feature_sets("-p", "mason-cli", "-e", "normal,build")
tests = feature_sets("-e", "normal,build,dev")
differ = {p: (binary[p], tests.get(p, set())) for p in binary if binary[p] != tests.get(p, set())}
for package, (run, test) in sorted(differ.items()):
    print(f"{package}: `cargo test` builds it with {added(test, run) or 'other feature sets'} beside `cargo run -p mason-cli`")
if differ:
    sys.exit(f"{len(differ)} dependencies would be built twice; turn their features on in crates/cli/Cargo.toml")
print(f"one build: the {len(binary)} packages of `cargo run -p mason-cli` have the features `cargo test` gives them")

# The Python package (maturin, in the test build's profile) reuses that build for every package
# the two share; only what the wheel alone uses (pyo3, numpy) is its own.
wheel = feature_sets("-p", "mason-py", "-e", "normal,build")
shared = {p: (wheel[p], tests[p]) for p in wheel if p in tests and wheel[p] != tests[p]}
for package, (py, test) in sorted(shared.items()):
    print(f"{package}: `cargo test` adds {added(test, py)}, the wheel adds {added(py, test)}")
if shared:
    sys.exit(
        f"{len(shared)} dependencies would be built again for the wheel; turn the tests' features on in "
        "python/Cargo.toml and the wheel's in crates/cli/Cargo.toml"
    )
print(f"one build for the wheel too: {len(wheel.keys() & tests.keys())} of its {len(wheel)} packages are the tests'")
