"""Checks that the README's two commands share one build of the dependencies.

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


binary = feature_sets("-p", "mason-cli", "-e", "normal,build")
tests = feature_sets("-e", "normal,build,dev")
differ = {p: (binary[p], tests.get(p, set())) for p in binary if binary[p] != tests.get(p, set())}
for package, (run, test) in sorted(differ.items()):
    added = sorted(set().union(*test) - set().union(*run))
    print(f"{package}: `cargo test` builds it with {added or 'other feature sets'} beside `cargo run -p mason-cli`")
if differ:
    sys.exit(f"{len(differ)} dependencies would be built twice; turn their features on in crates/cli/Cargo.toml")
print(f"one build: the {len(binary)} packages of `cargo run -p mason-cli` have the features `cargo test` gives them")
