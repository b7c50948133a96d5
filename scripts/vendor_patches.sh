#!/usr/bin/env bash
# The vendored crates third_party/rustdds and third_party/ros2-client are crates.io
# releases plus a series of patches, one fix each, in third_party/patches/<crate>/
# (applied in file-name order; each crate's FEEDING_PATCH.md is the index and is itself
# added by the last patch). This script makes that claim checkable and the fixes
# rebaseable onto a new upstream release:
#
#   scripts/vendor_patches.sh check [CRATE...]     rebuild into a temporary directory and
#       `diff -r` against third_party/<crate>; exits 1 naming every differing file.
#   scripts/vendor_patches.sh rebuild [CRATE...]   regenerate third_party/<crate> from the
#       pristine archive and the patches (rewrites only files whose content changes, so
#       cargo's mtime checks see what changed; leaves a target/ inside the crate alone).
#   scripts/vendor_patches.sh unpack CRATE DIR     a git repository in DIR: the kept part
#       of the release as its first commit (tag `release`), then one commit per patch
#       (`git am`), to edit a fix or to rebase the series onto a new release.
#   scripts/vendor_patches.sh export CRATE DIR     write DIR's commits after `release` back
#       as third_party/patches/<crate>/NNNN-<name>.patch (`git format-patch`; <name> is
#       the commit's `Patch-Name:` trailer), replacing the old series.
#
# Pristine archives come from cargo's cache (${CARGO_HOME:-~/.cargo}/registry/cache/*/),
# else from target/vendor-crates/, else they are downloaded from static.crates.io into
# target/vendor-crates/ (not in git). Each is checked against the sha256 pinned below, so
# `check` works offline once the archives are cached. Each FEEDING_PATCH.md says how to
# move to a new release.
set -euo pipefail

ROOT="$(cd "$(dirname "$0")/.." && pwd)"
PATCHES="$ROOT/third_party/patches"
CACHE="${VENDOR_CRATE_CACHE:-$ROOT/target/vendor-crates}"
CARGO_CACHE="${CARGO_HOME:-${HOME:-/nonexistent}/.cargo}/registry/cache"
CRATES=(rustdds ros2-client)
WORK="" # the temporary directory of this run, removed on exit
trap '[[ -z "$WORK" ]] || rm -rf "$WORK"' EXIT

# The releases. The sha256 values are crates.io's own checksums of these archives: the
# `cksum` of the release in the registry index (https://index.crates.io/ru/st/rustdds,
# https://index.crates.io/ro/s2/ros2-client), which the archives downloaded from
# static.crates.io matched when these pins were written. The workspace's Cargo.lock cannot
# carry them: [patch.crates-io] replaces both crates by a path, which has no checksum.
#
# KEEP: what of the archive is vendored (its first-level paths; everything else, e.g.
# examples/, tests/, benches/, interop/, scripts/, .github/, the crate's Cargo.lock,
# Cargo.toml.orig and .cargo_vcs_info.json, is dropped). DROP: paths under KEEP that are
# dropped too. This is the first paragraph of each FEEDING_PATCH.md.
crate_info() {
  case "$1" in
    rustdds)
      VERSION=0.15.1
      SHA256=42683a88b9dc025d7d45771b88d20846443b4901ec4b045ca78b8dd316ab616f
      KEEP=(Cargo.toml LICENSE.md README.md src)
      DROP=()
      ;;
    ros2-client)
      VERSION=0.12.1
      SHA256=1fe08f96d441e37bffbfa487f3feebbdc5952ee6db2edc7861592913328f7031
      KEEP=(Cargo.toml README.md src)
      DROP=(src/bin) # the msggen tool (patch 0001 drops its [[bin]] target)
      ;;
    *) die "unknown crate '$1' (known: ${CRATES[*]})" ;;
  esac
}

die() {
  echo "vendor_patches.sh: error: $*" >&2
  exit 1
}

usage() {
  sed -n '/^#   scripts/,/^#$/p' "$0" | sed 's/^# \{0,1\}//' >&2
  exit 2
}

sha256_of() {
  if command -v sha256sum > /dev/null; then
    sha256sum "$1" | cut -d' ' -f1
  else
    shasum -a 256 "$1" | cut -d' ' -f1
  fi
}

