#!/usr/bin/env bash
# Proves vendor/rapier3d is rapier3d 0.36.1 as published on crates.io plus
# vendor/rapier3d-multibody.patch, and nothing else: downloads the release, checks its SHA-256
# against the one crates.io's index records, applies the patch and compares the trees.
set -euo pipefail
cd "$(dirname "$0")/.."
version=0.36.1
# crates.io's index entry for rapier3d 0.36.1 (`cksum`).
sha256=033e2edc815d61ab97bd74ed5d1cbea5ebe575218774a7cfedbd3551f0033317
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
curl -sSfL --retry 3 -o "$work/rapier3d.crate" "https://static.crates.io/crates/rapier3d/rapier3d-$version.crate"
echo "$sha256  $work/rapier3d.crate" | sha256sum --check --quiet
tar xzf "$work/rapier3d.crate" -C "$work"
upstream="$work/rapier3d-$version"
# Packaging files cargo writes into every .crate; the vendored copy is the sources.
rm "$upstream/.cargo_vcs_info.json" "$upstream/Cargo.lock" "$upstream/Cargo.toml.orig"
(cd "$upstream" && patch -p1 --quiet --no-backup-if-mismatch < "$OLDPWD/vendor/rapier3d-multibody.patch")
if ! diff -r "$upstream" vendor/rapier3d; then
  echo "vendor/rapier3d is not rapier3d $version plus vendor/rapier3d-multibody.patch" >&2
  exit 1
fi
echo "vendor/rapier3d: rapier3d $version from crates.io plus vendor/rapier3d-multibody.patch, nothing else"