# Prints the path of the verified archive <crate>-<VERSION>.crate (after crate_info).
archive_of() {
  local file="$1-$VERSION.crate" candidate got
  local url="https://static.crates.io/crates/$1/$file"
  for candidate in "$CARGO_CACHE"/*/"$file" "$CACHE/$file"; do
    [[ -f "$candidate" ]] || continue
    got="$(sha256_of "$candidate")"
    [[ "$got" == "$SHA256" ]] ||
      die "$candidate: sha256 $got, but $file must be $SHA256 (delete the file, or fix the pin)"
    echo "$candidate"
    return
  done
  mkdir -p "$CACHE"
  echo "downloading $url" >&2
  if ! curl -fsSL --retry 2 --connect-timeout 20 -o "$CACHE/$file.part" "$url"; then
    rm -f "$CACHE/$file.part"
    die "cannot get $file: not in $CARGO_CACHE/*/ or $CACHE/, and downloading $url" \
      "failed (offline?). Put the archive (sha256 $SHA256) in $CACHE/."
  fi
  got="$(sha256_of "$CACHE/$file.part")"
  if [[ "$got" != "$SHA256" ]]; then
    rm -f "$CACHE/$file.part"
    die "downloaded $file has sha256 $got, not the pinned $SHA256"
  fi
  mv "$CACHE/$file.part" "$CACHE/$file"
  echo "$CACHE/$file"
}

# Writes the kept part of the pristine release of crate $1 to $2.
pristine_tree() {
  local crate="$1" out="$2" archive unpacked path
  crate_info "$crate"
  archive="$(archive_of "$crate")"
  unpacked="$(mktemp -d "${TMPDIR:-/tmp}/vendor-$crate.XXXXXX")"
  if ! tar -xzf "$archive" -C "$unpacked" --no-same-owner; then
    rm -rf "$unpacked"
    die "cannot unpack $archive"
  fi
  mkdir -p "$out"
  for path in "${KEEP[@]}"; do
    if [[ ! -e "$unpacked/$crate-$VERSION/$path" ]]; then
      rm -rf "$unpacked"
      die "$archive has no $crate-$VERSION/$path"
    fi
    cp -R "$unpacked/$crate-$VERSION/$path" "$out/"
  done
  for path in "${DROP[@]}"; do
    rm -rf "${out:?}/$path"
  done
  rm -rf "$unpacked"
}

patches_of() {
  compgen -G "$PATCHES/$1/*.patch" | LC_ALL=C sort || true
}

# The vendored tree of crate $1, rebuilt into $2: the pristine release plus the series.
build_tree() {
  local crate="$1" out="$2" p leftovers
  pristine_tree "$crate" "$out"
  while IFS= read -r p; do
    [[ -n "$p" ]] || continue
    patch -d "$out" -p1 --batch --forward --fuzz=0 --no-backup-if-mismatch --quiet < "$p" > /dev/null ||
      die "${p#"$ROOT"/} does not apply cleanly on $crate $VERSION plus the patches before it"
  done < <(patches_of "$crate")
  leftovers="$(find "$out" \( -name '*.rej' -o -name '*.orig' \) -print)"
  [[ -z "$leftovers" ]] || die "patching $crate left $leftovers"
}

check() {
  local tmp crate failed=0 line path differing
  WORK="$(mktemp -d "${TMPDIR:-/tmp}/vendor-check.XXXXXX")"
  tmp="$WORK"
  for crate in "$@"; do
    build_tree "$crate" "$tmp/$crate"
    # diff's own errors (a missing tree) go in too, and so count as differences.
    (cd "$ROOT" && diff -rq "$tmp/$crate" "third_party/$crate") > "$tmp/$crate.diff" 2>&1 || true
    differing=()
    while IFS= read -r line; do
      case "$line" in
        "Files $tmp/$crate/"*" and third_party/"*" differ")
          line="${line#"Files $tmp/$crate/"}"
          differing+=("third_party/$crate/${line%% and third_party/*} (content differs)")
          ;;
        "Only in "*": "*)
          line="${line#"Only in "}"
          path="${line%%: *}/${line#*: }"
          case "$path" in
            "third_party/$crate/target") ;; # a cargo build inside the crate
            "$tmp/$crate/"*)
              differing+=("third_party/$crate/${path#"$tmp/$crate/"} (made by the series, missing from the tree)")
              ;;
            *) differing+=("$path (in the tree, not made by the series)") ;;
          esac
          ;;
        *) differing+=("$line") ;;
      esac
    done < "$tmp/$crate.diff"
    if ((${#differing[@]})); then
      failed=1
      echo "third_party/$crate is NOT $crate $VERSION plus third_party/patches/$crate/:" >&2
      printf '  %s\n' "${differing[@]}" >&2
    else
      echo "third_party/$crate: $crate $VERSION plus $(patches_of "$crate" | grep -c .) patches, identical"
    fi
  done
  if ((failed)); then
    echo "Undo the edit, or put it in the series and run: scripts/vendor_patches.sh rebuild" >&2
    exit 1
  fi
}

# Makes the tree $2 equal to the tree $1, writing only what differs (and never $2/target).
sync_tree() {
  local from="$1" to="$2" rel name
  name="third_party/$(basename "$to")"
  while IFS= read -r -d '' rel; do
    rel="${rel#./}"
    if ! cmp -s "$from/$rel" "$to/$rel"; then
      mkdir -p "$(dirname "$to/$rel")"
      rm -f "$to/$rel"
      cp "$from/$rel" "$to/$rel"
      echo "  wrote $name/$rel"
    fi
  done < <(cd "$from" && find . -type f -print0)
  while IFS= read -r -d '' rel; do
    rel="${rel#./}"
    if [[ ! -e "$from/$rel" ]]; then
      rm -rf "${to:?}/$rel"
      echo "  removed $name/$rel"
    fi
  done < <(cd "$to" && find . -depth -mindepth 1 ! -path ./target ! -path './target/*' -print0)
}

rebuild() {
  local tmp crate
  WORK="$(mktemp -d "${TMPDIR:-/tmp}/vendor-rebuild.XXXXXX")"
  tmp="$WORK"
  for crate in "$@"; do
    build_tree "$crate" "$tmp/$crate"
  done
  for crate in "$@"; do
    crate_info "$crate"
    mkdir -p "$ROOT/third_party/$crate"
    echo "third_party/$crate: $crate $VERSION plus $(patches_of "$crate" | grep -c .) patches"
    sync_tree "$tmp/$crate" "$ROOT/third_party/$crate"
  done
}

unpack() {
  local crate="$1" dir="$2" series
  if [[ -e "$dir" && -n "$(ls -A "$dir")" ]]; then
    die "$dir exists and is not empty"
  fi
  pristine_tree "$crate" "$dir"
  git -C "$dir" init -q
  git -C "$dir" config user.name "vendor_patches.sh"
  git -C "$dir" config user.email "vendor_patches@localhost"
  git -C "$dir" add -A
  git -C "$dir" commit -q -m "$crate $VERSION from crates.io (the vendored paths only)"
  git -C "$dir" tag release
  mapfile -t series < <(patches_of "$crate")
  if ((${#series[@]})) && ! git -C "$dir" am -q "${series[@]}"; then
    echo "A patch does not apply on $crate $VERSION. In $dir:" \
      "\`git apply --reject .git/rebase-apply/patch\`, fix each *.rej hunk by hand and" \
      "delete the .rej files, \`git add -A\`, \`git am --continue\` (it applies the rest);" \
      "then \`scripts/vendor_patches.sh export $crate $dir\`." >&2
    exit 1
  fi
  echo "$dir: $crate $VERSION (tag release) and $(git -C "$dir" rev-list --count release..HEAD) patches"
}

export_series() {
  local crate="$1" dir="$2" tmp f name n=0
  crate_info "$crate"
  git -C "$dir" rev-parse -q --verify release > /dev/null || die "$dir has no tag 'release'"
  [[ ! -d "$dir/.git/rebase-apply" ]] || die "$dir: a git am is still in progress"
  WORK="$(mktemp -d "${TMPDIR:-/tmp}/vendor-export.XXXXXX")"
  tmp="$WORK"
  # Without user or system git config: the same commits give the same bytes anywhere.
  GIT_CONFIG_NOSYSTEM=1 GIT_CONFIG_GLOBAL=/dev/null git -C "$dir" format-patch -q \
    --zero-commit --no-signature --full-index --no-cover-letter -o "$tmp/out" release..HEAD
  mkdir -p "$tmp/series"
  for f in "$tmp"/out/*.patch; do
    [[ -e "$f" ]] || continue
    n=$((n + 1))
    name="$(sed -n '/^---$/q; s/^Patch-Name: //p' "$f" | head -n 1)"
    [[ -n "$name" ]] || name="$(basename "$f" .patch | cut -d- -f2-)"
    mv "$f" "$tmp/series/$(printf '%04d' "$n")-$name.patch"
  done
  mkdir -p "$PATCHES/$crate"
  rm -f "$PATCHES/$crate"/*.patch
  if ((n)); then
    mv "$tmp"/series/*.patch "$PATCHES/$crate/"
  fi
  echo "third_party/patches/$crate: $n patches from $dir"
}

command="${1:-}"
(($#)) && shift
case "$command" in
  check | rebuild)
    (($#)) || set -- "${CRATES[@]}"
    for c in "$@"; do crate_info "$c"; done
    "$command" "$@"
    ;;
  unpack)
    (($# == 2)) || usage
    unpack "$1" "$2"
    ;;
  export)
    (($# == 2)) || usage
    export_series "$1" "$2"
    ;;
  *) usage ;;
esac
